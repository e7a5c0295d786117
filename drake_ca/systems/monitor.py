"""The monitor's check after a decision (docs/safety.md, "Monitor"): predict, and escape if needed.

:func:`monitor_check` is the body of :class:`drake_ca.systems.decision.DecisionSystem`'s
update once the UAV has decided and its observation model has ``monitor`` on (``vc`` only): it
estimates the peer, predicts the separation between the own current plan and the peer at
constant velocity, and when that falls below d_col + ``monitor_margin_m`` plans an escape
(:mod:`drake_ca.core.vertical_escape`), records it and outputs it as the new plan.
Two options (off by default): ``monitor_hold_clear_m`` keeps a held offset until the peer is
estimated clear horizontally (``"hold"`` records, not escapes), ``monitor_early_vz_m_s`` acts on
incoherent roles before the grace (docs/safety.md "Monitor", steps 2 and 6).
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
    PREDICTION_STEP_S,
    choose_sense,
    clearing_time,
    closest_approach_time,
    escape_coefficients,
    evaluate,
    plan_escape,
    predicted_min_separation,
)
from drake_ca.systems.decision_state import DecisionRecord, plan_trajectory
from drake_ca.systems.trajectory import Plan

HOLD_REST_M_S = 1e-3
"""The own plan counts as holding (at rest) where its planned |vz| is below this."""
HOLD_MIN_OFFSET_M = 0.5
"""A hold is extended only if its offset from the cruise altitude is at least this."""
HOLD_LEAVE_M = 0.01
"""The plan leaves its hold where its z is this far from the held z."""
HOLD_PREDICTION_S = 1.0
"""While holding, the prediction runs to at most this long after the check (plus
``PREDICTION_AFTER_S``)."""
HOLD_EXTRA_S = 1.0
"""An extended hold lasts this long past the estimated clearing time (a re-plan only when the
current hold ends before that time: the extensions are monotone, not one per check)."""


def _fly(system, context, state, setup, esc, c, record, mon, *, done):
    """Output ``esc`` (world coefficients ``c``) as the new plan and append ``record``."""
    out = c.copy()
    if setup.frame_heading_rad:
        out[..., :2] = world_to_frame_xy(out[..., :2], setup.frame_heading_rad)
    version = context.get_abstract_state(system._plan_index).get_value().version
    state.get_mutable_abstract_state(system._plan_index).set_value(
        Plan(version + 1, plan_trajectory(esc.breaks_s, out)))
    records = context.get_abstract_state(system._record_index).get_value() + (record,)
    state.get_mutable_abstract_state(system._record_index).set_value(records)
    state.get_mutable_abstract_state(system._monitor_index).set_value(
        (replace(mon, breaks_s=esc.breaks_s, coefficients=c, done=done),))


def _extend_hold(system, context, state, setup, cfg, mon, t, t_clear, p_line, v_line, p_oth, v_oth):
    """Keep a held offset until ``t_clear``, when the peer is estimated clear (``monitor_hold_clear_m``).

    Only a plan that rests now and then only returns to the cruise altitude is extended (not
    an escape still to push, nor one that reverses through the cruise altitude). Returns
    whether the plan was extended (a ``"hold"`` record, not an escape).
    """
    if mon.breaks_s is None:
        return False
    breaks, coeffs = mon.breaks_s, mon.coefficients
    z, vz = (float(evaluate(breaks, coeffs, [t], k)[0, 2]) for k in (0, 1))
    offset = z - system._altitude_m
    if abs(vz) > HOLD_REST_M_S or abs(offset) < HOLD_MIN_OFFSET_M:
        return False
    sense = 1 if offset > 0.0 else -1
    rest = sense * (evaluate(breaks, coeffs, np.arange(t, max(breaks[-1], t) + 0.05, 0.05))[:, 2]
                    - system._altitude_m)
    if np.max(rest) > abs(offset) + HOLD_LEAVE_M or np.min(rest) < -HOLD_LEAVE_M:
        return False  # the plan moves away or reverses: an escape, not a hold and return
    ahead = np.arange(t, t_clear + 1e-9, PREDICTION_STEP_S * 10)
    if np.max(np.abs(evaluate(breaks, coeffs, ahead)[:, 2] - z)) < HOLD_LEAVE_M:
        return False  # the current plan holds past the clearing time already
    g = cfg.vehicle.gravity_m_s2
    push = (cfg.max_push_g if sense > 0 else cfg.descent_push_g) * g
    esc = plan_escape(t0_s=t, z0_m=z, vz0_m_s=0.0, az0_m_s2=0.0, sense=sense, push_m_s2=push,
                      brake_m_s2=push / cfg.brake_ratio, t_cpa_s=t, reaction_s=0.0,
                      hold_s=t_clear + HOLD_EXTRA_S - t, cruise_altitude_m=system._altitude_m,
                      band_m=cfg.altitude_band_m)
    c = escape_coefficients(esc, p_line, v_line, t)
    own = system._own.Eval(context)
    record = DecisionRecord(
        time_s=t, active=True, strategy="hold", magnitude=0.0, role=sense, is_reference=False, inputs=(),
        separation_m=float(math.hypot(*(p_oth[0:2] - own[0:2]))), breaks_s=tuple(esc.breaks_s.tolist()))
    _fly(system, context, state, setup, esc, c, record, mon, done=False)
    return True


def _own_sense(records) -> int:
    """The sense of the own current vertical plan: the latest active record's role (0: none)."""
    last = records[-1]
    return int(last.role) if last.active and last.role in (1, -1) else 0


