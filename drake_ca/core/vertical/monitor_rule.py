"""The monitor's rule after a vertical decision (docs/safety.md, "Monitor"), in plain values.

At each of its checks the monitor predicts the separation between the own current plan (exact)
and the peer at its estimated constant velocity until :data:`PREDICTION_AFTER_S` after the
predicted horizontal closest approach; below d_col + ``margin_m`` it escapes
(:mod:`drake_ca.core.vertical.escape`). It waits first (a grace) until a cooperating peer pushing
at even the descent push would show 2 x 0.5 m/s, plus the latency and
:data:`MONITOR_LAG_PERIODS` sensor periods; at most :data:`MAX_ESCAPES` escapes; none after the
predicted closest approach. Two options (off by default): ``hold_clear_m`` keeps a held offset
until the peer is estimated clear horizontally (``"hold"`` records, not escapes), and
``early_vz_m_s`` acts on incoherent roles before the grace (docs/safety.md, steps 2 and 6).

The hedge's resolution (docs/protocol.md) is :mod:`drake_ca.core.vertical.hedge_resolution`;
a resolved UAV makes no more escapes, only holds (``escapes_off``): the regular check's
constant-velocity prediction reads a peer still reversing its first climb as a conflict.

:func:`check` is the whole rule: it reads the monitor's memory (:class:`MonitorState`), the
records so far and this tick's estimate, and returns what to do (:class:`Action`). The Drake
system that applies it is :class:`drake_ca.systems.monitor.Monitor`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from drake_ca.core.config import VerticalEncounterConfig
from drake_ca.core.maneuvers import sees_other_on_left
from drake_ca.core.sensing import MonitorConfig
from drake_ca.core.vertical.escape import (
    MAX_ESCAPES,
    MIN_GAIN_M,
    PREDICTION_AFTER_S,
    PREDICTION_STEP_S,
    VERTICAL_SPEED_THRESHOLD_M_S,
    Escape,
    choose_sense,
    clearing_time,
    closest_approach_time,
    escape_coefficients,
    evaluate,
    evaluate_with_velocity,
    plan_escape,
    predicted_min_separation,
)
from drake_ca.core.vertical.plan import course_order

MONITOR_LAG_PERIODS = 5
"""The grace ends this many sensor periods (plus the latency) after a peer pushing at the
descent push would exceed twice the vertical-speed threshold."""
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
CONFIRM_BEFORE_PUSH_S = 0.005
"""``confirm_role``: the role is confirmed at the first report less than this before the push."""


@dataclass(frozen=True)
class MonitorState:
    """The monitor's memory after the decision: the own current plan in the world frame
    (normalised coefficients ``(S, 8, 3)``, absolute z; None: the nominal line), the end of the
    grace, and whether it is done (closest approach passed with the peer not near, or
    :data:`MAX_ESCAPES` used without ``hold_clear_m``, whose holds go on)."""

    breaks_s: np.ndarray | None
    coefficients: np.ndarray | None
    grace_s: float
    done: bool = False
    confirm_s: float = math.nan
    """With ``confirm_role``: the decision's push start (t1 + reaction time), before which the
    role is confirmed (NaN: confirmed, or not asked)."""
    velocity_sum: tuple = (0.0, 0.0)
    """Sum of the peer's reported horizontal velocities since the decision (for the confirmation)."""
    reports: int = 0
    hedge_pending: int = 0
    """The hedge's level still to resolve (:func:`resolve_hedge`): the decision's role (+1 top,
    2 middle, -1 bottom), 0 none."""
    peer_onset_s: float = math.nan
    """The hedge: the time of the first report of the peer's current run of |vz| above
    :data:`VERTICAL_SPEED_THRESHOLD_M_S` (NaN: the peer is level)."""
    watch_until_s: float = math.nan
    """The hedge: a lower level's climb against a peer that had not pushed, watched until this time
    (the predicted closest approach) for a push of a twin that decided later (NaN: not watching)."""
    escapes_off: bool = False
    """No more escapes (the hedge's upper once resolved: its climb is the best it can do against any
    peer but another upper); holds go on."""
    first_modes: tuple = ()
    """``ProtocolConfig.other_threats``: ``((peer index, displaced), ...)``, whether the pair was
    displaced at the tick each other peer first came into range and conflict (the tick at which that
    peer's own decision read it)."""
    other_escapes: int = 0
    """``ProtocolConfig.other_threats``: the escapes made against peers other than the one decided
    against (:mod:`drake_ca.core.vertical.other_threats`)."""

    def __deepcopy__(self, memo) -> MonitorState:
        return self  # immutable by convention


