"""The vertical family (``vc``) behind the maneuver-family interface (:class:`VerticalFamily`).

:func:`plan_own_vertical_maneuver` is one UAV's decision from its own observations in Drake: the
record of :func:`drake_ca.core.maneuvers.plan_own_maneuver`, with the own plan from
:func:`drake_ca.core.vertical.plan.plan_vertical` and 3-D coefficients from
:func:`drake_ca.core.vertical.plan.vertical_trajectory_coefficients`; :func:`check_altitude_band`
refuses a band that reaches the ground at the flown cruise altitude.

Both UAVs run it on swapped observations. The canonical inputs, tau, the breaks and the
magnitude are computed with the same formulas from exactly negated relative states, so they
are bitwise equal on both UAVs, and the roles (the config's ``role_rule``,
:func:`drake_ca.core.vertical.plan.a_takes_reference_role`) are complementary
(``tests/systems/test_vertical_flight.py``). The record's ``is_reference`` is the SC reference
rule's, whatever the role rule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from drake_ca.core.config import EncounterConfig, VerticalEncounterConfig, as_vertical_config
from drake_ca.core.encounter import Encounter
from drake_ca.core.errors import check_range
from drake_ca.core.maneuvers import decision_context
from drake_ca.core.policy import VC
from drake_ca.core.portable import norm
from drake_ca.core.vertical.plan import plan_vertical, vertical_trajectory_coefficients

MIDDLE = 2
"""The ``role`` of the three-level protocol's middle level (+1 top, -1 bottom)."""


def plan_own_vertical_maneuver(p_own, v_own, p_other, v_other, *, t_now_s, outputs,
                               config: EncounterConfig, upper: bool | None = None,
                               hedge_push_g: float = 0.0, middle_push_g: float = 0.0,
                               wrap_deg: float = 2.9, climb_band_m: float = 0.0) -> dict:
    """What one UAV does at its decision instant under the vertical strategy.

    Args:
        p_own, v_own, p_other, v_other: horizontal states ``(2,)`` observed at ``t_now_s``.
        t_now_s: the decision instant t1 (absolute simulation time).
        outputs: the policy's raw output ``(3,)``; output 0 is the magnitude (metres for the
            ``bump`` profile, the climber's push in g for ``step``), clipped to
            [0, magnitude_bound] (:meth:`VerticalFamily.decode`).
        config: a ``vc`` encounter configuration (the vertical settings of
            :class:`drake_ca.core.config.VerticalEncounterConfig`, defaults if absent).
        upper, hedge_push_g: the protocol (:class:`drake_ca.core.sensing.ProtocolConfig`): the role a
            broadcast identity orders (None: the role rule) and the lower role's first climb.
        middle_push_g, wrap_deg: three levels: a UAV whose own course is within ``wrap_deg`` of the
            0/360 deg wrap takes the middle level (``role`` :data:`MIDDLE`), climbing at
            ``middle_push_g`` first.
        climb_band_m: > 0: the climbs keep to this band above the cruise altitude (the push
            fraction of the step profile), not the config's.

    Returns:
        dict as :func:`drake_ca.core.maneuvers.plan_own_maneuver` (``strategy`` "vc",
        ``role`` +1 climbs (the upper), -1 descends (the lower), 0 level), with ``breaks`` (absolute, (S + 1,); the
        vertical timing's) and ``coefficients`` ``(S, 8, 3)`` normalised (S = 4, or 5 for the
        ``step`` profile): x, y of the own line plus z = role x offset x bump relative to the
        cruise altitude (0 on the line).
    """
    enc = Encounter(*(np.asarray(x, dtype=float) for x in (p_own, v_own, p_other, v_other)))
    sep = float(norm(enc.p_b - enc.p_a))
    ctx = decision_context(enc, detection_range_m=max(sep, 1e-9), config=config)
    _, magnitude = VERTICAL.decode(outputs, config)
    course = math.degrees(math.atan2(float(enc.v_a[1]), float(enc.v_a[0]))) % 360.0
    middle = middle_push_g > 0.0 and upper is None and min(course, 360.0 - course) < wrap_deg
    if middle:  # planned as a lower role climbing at the middle level
        upper, hedge_push_g = False, middle_push_g
    if climb_band_m > 0.0:
        config = replace(as_vertical_config(config), altitude_band_m=float(climb_band_m))
    plan = plan_vertical(ctx, magnitude, config=config, a_upper=upper, hedge_push_g=hedge_push_g)
    record = {
        "active": bool(ctx.active),
        "strategy": "vc",
        "magnitude": float(plan.magnitude),
        "heading_change_deg": 0.0,
        "role": MIDDLE if middle and ctx.active else int(plan.role_a),
        "is_reference": bool(ctx.a_is_reference),
        "inputs": ctx.inputs.tolist(),
    }
    if ctx.active:
        record["breaks"] = plan.context.breaks_s + t_now_s
        record["coefficients"] = vertical_trajectory_coefficients(plan, "a", altitude_m=0.0)
    return record


