"""Evaluation: the offline optimum, ORCA, the generalisation test, figures and the demo."""