def grace_end_s(decision_time_s: float, config: VerticalEncounterConfig, *, latency_s: float,
                period_s: float) -> float:
    """When the monitor of a decision taken at ``decision_time_s`` may first escape (module
    docstring): the reaction time, then until a peer pushing at the descent push shows twice the
    vertical-speed threshold, reported ``latency_s`` later, plus :data:`MONITOR_LAG_PERIODS` x
    ``period_s``. (Summed from the decision time, in this order: the monitor's ticks compare
    against it.)"""
    return (decision_time_s + config.reaction_time_s
            + 2.0 * VERTICAL_SPEED_THRESHOLD_M_S / (config.descent_push_g * config.vehicle.gravity_m_s2)
            + latency_s + MONITOR_LAG_PERIODS * period_s)


def initial_state(decision_time_s: float, breaks_s, coefficients, *, config: VerticalEncounterConfig,
                  monitor: MonitorConfig, latency_s: float, period_s: float, confirm: bool = True,
                  hedge: int = 0) -> MonitorState:
    """The memory at a decision taken at ``decision_time_s`` (its world plan; module docstring);
    ``hedge``: the hedge level to resolve (the decision's role: +1 top, 2 middle, -1 bottom; 0 none)."""
    t = decision_time_s
    grace = grace_end_s(t, config, latency_s=latency_s, period_s=period_s)
    confirm_s = t + config.reaction_time_s if confirm and monitor.confirm_role else math.nan
    return MonitorState(breaks_s, coefficients, grace_s=grace, confirm_s=confirm_s, hedge_pending=int(hedge))


@dataclass(frozen=True)
class Action:
    """What one check decides: the new memory, and a new own plan (an escape or a hold) with the
    record fields of its :class:`drake_ca.systems.decision_state.DecisionRecord` (None: keep)."""

    state: MonitorState
    escape: Escape | None = None
    coefficients: np.ndarray | None = None
    """The new plan's world coefficients (``escape_coefficients``)."""
    record: dict | None = None


def band_of(sense: int, config: VerticalEncounterConfig, climb_band_m: float = 0.0) -> float:
    """The band a plan of ``sense`` keeps to: ``climb_band_m`` for a climb when given, else the
    config's ``altitude_band_m``."""
    return climb_band_m if sense > 0 and climb_band_m > 0.0 else config.altitude_band_m


def _own_sense(records) -> int:
    """The sense of the own current vertical plan: the latest active record's role (0: none)."""
    last = records[-1]
    return int(last.role) if last.active and last.role in (1, -1) else 0


def _hold(mon, cfg, altitude_m, t, t_clear, p_line, v_line, sep_m, climb_band_m=0.0):
    """A longer hold of the current plan until ``t_clear`` (``hold_clear_m``), or None: only a
    plan that rests now and then only returns to the cruise altitude is extended."""
    if mon.breaks_s is None:
        return None
    breaks, coeffs = mon.breaks_s, mon.coefficients
    p, v = evaluate_with_velocity(breaks, coeffs, [t])
    z, vz = float(p[0, 2]), float(v[0, 2])
    offset = z - altitude_m
    if abs(vz) > HOLD_REST_M_S or abs(offset) < HOLD_MIN_OFFSET_M:
        return None
    sense = 1 if offset > 0.0 else -1
    rest = sense * (evaluate(breaks, coeffs, np.arange(t, max(breaks[-1], t) + 0.05, 0.05))[:, 2] - altitude_m)
    if np.max(rest) > abs(offset) + HOLD_LEAVE_M or np.min(rest) < -HOLD_LEAVE_M:
        return None  # the plan moves away or reverses: an escape, not a hold and return
    ahead = np.arange(t, t_clear + 1e-9, PREDICTION_STEP_S * 10)
    if np.max(np.abs(evaluate(breaks, coeffs, ahead)[:, 2] - z)) < HOLD_LEAVE_M:
        return None  # the current plan holds past the clearing time already
    g = cfg.vehicle.gravity_m_s2
    push = (cfg.max_push_g if sense > 0 else cfg.descent_push_g) * g
    esc = plan_escape(t0_s=t, z0_m=z, vz0_m_s=0.0, az0_m_s2=0.0, sense=sense, push_m_s2=push,
                      brake_m_s2=push / cfg.brake_ratio, t_cpa_s=t, reaction_s=0.0,
                      hold_s=t_clear + HOLD_EXTRA_S - t, cruise_altitude_m=altitude_m,
                      band_m=band_of(sense, cfg, climb_band_m))
    c = escape_coefficients(esc, p_line, v_line, t)
    record = dict(time_s=t, active=True, strategy="hold", magnitude=0.0, role=sense, is_reference=False,
                  inputs=(), separation_m=sep_m, breaks_s=tuple(esc.breaks_s.tolist()))
    return Action(replace(mon, breaks_s=esc.breaks_s, coefficients=c, done=False), esc, c, record)


