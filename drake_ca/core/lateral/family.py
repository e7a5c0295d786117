"""The lateral families (``sc/dc``, ``sc+dc``) behind the maneuver-family interface.

Their plans are the original line plus an offset along it (SC) and across it (DC) times the
shared min-snap bump (:mod:`drake_ca.core.maneuvers`); their Drake decision is
:func:`drake_ca.core.maneuvers.plan_own_maneuver`; they fly at the cruise altitude (2-row plans)
and have no monitor and no R_req.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_ca.core.config import EncounterConfig
from drake_ca.core.maneuvers import plan_encounter, plan_own_maneuver
from drake_ca.core.policy import decode_lateral, decode_maneuver


@dataclass(frozen=True)
class LateralFamily:
    """A lateral family: ``combined`` picks ``sc+dc`` (both magnitudes act together) over ``sc/dc``."""

    name: str
    combined: bool
    dimensions: int = 2
    monitors: bool = False
    has_required_range: bool = False
    config_class: type = EncounterConfig

    def altitude_band_m(self, config: EncounterConfig) -> None:
        """No band: the plans stay at the cruise altitude."""
        return None

    def decode(self, outputs, config: EncounterConfig):
        """``(strategy, magnitude)`` (:func:`drake_ca.core.policy.decode_lateral`)."""
        return decode_lateral(outputs, config, combined=self.combined)

    def plan(self, ctx, outputs, idx=None, *, config: EncounterConfig, flyability=None):
        """``(strategy, magnitude, plan)`` of raw policy outputs (the geometric model); with ``idx``
        the plan is of those flat rows of the outputs (``ctx`` holds just them)."""
        pick = (lambda x: x) if idx is None else (lambda x: x.ravel()[idx])  # noqa: E731
        if self.combined:
            strategy, magnitude, heading = decode_maneuver(outputs, config, combined=True)
            return strategy, magnitude, plan_encounter(ctx, pick(strategy), pick(magnitude), pick(heading))
        strategy, magnitude = self.decode(outputs, config)
        return strategy, magnitude, plan_encounter(ctx, pick(strategy), pick(magnitude))

    def plan_own(self, p_own, v_own, p_other, v_other, *, t_now_s, outputs, config: EncounterConfig,
                 **protocol) -> dict:
        """One UAV's decision in Drake (:func:`drake_ca.core.maneuvers.plan_own_maneuver`; the
        vertical protocol's ``upper`` and ``hedge_push_g`` do not apply)."""
        return plan_own_maneuver(p_own, v_own, p_other, v_other, t_now_s=t_now_s,
                                 outputs=np.asarray(outputs, dtype=float), config=config, combined=self.combined)

    def horizon_time_s(self, t_min_s: float, d_min_m: float, closing_speed_sq: float,
                       conflict_distance_m: float) -> float:
        """The closest approach (the paper's horizon)."""
        return t_min_s

    def check_altitude(self, config: EncounterConfig, altitude_m: float) -> None:
        """Nothing to check: no plan leaves the cruise altitude."""


SC_DC = LateralFamily("sc/dc", combined=False)
"""The paper's family: the network picks a speed or a heading change."""
SC_PLUS_DC = LateralFamily("sc+dc", combined=True)
"""Speed and heading change together (docs/model.md, "Combined maneuver")."""

__all__ = ["SC_DC", "SC_PLUS_DC", "LateralFamily"]
