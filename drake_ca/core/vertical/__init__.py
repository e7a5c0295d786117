"""The vertical maneuver family (``vc``, docs/vertical.md): one UAV climbs, the other descends.

* :mod:`~drake_ca.core.vertical.plan`: roles, the band-bounded magnitude, the plans of both UAVs;
* :mod:`~drake_ca.core.vertical.step`: the ``step`` profile (a collective-thrust push held through
  the closest approach, braking, hold, a slow min-snap return);
* :mod:`~drake_ca.core.vertical.flyability`: the exact rotor-thrust predicate of vertical plans;
* :mod:`~drake_ca.core.vertical.escape`: the monitor's escape plans and the predicted separation;
* :mod:`~drake_ca.core.vertical.monitor_rule`: the monitor's rule;
* :mod:`~drake_ca.core.vertical.levels` and :mod:`~drake_ca.core.vertical.level_plan`: the
  altitude levels of three or more UAVs in conflict (docs/traffic.md);
* :mod:`~drake_ca.core.vertical.family`: the family behind :class:`drake_ca.core.family.ManeuverFamily`.
"""