def line_plan(t: float, p_line, v_line, altitude_m: float):
    """``(breaks, world coefficients)`` of the nominal line from ``t`` at the cruise altitude."""
    breaks, coeffs = np.array([t, t + 1.0]), np.zeros((1, 8, 3))
    coeffs[0, 0, :2], coeffs[0, 1, :2], coeffs[0, 0, 2] = p_line, v_line, altitude_m
    return breaks, coeffs


def current_plan(mon: MonitorState, t: float, p_line, v_line, altitude_m: float):
    """``(breaks, world coefficients)`` of the own current plan: the memory's, or without a
    maneuver the nominal line."""
    if mon.breaks_s is not None:
        return mon.breaks_s, mon.coefficients
    return line_plan(t, p_line, v_line, altitude_m)


def escape_candidates(t, z_state, t_push, hold_s, t_end, p_line, v_line, p_oth, v_oth, cfg, reverse_fully,
                       altitude_m, climb_band_m) -> dict:
    """``{sense: (escape, world coefficients, predicted separation from the peer)}`` of an escape
    each way from the own vertical state ``z_state`` = (z, vz, az) at ``t``."""
    g = cfg.vehicle.gravity_m_s2
    z0, vz0, az0 = z_state
    candidates = {}
    for sense, push in ((1, cfg.max_push_g * g), (-1, cfg.descent_push_g * g)):
        esc = plan_escape(t0_s=t, z0_m=z0, vz0_m_s=vz0, az0_m_s2=az0, sense=sense, push_m_s2=push,
                          brake_m_s2=push / cfg.brake_ratio, t_cpa_s=t_push, reaction_s=cfg.reaction_time_s,
                          hold_s=hold_s, cruise_altitude_m=altitude_m, band_m=band_of(sense, cfg, climb_band_m),
                          reverse_fully=reverse_fully)
        c = escape_coefficients(esc, p_line, v_line, t)
        candidates[sense] = (esc, c, predicted_min_separation(esc.breaks_s, c, p_oth, v_oth, t, t_end)[0])
    return candidates


def _tie_break_reference(cfg, own_p, own_v, p_oth, v_oth) -> bool:
    """Whether the own UAV is the reference of the role rule the decision did not use."""
    if cfg.role_rule == "reference":
        return bool(course_order(own_v, v_oth[0:2], min_deg=cfg.course_rule_min_deg,
                                 fallback=sees_other_on_left(own_p, own_v, p_oth[0:2], v_oth[0:2])))
    return bool(sees_other_on_left(own_p, own_v, p_oth[0:2], v_oth[0:2]))