CONFIRM_BEFORE_PUSH_S = 0.005
"""The role is confirmed at the first report less than this before the decision's push."""


def _confirm(system, context, state, setup, mon, t, p_oth, v_oth):
    """``monitor_confirm_role``: add the report's velocity to the mean; at the last report before
    the push take the decision again with the mean reported velocity, which has averaged every
    report since the decision (the peer flies straight until someone pushes). The plan is still
    level then, so a changed role reverses nothing, but it is a new plan: its push starts a
    reaction time after the confirmation, 0.1 s after the peer's (docs/safety.md, "Monitor")."""
    total = (mon.velocity_sum[0] + float(v_oth[0]), mon.velocity_sum[1] + float(v_oth[1]))
    mon = replace(mon, velocity_sum=total, reports=mon.reports + 1)
    if t < mon.confirm_s - CONFIRM_BEFORE_PUSH_S:
        state.get_mutable_abstract_state(system._monitor_index).set_value((mon,))
        return EventStatus.Succeeded()
    if not system.confirm_role(context, state, t, setup, p_oth, np.array(total) / mon.reports):
        state.get_mutable_abstract_state(system._monitor_index).set_value((replace(mon, confirm_s=math.nan),))
    return EventStatus.Succeeded()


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
    if not math.isnan(mon.confirm_s):
        return _confirm(system, context, state, setup, mon, t, p_oth, v_oth)
    cfg = as_vertical_config(system._config)
    nom = system._evaluators(setup.nominal_plan).reference(t, 0.0)
    p_line, v_line = np.array(nom[0:2]), np.array(nom[3:5])
    t_cpa = closest_approach_time(p_line, v_line, p_oth, v_oth, t)
    mon_state = state.get_mutable_abstract_state(system._monitor_index)
    records = context.get_abstract_state(system._record_index).get_value()
    escapes = sum(r.strategy == "escape" for r in records)
    d_h = math.hypot(*(p_oth[0:2] - p_line))
    d_act = cfg.collision_distance_m + obs.monitor_margin_m
    near = obs.monitor_until_clear_m > 0.0 and d_h < d_act + obs.monitor_until_clear_m
    holding = obs.monitor_hold_clear_m > 0.0 and d_h < d_act + obs.monitor_hold_clear_m
    t_clear = clearing_time(p_line, v_line, p_oth, v_oth, t, d_act + obs.monitor_hold_clear_m) if holding else t
    if t_cpa <= t:
        if not (near or holding):  # the predicted closest approach has passed: no more actions
            mon_state.set_value((replace(mon, done=True),))
            return EventStatus.Succeeded()
        t_cpa = t  # still close: the prediction is noise (near parallel); keep watching
    if holding and _extend_hold(system, context, state, setup, cfg, mon, t, t_clear, p_line, v_line,
                                p_oth, v_oth):
        return EventStatus.Succeeded()
    if escapes >= MAX_ESCAPES:  # only the holds go on (monitor_hold_clear_m)
        return EventStatus.Succeeded()
    own_sense = _own_sense(records)
    # Incoherent roles: a peer clearly moving the own plan's way is a fact, not a peer still
    # accelerating into its role, so the grace need not wait for it (monitor_early_vz_m_s).
    early = (obs.monitor_early_vz_m_s > 0.0 and escapes == 0 and own_sense != 0
             and own_sense * float(v_oth[2]) > obs.monitor_early_vz_m_s)
    if t < mon.grace_s and not early:
        return EventStatus.Succeeded()
    if mon.breaks_s is None:  # no maneuver: the own plan is the nominal line at cruise altitude
        breaks, coeffs = np.array([t, t + 1.0]), np.zeros((1, 8, 3))
        coeffs[0, 0, :2], coeffs[0, 1, :2], coeffs[0, 0, 2] = p_line, v_line, system._altitude_m
    else:
        breaks, coeffs = mon.breaks_s, mon.coefficients
    # Near parallel t_cpa is noise and the peer's vz noise grows without bound over a long
    # prediction: while holding, look only HOLD_PREDICTION_S ahead (the checks go on).
    t_end = (min(t_cpa, t_clear, t + HOLD_PREDICTION_S) if holding else t_cpa) + PREDICTION_AFTER_S
    d_pred, _ = predicted_min_separation(breaks, coeffs, p_oth, v_oth, t, t_end)
    if d_pred >= d_act and not early:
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
    if early and is_ref:  # the tie-break's winner keeps its sense: the peer reverses
        return EventStatus.Succeeded()
    g = cfg.vehicle.gravity_m_s2
    if holding:  # near parallel t_cpa is noise: time the escape by the clearing time (the holds extend it)
        t_push, hold_s = min(t_cpa, t_clear), HOLD_EXTRA_S
    else:
        t_push = t_cpa
        hold_s = max(cfg.hold_factor * max(t_cpa - t, cfg.reaction_time_s), 1.0 if near else 0.0)
    candidates = {}
    for sense, push in ((1, cfg.max_push_g * g), (-1, cfg.descent_push_g * g)):
        esc = plan_escape(t0_s=t, z0_m=z0, vz0_m_s=vz0, az0_m_s2=az0, sense=sense, push_m_s2=push,
                          brake_m_s2=push / cfg.brake_ratio, t_cpa_s=t_push, reaction_s=cfg.reaction_time_s,
                          hold_s=hold_s, cruise_altitude_m=system._altitude_m, band_m=cfg.altitude_band_m,
                          reverse_fully=obs.monitor_early_vz_m_s > 0.0)
        c = escape_coefficients(esc, p_line, v_line, t)
        candidates[sense] = (esc, c, predicted_min_separation(esc.breaks_s, c, p_oth, v_oth, t, t_end)[0])
    if early:  # the loser reverses, even where the constant-velocity prediction looks safe
        sense = -own_sense
    else:
        sense = choose_sense(own_vz_m_s=vz0, peer_vz_m_s=float(v_oth[2]), own_is_reference=is_ref,
                             separation_by_sense={k: v[2] for k, v in candidates.items()})
    esc, c, d_escape = candidates[sense]
    if d_escape < d_pred + MIN_GAIN_M and not early:  # no better than the current plan: keep it
        return EventStatus.Succeeded()
    record = DecisionRecord(
        time_s=t, active=True, strategy="escape", magnitude=esc.push_m_s2 / g, role=sense,
        is_reference=is_ref, inputs=(), separation_m=float(math.hypot(*(p_oth[0:2] - own[0:2]))),
        breaks_s=tuple(esc.breaks_s.tolist()))
    _fly(system, context, state, setup, esc, c, record, mon,
         done=escapes + 1 >= MAX_ESCAPES and not obs.monitor_hold_clear_m > 0.0)
    return EventStatus.Succeeded()


__all__ = ["monitor_check"]
