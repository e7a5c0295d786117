"""Learning: AGENT's operators and selection, the evolution loop, the R_min fitness, and the
NEAT baseline. This layer changes networks; :mod:`drake_ca.core` runs them.
"""
