"""The maneuver families behind one interface, and the registry that picks one from a config.

A family is what a network's outputs mean and how a UAV flies them: the lateral families of the
paper (``sc/dc``: a speed or a heading change; ``sc+dc``: both together) and the vertical one
(``vc``: one UAV climbs, the other descends; docs/vertical.md). Everything that differs between
them is a member of :class:`ManeuverFamily`, so the rest of the package asks the family instead
of testing its name. :func:`family_of` is the one place that maps a config to its family.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from drake_ca.core.config import EncounterConfig
from drake_ca.core.maneuvers import plan_own_maneuver
from drake_ca.core.vertical_decision import check_altitude_band, plan_own_vertical_maneuver


@dataclass(frozen=True)
class ManeuverFamily:
    """One maneuver family (module docstring)."""

    name: str
    """The config's ``maneuver_family``."""
    dimensions: int
    """2: plans and reports in x, y (the cruise altitude is fixed); 3: with z."""
    monitors: bool
    """The monitor (docs/safety.md) can watch and escape this family's plans."""

    def horizon_time_s(self, t_min_s: float, d_min_m: float, closing_speed_sq: float,
                       conflict_distance_m: float) -> float:
        """The time the collision prediction's horizon counts to (plain floats): the closest
        approach ``t_min_s``, or for the vertical family the predicted entry within the conflict
        distance (:func:`drake_ca.core.encounter.horizon_time_s`)."""
        if self.dimensions == 3 and closing_speed_sq > 0.0 and d_min_m < conflict_distance_m:
            return max(t_min_s - math.sqrt(conflict_distance_m**2 - d_min_m**2) / math.sqrt(closing_speed_sq), 0.0)
        return t_min_s

    def plan_own(self, p_own, v_own, p_other, v_other, *, t_now_s, outputs, config: EncounterConfig) -> dict:
        """One UAV's decision at ``t_now_s`` from its own view (the record of
        :func:`drake_ca.core.maneuvers.plan_own_maneuver`, with ``breaks`` and ``coefficients``
        when active: 2 rows, or 3 for the vertical family with z relative to the cruise altitude)."""
        planner = plan_own_vertical_maneuver if self.dimensions == 3 else plan_own_maneuver
        return planner(p_own, v_own, p_other, v_other, t_now_s=t_now_s, outputs=outputs, config=config)

    def check_altitude(self, config: EncounterConfig, altitude_m: float) -> None:
        """A one-line ValueError unless the family's plans stay above the ground at ``altitude_m``."""
        check_altitude_band(config, altitude_m)


FAMILIES = {
    "sc/dc": ManeuverFamily("sc/dc", 2, False),
    "sc+dc": ManeuverFamily("sc+dc", 2, False),
    "vc": ManeuverFamily("vc", 3, True),
}
"""The registry: every family by its config name."""


def family_of(config: EncounterConfig) -> ManeuverFamily:
    """The family ``config.maneuver_family`` names."""
    return FAMILIES[config.maneuver_family]


__all__ = ["FAMILIES", "ManeuverFamily", "family_of"]