def check_altitude_band(config: EncounterConfig, altitude_m: float) -> None:
    """Raise a one-line ValueError unless the config's band lies above the ground.

    A vertical plan descends at most ``altitude_band_m`` below the cruise altitude
    (docs/vertical.md), so it is flown only when the band is in (0, altitude_m).
    """
    check_range("altitude_band_m", as_vertical_config(config).altitude_band_m, 0.0, float(altitude_m),
                low_open=True, high_open=True)


@dataclass(frozen=True)
class VerticalFamily:
    """The vertical family (:class:`drake_ca.core.family.ManeuverFamily`; docs/vertical.md)."""

    name: str = "vc"
    dimensions: int = 3
    monitors: bool = True
    has_required_range: bool = True
    """R_req (:mod:`drake_ca.core.required_range`) is defined for this family."""
    config_class: type = VerticalEncounterConfig

    def altitude_band_m(self, config: EncounterConfig) -> float:
        """The half-width of the altitude band its plans keep to (m)."""
        return as_vertical_config(config).altitude_band_m

    def decode(self, outputs, config: EncounterConfig):
        """``(strategy, magnitude)``: VC, and output 0 (the dV slot) clipped to
        [0, magnitude_bound] (m for the ``bump`` profile, the climber's push in g for ``step``)."""
        outputs = np.asarray(outputs, dtype=float)
        bound = as_vertical_config(config).magnitude_bound
        return np.full(outputs.shape[:-1], VC), np.clip(np.nan_to_num(outputs[..., 0]), 0.0, bound)

    def plan(self, ctx, outputs, idx=None, *, config: EncounterConfig, flyability=None):
        """``(strategy, magnitude, plan)`` of raw policy outputs (the geometric model); with ``idx``
        the plan is of those flat rows of the outputs (``ctx`` holds just them)."""
        if flyability is not None and not getattr(flyability, "covers_vertical", False):
            raise ValueError("flyability does not cover the vertical strategy (maneuver_family 'vc'); "
                             "use drake_ca.core.vertical.flyability.VerticalFlyability")
        strategy, magnitude = self.decode(outputs, config)
        chosen = magnitude if idx is None else magnitude.ravel()[idx]
        return strategy, magnitude, plan_vertical(ctx, chosen, config=config)

    def plan_own(self, p_own, v_own, p_other, v_other, *, t_now_s, outputs, config: EncounterConfig,
                 **protocol) -> dict:
        """One UAV's decision in Drake (:func:`plan_own_vertical_maneuver`): ``protocol`` its
        ``upper``, ``hedge_push_g``, ``middle_push_g`` and ``wrap_deg``."""
        return plan_own_vertical_maneuver(p_own, v_own, p_other, v_other, t_now_s=t_now_s, outputs=outputs,
                                          config=config, **protocol)

    def horizon_time_s(self, t_min_s: float, d_min_m: float, closing_speed_sq: float,
                       conflict_distance_m: float) -> float:
        """The predicted entry within the conflict distance, if before the closest approach (plain
        floats; :func:`drake_ca.core.encounter.horizon_time_s`)."""
        if closing_speed_sq > 0.0 and d_min_m < conflict_distance_m:
            return max(t_min_s - math.sqrt(conflict_distance_m**2 - d_min_m**2) / math.sqrt(closing_speed_sq), 0.0)
        return t_min_s

    def check_altitude(self, config: EncounterConfig, altitude_m: float) -> None:
        """:func:`check_altitude_band`."""
        check_altitude_band(config, altitude_m)


VERTICAL = VerticalFamily()
"""The vertical family."""


__all__ = ["MIDDLE", "VERTICAL", "VerticalFamily", "check_altitude_band", "plan_own_vertical_maneuver"]