def check(mon: MonitorState, records: tuple, *, t: float, p_line, v_line, p_oth, v_oth, own_p, own_v,
          config: VerticalEncounterConfig, monitor: MonitorConfig, altitude_m: float,
          climb_band_m: float = 0.0) -> Action:
    """One check after the decision (module docstring): ``p_line``, ``v_line`` the nominal line now,
    ``p_oth``, ``v_oth`` the peer's 3-D estimate, ``own_p``, ``own_v`` the own horizontal state."""
    cfg, obs = config, monitor
    keep = Action(mon)
    t_cpa = closest_approach_time(p_line, v_line, p_oth, v_oth, t)
    escapes = sum(r.strategy == "escape" for r in records)
    d_h = math.hypot(*(p_oth[0:2] - p_line))
    d_act = cfg.collision_distance_m + obs.margin_m
    near = obs.until_clear_m > 0.0 and d_h < d_act + obs.until_clear_m
    holding = obs.hold_clear_m > 0.0 and d_h < d_act + obs.hold_clear_m
    t_clear = clearing_time(p_line, v_line, p_oth, v_oth, t, d_act + obs.hold_clear_m) if holding else t
    sep_m = float(math.hypot(*(p_oth[0:2] - own_p)))
    if t_cpa <= t:
        if not (near or holding):  # the predicted closest approach has passed: no more actions
            return Action(replace(mon, done=True))
        t_cpa = t  # still close: the prediction is noise (near parallel); keep watching
    if holding:
        action = _hold(mon, cfg, altitude_m, t, t_clear, p_line, v_line, sep_m, climb_band_m)
        if action is not None:
            return action
    if escapes >= MAX_ESCAPES or mon.escapes_off:  # only the holds go on (hold_clear_m)
        return keep
    own_sense = _own_sense(records)
    # Incoherent roles: a peer clearly moving the own plan's way is a fact, not a peer still
    # accelerating into its role, so the grace need not wait for it (early_vz_m_s).
    early = (obs.early_vz_m_s > 0.0 and escapes == 0 and own_sense != 0
             and own_sense * float(v_oth[2]) > obs.early_vz_m_s)
    if t < mon.grace_s and not early:
        return keep
    breaks, coeffs = current_plan(mon, t, p_line, v_line, altitude_m)
    # Near parallel t_cpa is noise and the peer's vz noise grows without bound over a long
    # prediction: while holding, look only HOLD_PREDICTION_S ahead (the checks go on).
    t_end = (min(t_cpa, t_clear, t + HOLD_PREDICTION_S) if holding else t_cpa) + PREDICTION_AFTER_S
    d_pred, _ = predicted_min_separation(breaks, coeffs, p_oth, v_oth, t, t_end)
    if d_pred >= d_act and not early:
        return keep
    z0, vz0, az0 = (float(evaluate(breaks, coeffs, [t], k)[0, 2]) for k in (0, 1, 2))
    # The tie-break is the role rule the decision did not use: where the decision's rule
    # failed (it is why both move the same way), the other one is robust (docs/safety.md).
    is_ref = _tie_break_reference(cfg, own_p, own_v, p_oth, v_oth)
    if early and is_ref:  # the tie-break's winner keeps its sense: the peer reverses
        return keep
    g = cfg.vehicle.gravity_m_s2
    if holding:  # near parallel t_cpa is noise: time the escape by the clearing time (the holds extend it)
        t_push, hold_s = min(t_cpa, t_clear), HOLD_EXTRA_S
    else:
        t_push = t_cpa
        hold_s = max(cfg.hold_factor * max(t_cpa - t, cfg.reaction_time_s), 1.0 if near else 0.0)
    candidates = escape_candidates(t, (z0, vz0, az0), t_push, hold_s, t_end, p_line, v_line, p_oth, v_oth,
                                    cfg, obs.early_vz_m_s > 0.0, altitude_m, climb_band_m)
    if early:  # the loser reverses, even where the constant-velocity prediction looks safe
        sense = -own_sense
    else:
        sense = choose_sense(own_vz_m_s=vz0, peer_vz_m_s=float(v_oth[2]), own_is_reference=is_ref,
                             separation_by_sense={k: v[2] for k, v in candidates.items()})
    esc, c, d_escape = candidates[sense]
    if d_escape < d_pred + MIN_GAIN_M and not early:  # no better than the current plan: keep it
        return keep
    record = dict(time_s=t, active=True, strategy="escape", magnitude=esc.push_m_s2 / g, role=sense,
                  is_reference=is_ref, inputs=(), separation_m=sep_m, breaks_s=tuple(esc.breaks_s.tolist()))
    done = escapes + 1 >= MAX_ESCAPES and not obs.hold_clear_m > 0.0
    return Action(replace(mon, breaks_s=esc.breaks_s, coefficients=c, done=done), esc, c, record)



def confirm_due(mon: MonitorState, t: float, v_oth) -> tuple[MonitorState, bool]:
    """``confirm_role``: add this report's velocity to the mean; whether the confirmation is due
    (the last report before the push: the peer flies straight until someone pushes)."""
    total = (mon.velocity_sum[0] + float(v_oth[0]), mon.velocity_sum[1] + float(v_oth[1]))
    mon = replace(mon, velocity_sum=total, reports=mon.reports + 1)
    return mon, not t < mon.confirm_s - CONFIRM_BEFORE_PUSH_S


__all__ = ["CONFIRM_BEFORE_PUSH_S", "MONITOR_LAG_PERIODS", "Action", "MonitorState", "band_of", "check",
           "confirm_due", "current_plan", "escape_candidates", "grace_end_s", "initial_state", "line_plan"]
