"""Evaluation: the offline optimum, the combined maneuver, ORCA, the physical limit, the
generalisation test, the campaigns, figures and the demo."""
