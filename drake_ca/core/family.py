"""The maneuver families behind one interface, and the registry that picks one from a config.

A family is what a network's outputs mean and how a UAV flies them: the lateral families of the
paper (``sc/dc``: a speed or a heading change; ``sc+dc``: both together;
:mod:`drake_ca.core.lateral`) and the vertical one (``vc``: one UAV climbs, the other descends;
:mod:`drake_ca.core.vertical`). Everything that differs between them is a member of
:class:`ManeuverFamily`, so the rest of the package asks the family instead of testing its name.
:func:`family_of` (from a config) and :func:`family_named` (from a file's name) are the one place
that maps a name to its family.
"""

from __future__ import annotations

from typing import Protocol

from drake_ca.core.config import MANEUVER_FAMILIES, EncounterConfig
from drake_ca.core.lateral.family import SC_DC, SC_PLUS_DC
from drake_ca.core.vertical.family import VERTICAL


class ManeuverFamily(Protocol):
    """What a maneuver family provides (implemented by :class:`drake_ca.core.lateral.family.LateralFamily`
    and :class:`drake_ca.core.vertical.family.VerticalFamily`)."""

    name: str
    """The config's ``maneuver_family``."""
    dimensions: int
    """2: plans and reports in x, y (the cruise altitude is fixed); 3: with z."""
    monitors: bool
    """A monitor (docs/safety.md) can watch and escape this family's plans."""
    has_required_range: bool
    """R_req (:mod:`drake_ca.core.required_range`) is defined for it."""
    config_class: type
    """The encounter config class that holds its settings."""

    def altitude_band_m(self, config: EncounterConfig) -> float | None: ...
    def decode(self, outputs, config: EncounterConfig): ...
    def plan(self, ctx, outputs, idx=None, *, config: EncounterConfig, flyability=None): ...
    def plan_own(self, p_own, v_own, p_other, v_other, *, t_now_s, outputs, config: EncounterConfig,
                 **protocol) -> dict: ...
    def horizon_time_s(self, t_min_s: float, d_min_m: float, closing_speed_sq: float,
                       conflict_distance_m: float) -> float: ...
    def check_altitude(self, config: EncounterConfig, altitude_m: float) -> None: ...


FAMILIES = {f.name: f for f in (SC_DC, SC_PLUS_DC, VERTICAL)}
"""The registry: every family by its config name."""
assert tuple(FAMILIES) == MANEUVER_FAMILIES


def family_named(name: str) -> ManeuverFamily:
    """The family called ``name``, or a one-line ValueError listing the names."""
    if name not in FAMILIES:
        raise ValueError(f"maneuver_family={name!r} is not allowed; use one of {', '.join(FAMILIES)}")
    return FAMILIES[name]


def family_of(config: EncounterConfig) -> ManeuverFamily:
    """The family ``config.maneuver_family`` names."""
    return FAMILIES[config.maneuver_family]


__all__ = ["FAMILIES", "ManeuverFamily", "family_named", "family_of"]
