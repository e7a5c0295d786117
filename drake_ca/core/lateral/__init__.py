"""The paper's lateral maneuver families (``sc/dc``: a speed or a heading change; ``sc+dc``: both).

The plans themselves (offsets along and across the original line, times the shared min-snap
bump) are :mod:`drake_ca.core.maneuvers`, which both families' decision contexts share;
:mod:`~drake_ca.core.lateral.flyability` is their rotor-thrust veto and
:mod:`~drake_ca.core.lateral.family` the family behind :class:`drake_ca.core.family.ManeuverFamily`.
"""
