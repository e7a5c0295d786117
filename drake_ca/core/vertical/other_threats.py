"""The threats after the first, for the hedge in traffic (``ProtocolConfig.displaced_m``;
docs/traffic.md, "A second threat"), in plain values.

The pair protocol assumes that both UAVs meet at their cruise altitude, level, each deciding against
the other. In traffic a UAV still in one pair's maneuver meets a third, and that is met in two places:

- a UAV's monitor watches, besides the threat it decided against, every other sensed peer inside the
  detection range (:func:`check_other`), and
- a UAV that decides against a *displaced* threat (:func:`displaced`: off its altitude, or moving
  vertically) does not take the pair's roles but an ``"away"`` escape (:func:`escape_away`).

Both escape from the own current plan when the peer, at its estimated constant 3-D velocity, comes
closer than a clear distance before its predicted closest approach (plus
:data:`~drake_ca.core.vertical.escape.PREDICTION_AFTER_S`). The sense (:func:`order_sense`) is the
one both UAVs of a pair compute alike from swapped states, so that two that act on each other go
opposite ways: for a pair neither of which is displaced from the other, the pair protocol's role rule
(a free peer meets such a UAV with the pair protocol and takes the other role); otherwise an **order
by predicted altitude**: each extrapolates its own state and the peer's at their current vertical
rates to the closest approach, and the one predicted higher climbs. Whether the pair is displaced
is read once per peer, at the tick it first comes into range and conflict (:func:`first_sight`: the
tick at which that peer's own decision read it), and kept. A peer that does not act (straight) is
left by the sense it will not cross. An escape that would leave the altitude band is
not taken (from a fast climb the braking cannot stop inside it); then the plan is kept.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from drake_ca.core.config import VerticalEncounterConfig
from drake_ca.core.encounter import trigger_prediction
from drake_ca.core.maneuvers import sees_other_on_left
from drake_ca.core.sensing import MonitorConfig
from drake_ca.core.vertical.escape import (
    FLOOR_SLACK_M,
    MAX_ESCAPES,
    MIN_GAIN_M,
    PREDICTION_AFTER_S,
    PREDICTION_STEP_S,
    VERTICAL_SPEED_THRESHOLD_M_S,
    Escape,
    closest_approach_time,
    evaluate,
    horizontal_floor_m,
    predicted_min_separation,
)
from drake_ca.core.vertical.monitor_rule import (
    Action,
    MonitorState,
    band_of,
    current_plan,
    escape_candidates,
)
from drake_ca.core.vertical.plan import upper_by_role_rule

BAND_TOLERANCE_M = 1e-3
"""An escape counts as inside the altitude band to this."""
ORDER_TIE_M = 0.1
"""Predicted altitudes closer than this are a tie of the order (the reference rule breaks it)."""


def displaced(own_state, track, displaced_m: float) -> bool:
    """Whether a peer's 3-D track (position, velocity) is more than ``displaced_m`` above or below
    the own state (12, world frame), or either moves vertically faster than
    :data:`~drake_ca.core.vertical.escape.VERTICAL_SPEED_THRESHOLD_M_S`: the same from both sides."""
    return (abs(float(track[0][2]) - float(own_state[2])) > displaced_m
            or abs(float(track[1][2])) > VERTICAL_SPEED_THRESHOLD_M_S
            or abs(float(own_state[8])) > VERTICAL_SPEED_THRESHOLD_M_S)


def _upper(own_state, p_oth, v_oth, config: VerticalEncounterConfig) -> bool:
    """The pair protocol's role rule (:func:`~drake_ca.core.vertical.plan.upper_by_role_rule`):
    whether the own UAV is the upper."""
    own_p, own_v = own_state[0:2], own_state[6:8]
    reference = sees_other_on_left(own_p, own_v, p_oth[0:2], v_oth[0:2])
    return bool(upper_by_role_rule(own_v, v_oth[0:2], reference, config))


def first_sight(mon: MonitorState, own_state, tracks, *, decided: int, range_m: float,
                config: VerticalEncounterConfig, displaced_m: float) -> MonitorState:
    """``mon`` with :attr:`MonitorState.first_modes` extended by every other peer that is now, for
    the first time, inside ``range_m`` and in predicted horizontal conflict (the decision's
    trigger), with whether the pair is :func:`displaced` now."""
    seen = {k for k, _ in mon.first_modes}
    new = []
    for k, track in enumerate(tracks):
        if k == decided or k in seen or track is None:
            continue
        p, v = np.asarray(track[0]), np.asarray(track[1])
        if trigger_prediction(own_state[0:2], own_state[6:8], p[0:2], v[0:2], range_m=range_m, config=config):
            new.append((k, displaced(own_state, (p, v), displaced_m)))
    return replace(mon, first_modes=mon.first_modes + tuple(new)) if new else mon


def order_sense(t: float, t_cpa: float, own_state, p_oth, v_oth, config: VerticalEncounterConfig,
                displaced_m: float, mode: bool | None = None) -> int:
    """The escape's sense against a peer (module docstring): for a pair neither of which is
    :func:`displaced` from the other, the pair protocol's role rule (+1 for the upper: the peer, if
    it decides against the own UAV, takes the other role); else +1 (climb) if the own UAV is
    predicted higher than the peer at ``t_cpa`` (both at their current vertical rates), -1 if lower,
    and within :data:`ORDER_TIE_M` the role rule again."""
    if (displaced(own_state, (p_oth, v_oth), displaced_m) if mode is None else mode):
        tau = t_cpa - t
        dz = (float(own_state[2]) + float(own_state[8]) * tau) - (float(p_oth[2]) + float(v_oth[2]) * tau)
        if abs(dz) > ORDER_TIE_M:
            return 1 if dz > 0.0 else -1
    return 1 if _upper(own_state, p_oth, v_oth, config) else -1


def _within(escape: Escape, coefficients, top_m: float, bottom_m: float) -> bool:
    """Whether an escape's z (world ``coefficients``) stays inside [bottom_m, top_m] (sampled every
    10 ms, to :data:`BAND_TOLERANCE_M`)."""
    b = escape.breaks_s
    z = evaluate(b, coefficients, np.append(np.arange(b[0], b[-1], 2 * PREDICTION_STEP_S), b[-1]))[:, 2]
    return bool(z.max() <= top_m + BAND_TOLERANCE_M and z.min() >= bottom_m - BAND_TOLERANCE_M)


def escape_away(t: float, breaks_s, coefficients, *, own_state, p_line, v_line, p_oth, v_oth,
                config: VerticalEncounterConfig, altitude_m: float, clear_m: float, displaced_m: float,
                climb_band_m: float = 0.0, reverse_fully: bool = False, mode: bool | None = None):
    """An escape from the own plan (``breaks_s``, world ``coefficients``; ``own_state`` the own 12-state)
    away from a peer (``p_oth``, ``v_oth`` its 3-D estimate) by the order of the module docstring:
    ``(escape, world coefficients, record fields)``, or None (the peer passes ``clear_m`` clear of the
    plan, the closest approach has passed, the ordered escape leaves the band, or it gains less
    than :data:`~drake_ca.core.vertical.escape.MIN_GAIN_M`)."""
    cfg = config
    t_cpa = closest_approach_time(p_line, v_line, p_oth, v_oth, t)
    if t_cpa <= t:
        return None
    t_end = t_cpa + PREDICTION_AFTER_S
    if horizontal_floor_m(breaks_s, coefficients, p_oth, v_oth, t, t_end) >= clear_m + FLOOR_SLACK_M:
        return None  # passes clear on the horizontal alone: the sampled prediction would say so
    d_pred, _ = predicted_min_separation(breaks_s, coefficients, p_oth, v_oth, t, t_end)
    if d_pred >= clear_m:
        return None
    sense = order_sense(t, t_cpa, own_state, p_oth, v_oth, cfg, displaced_m, mode)
    z_state = tuple(float(evaluate(breaks_s, coefficients, [t], k)[0, 2]) for k in (0, 1, 2))
    hold_s = cfg.hold_factor * max(t_cpa - t, cfg.reaction_time_s)
    esc, c, d_escape = escape_candidates(t, z_state, t_cpa, hold_s, t_end, p_line, v_line, p_oth, v_oth, cfg,
                                         reverse_fully, altitude_m, climb_band_m)[sense]
    top, bottom = altitude_m + band_of(1, cfg, climb_band_m), altitude_m - band_of(-1, cfg, climb_band_m)
    if not _within(esc, c, top, bottom) or d_escape < d_pred + MIN_GAIN_M:
        return None
    record = dict(time_s=t, active=True, strategy="escape", magnitude=esc.push_m_s2 / cfg.vehicle.gravity_m_s2,
                  role=sense, is_reference=False, inputs=(), breaks_s=tuple(esc.breaks_s.tolist()))
    return esc, c, record


def check_other(mon: MonitorState, *, t: float, p_line, v_line, p_oth, v_oth, own_state,
                config: VerticalEncounterConfig, monitor: MonitorConfig, altitude_m: float, displaced_m: float,
                climb_band_m: float = 0.0, mode: bool | None = None) -> Action | None:
    """One monitor check against a sensed peer other than the one decided against (the caller gates
    it by the detection range): the :func:`escape_away` from the own current plan below d_col +
    ``margin_m``, as an action, else None. No grace (this peer's push is not the decision's to wait
    for) and no ``escapes_off`` (that is about the decided peer), but at most
    :data:`~drake_ca.core.vertical.escape.MAX_ESCAPES` such escapes (``other_escapes``)."""
    if mon.other_escapes >= MAX_ESCAPES:
        return None
    breaks, coeffs = current_plan(mon, t, p_line, v_line, altitude_m)
    away = escape_away(t, breaks, coeffs, own_state=own_state, p_line=p_line, v_line=v_line, p_oth=p_oth,
                       v_oth=v_oth, config=config, altitude_m=altitude_m,
                       clear_m=config.collision_distance_m + monitor.margin_m, displaced_m=displaced_m,
                       climb_band_m=climb_band_m, reverse_fully=monitor.early_vz_m_s > 0.0, mode=mode)
    if away is None:
        return None
    esc, c, record = away
    record["separation_m"] = float(math.hypot(*(np.asarray(p_oth[0:2]) - own_state[0:2])))
    return Action(replace(mon, breaks_s=esc.breaks_s, coefficients=c, other_escapes=mon.other_escapes + 1),
                  esc, c, record)


__all__ = ["BAND_TOLERANCE_M", "ORDER_TIE_M", "check_other", "displaced", "escape_away", "first_sight", "order_sense"]
