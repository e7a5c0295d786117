"""One UAV's vertical decision from its own observations (the ``vc`` family in Drake).

:func:`plan_own_vertical_maneuver` is :func:`drake_ca.core.maneuvers.plan_own_maneuver` for
``maneuver_family = "vc"``: the same record, with the own plan from
:func:`drake_ca.core.vertical.plan_vertical` and 3-D coefficients from
:func:`drake_ca.core.vertical.vertical_trajectory_coefficients`. It is a module of its own
because :mod:`drake_ca.core.vertical` imports :mod:`drake_ca.core.maneuvers` (its context and
plan types): a vc branch inside ``plan_own_maneuver`` would make the two modules import each
other. :func:`plan_own_decision` picks the planner by the family; :func:`check_altitude_band`
refuses a band that reaches the ground at the flown cruise altitude.

Both UAVs run it on swapped observations. The canonical inputs, tau, the breaks and the
magnitude are computed with the same formulas from exactly negated relative states, so they
are bitwise equal on both UAVs, and the roles (the config's ``role_rule``,
:func:`drake_ca.core.vertical.a_takes_reference_role`) are complementary
(``tests/systems/test_vertical_flight.py``). The record's ``is_reference`` is the SC reference
rule's, whatever the role rule.
"""

from __future__ import annotations

import numpy as np

from drake_ca.core.config import EncounterConfig, as_vertical_config
from drake_ca.core.encounter import Encounter
from drake_ca.core.errors import check_range
from drake_ca.core.maneuvers import decision_context, plan_own_maneuver
from drake_ca.core.policy import decode_decision
from drake_ca.core.portable import norm
from drake_ca.core.vertical import plan_vertical, vertical_trajectory_coefficients


def plan_own_vertical_maneuver(p_own, v_own, p_other, v_other, *, t_now_s, outputs,
                               config: EncounterConfig) -> dict:
    """What one UAV does at its decision instant under the vertical strategy.

    Args:
        p_own, v_own, p_other, v_other: horizontal states ``(2,)`` observed at ``t_now_s``.
        t_now_s: the decision instant t1 (absolute simulation time).
        outputs: the policy's raw output ``(3,)``; output 0 is the magnitude (metres for the
            ``bump`` profile, the climber's push in g for ``step``), clipped to
            [0, magnitude_bound] (:func:`drake_ca.core.policy.decode_decision`).
        config: a ``vc`` encounter configuration (the vertical settings of
            :class:`drake_ca.core.config.VerticalEncounterConfig`, defaults if absent).

    Returns:
        dict as :func:`drake_ca.core.maneuvers.plan_own_maneuver` (``strategy`` "vc",
        ``role`` +1 climbs, -1 descends, 0 level), with ``breaks`` (absolute, (S + 1,); the
        vertical timing's) and ``coefficients`` ``(S, 8, 3)`` normalised (S = 4, or 5 for the
        ``step`` profile): x, y of the own line plus z = role x offset x bump relative to the
        cruise altitude (0 on the line).
    """
    enc = Encounter(*(np.asarray(x, dtype=float) for x in (p_own, v_own, p_other, v_other)))
    sep = float(norm(enc.p_b - enc.p_a))
    ctx = decision_context(enc, detection_range_m=max(sep, 1e-9), config=config)
    _, magnitude = decode_decision(np.asarray(outputs, dtype=float), config)
    plan = plan_vertical(ctx, magnitude, config=config)
    record = {
        "active": bool(ctx.active),
        "strategy": "vc",
        "magnitude": float(plan.magnitude),
        "heading_change_deg": 0.0,
        "role": int(plan.role_a),
        "is_reference": bool(ctx.a_is_reference),
        "inputs": ctx.inputs.tolist(),
    }
    if ctx.active:
        record["breaks"] = plan.context.breaks_s + t_now_s
        record["coefficients"] = vertical_trajectory_coefficients(plan, "a", altitude_m=0.0)
    return record


def check_altitude_band(config: EncounterConfig, altitude_m: float) -> None:
    """Raise a one-line ValueError unless a ``vc`` config's band lies above the ground.

    A vertical plan descends at most ``altitude_band_m`` below the cruise altitude
    (docs/vertical.md), so it is flown only when the band is in (0, altitude_m). The lateral
    families have no band and always pass.
    """
    if config.maneuver_family == "vc":
        check_range("altitude_band_m", as_vertical_config(config).altitude_band_m, 0.0, float(altitude_m),
                    low_open=True, high_open=True)


def plan_own_decision(p_own, v_own, p_other, v_other, *, t_now_s, outputs, config: EncounterConfig) -> dict:
    """:func:`plan_own_vertical_maneuver` for the ``vc`` family, else
    :func:`drake_ca.core.maneuvers.plan_own_maneuver` (same arguments, same record)."""
    planner = plan_own_vertical_maneuver if config.maneuver_family == "vc" else plan_own_maneuver
    return planner(p_own, v_own, p_other, v_other, t_now_s=t_now_s, outputs=outputs, config=config)


__all__ = ["check_altitude_band", "plan_own_decision", "plan_own_vertical_maneuver"]
