"""Flyability: Drake-flown samples, features, fitting, prediction and the model store.

Label 1 = unflyable (closed-loop tracking error above 0.355 m, or divergence).
"""
