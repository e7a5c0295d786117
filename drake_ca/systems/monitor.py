"""The monitor's check after a decision (docs/safety.md, "Monitor"): predict, and escape if needed.

:func:`monitor_check` is the body of :class:`drake_ca.systems.decision.DecisionSystem`'s
update once the UAV has decided and its observation model has ``monitor`` on (``vc`` only): it
estimates the peer, predicts the separation between the own current plan and the peer at
constant velocity, and when that falls below d_col + ``monitor_margin_m`` plans an escape
(:mod:`drake_ca.core.vertical_escape`), records it and outputs it as the new plan.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from pydrake.systems.framework import EventStatus

from drake_ca.core.config import as_vertical_config
from drake_ca.core.maneuvers import sees_other_on_left
from drake_ca.core.rotations import world_to_frame_xy
from drake_ca.core.vertical import course_order
from drake_ca.core.vertical_escape import (
    MAX_ESCAPES,
    MIN_GAIN_M,
    PREDICTION_AFTER_S,
    choose_sense,
    closest_approach_time,
    escape_coefficients,
    evaluate,
    plan_escape,
    predicted_min_separation,
)
from drake_ca.systems.decision_state import DecisionRecord, plan_trajectory
from drake_ca.systems.trajectory import Plan


def monitor_check(system, context, state):
    """One monitor check after the decision (module docstring, docs/safety.md "Monitor")."""
    mon = context.get_abstract_state(system._monitor_index).get_value()[0]
    if mon.done:
        return EventStatus.DidNothing()
    t = context.get_time()
    setup = system.get_setup(context)
    obs = setup.observation
    seen = system._observe_peer(context, state, t, obs)
    if seen is None:
        return EventStatus.Succeeded()
    p_oth, v_oth = seen
    cfg = as_vertical_config(system._config)
    nom = system._evaluators(setup.nominal_plan).reference(t, 0.0)
    p_line, v_line = np.array(nom[0:2]), np.array(nom[3:5])
    t_cpa = closest_approach_time(p_line, v_line, p_oth, v_oth, t)
    mon_state = state.get_mutable_abstract_state(system._monitor_index)
    near = obs.monitor_until_clear_m > 0.0 and math.hypot(*(p_oth[0:2] - p_line)) < (
        cfg.collision_distance_m + obs.monitor_margin_m + obs.monitor_until_clear_m)
    if t_cpa <= t:
        if not near:  # the predicted closest approach has passed: no more actions
            mon_state.set_value((replace(mon, done=True),))
            return EventStatus.Succeeded()
        t_cpa = t  # still close: the prediction is noise (near parallel); keep watching
    if t < mon.grace_s:
        return EventStatus.Succeeded()
    if mon.breaks_s is None:  # no maneuver: the own plan is the nominal line at cruise altitude
        breaks, coeffs = np.array([t, t + 1.0]), np.zeros((1, 8, 3))
        coeffs[0, 0, :2], coeffs[0, 1, :2], coeffs[0, 0, 2] = p_line, v_line, system._altitude_m
    else:
        breaks, coeffs = mon.breaks_s, mon.coefficients
    t_end = t_cpa + PREDICTION_AFTER_S
    d_pred, _ = predicted_min_separation(breaks, coeffs, p_oth, v_oth, t, t_end)
    if d_pred >= cfg.collision_distance_m + obs.monitor_margin_m:
        return EventStatus.Succeeded()
    z0, vz0, az0 = (float(evaluate(breaks, coeffs, [t], k)[0, 2]) for k in (0, 1, 2))
    own = system._own.Eval(context)
    # The tie-break is the role rule the decision did not use: where the decision's rule
    # failed (it is why both move the same way), the other one is robust (docs/safety.md).
    if cfg.role_rule == "reference":
        is_ref = bool(course_order(own[6:8], v_oth[0:2], min_deg=cfg.course_rule_min_deg,
                                   fallback=sees_other_on_left(own[0:2], own[6:8], p_oth[0:2], v_oth[0:2])))
    else:
        is_ref = bool(sees_other_on_left(own[0:2], own[6:8], p_oth[0:2], v_oth[0:2]))
    g = cfg.vehicle.gravity_m_s2
    candidates = {}
    for sense, push in ((1, cfg.max_push_g * g), (-1, cfg.descent_push_g * g)):
        esc = plan_escape(t0_s=t, z0_m=z0, vz0_m_s=vz0, az0_m_s2=az0, sense=sense, push_m_s2=push,
                          brake_m_s2=push / cfg.brake_ratio, t_cpa_s=t_cpa, reaction_s=cfg.reaction_time_s,
                          hold_s=max(cfg.hold_factor * max(t_cpa - t, cfg.reaction_time_s),
                                     1.0 if near else 0.0),
                          cruise_altitude_m=system._altitude_m, band_m=cfg.altitude_band_m)
        c = escape_coefficients(esc, p_line, v_line, t)
        candidates[sense] = (esc, c, predicted_min_separation(esc.breaks_s, c, p_oth, v_oth, t, t_end)[0])
    sense = choose_sense(own_vz_m_s=vz0, peer_vz_m_s=float(v_oth[2]), own_is_reference=is_ref,
                         separation_by_sense={k: v[2] for k, v in candidates.items()})
    esc, c, d_escape = candidates[sense]
    if d_escape < d_pred + MIN_GAIN_M:  # no better than the current plan: keep it
        return EventStatus.Succeeded()
    out = c.copy()
    if setup.frame_heading_rad:
        out[..., :2] = world_to_frame_xy(out[..., :2], setup.frame_heading_rad)
    version = context.get_abstract_state(system._plan_index).get_value().version
    state.get_mutable_abstract_state(system._plan_index).set_value(
        Plan(version + 1, plan_trajectory(esc.breaks_s, out)))
    records = context.get_abstract_state(system._record_index).get_value()
    record = DecisionRecord(
        time_s=t, active=True, strategy="escape", magnitude=esc.push_m_s2 / g, role=sense,
        is_reference=is_ref, inputs=(), separation_m=float(math.hypot(*(p_oth[0:2] - own[0:2]))),
        breaks_s=tuple(esc.breaks_s.tolist()))
    records = records + (record,)
    state.get_mutable_abstract_state(system._record_index).set_value(records)
    mon_state.set_value((replace(mon, breaks_s=esc.breaks_s, coefficients=c,
                                 done=len(records) - 1 >= MAX_ESCAPES),))
    return EventStatus.Succeeded()


__all__ = ["monitor_check"]
