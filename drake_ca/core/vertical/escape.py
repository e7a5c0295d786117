"""The monitor's escape: a new own vertical plan from the current reference state (numpy only).

After its decision a ``vc`` UAV with ``ObservationModel.monitor`` keeps sensing
(:mod:`drake_ca.systems.decision`, docs/safety.md "Monitor"). When the separation predicted
between its own current plan and the peer moving at its estimated constant 3-D velocity falls
below d_col + ``monitor_margin_m``, it *escapes*: a new vertical plan (:func:`plan_escape`)
from the reference's current (z, vz, az) at the action time t0, in 5 segments (zero-length
ones dropped):

    segment     acceleration                  ends
    reaction    az0 (the current one)         after ``reaction_s``
    push        sense x push                  at the predicted closest approach, or earlier
                                              so that braking stops inside the band
    brake       -sign(v) x push / brake_ratio when the vertical velocity is 0
    hold        0                             hold_s after max(brake end, closest approach)
    return      rest-to-rest septic           at the cruise altitude, at rest; peak |z''| is
                                              the braking acceleration

z and vz are continuous at every break (the acceleration jumps, as the ``step`` profile's
does); x-y stays on the own line. The band is kept on the side of the sense (the push is cut
so that the braking ends inside it: the side that grows with the push); the other side is only
reached when the escape reverses a motion already under way, by at most v^2 / (2 push).

:func:`choose_sense` picks the sense, :func:`predicted_min_separation` is the monitor's
prediction (the own plan exactly, sampled at 5 ms and refined around the sampled minimum, the
peer at constant velocity), :func:`evaluate` the numpy evaluation of normalised piecewise
polynomials with the reference source's straight extrapolation outside their span.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_ca.core.flat_inverse import plan_derivatives
from drake_ca.core.portable import dot
from drake_ca.core.vertical.step import SMOOTHSTEP_PEAK_CURVATURE

VERTICAL_SPEED_THRESHOLD_M_S = 0.5
"""|vz| above which a UAV counts as climbing or descending (the sense rule)."""
MAX_ESCAPES = 2
"""At most this many escape actions per encounter and UAV."""
PREDICTION_STEP_S = 0.005
"""Sampling step of the predicted separation (refined around the sampled minimum)."""
MIN_GAIN_M = 0.05
"""An escape is flown only if it raises the predicted minimum separation by at least this
(a re-plan that changes nothing would spend the escape budget)."""
PREDICTION_AFTER_S = 1.0
"""The prediction runs until this long after the predicted horizontal closest approach."""
MAX_HOLD_S = 30.0
"""The longest hold extension past its check (``ObservationModel.monitor_hold_clear_m``): near
parallel the relative velocity is near the noise, and a clearing time from it can be unbounded."""
N_COEF = 8
_SMOOTHSTEP = np.array([0.0, 0.0, 0.0, 0.0, 35.0, -84.0, 70.0, -20.0])
"""The rest-to-rest septic S(s) of :mod:`drake_ca.core.vertical.step` (the return's shape)."""


@dataclass(frozen=True)
class Escape:
    """One escape plan: ``z(t)`` as normalised-time coefficients ``(S, 8)`` (absolute z) on
    ``breaks_s`` ``(S + 1,)``."""

    breaks_s: np.ndarray
    z_coefficients: np.ndarray
    sense: int
    push_m_s2: float
    brake_start_s: float

    def __deepcopy__(self, memo) -> Escape:
        return self  # immutable by convention


def _quadratic(z, v, a, h):
    """Normalised coefficients of z + v t + a t^2 / 2 over a segment of duration h."""
    c = np.zeros(N_COEF)
    c[0], c[1], c[2] = z, v * h, 0.5 * a * h * h
    return c


def _sense_extreme(z0, v0, segments, sense):
    """max over the constant-acceleration ``segments`` ((a, h), ...) of sense x z."""
    best, z, v = sense * z0, z0, v0
    for a, h in segments:
        if h <= 0.0:
            continue
        if a != 0.0 and 0.0 < -v / a < h:  # the vertex lies inside
            tv = -v / a
            best = max(best, sense * (z + v * tv + 0.5 * a * tv * tv))
        z, v = z + v * h + 0.5 * a * h * h, v + a * h
        best = max(best, sense * z)
    return best


def _profile(z1, v1, sense, push, brake, t_push):
    """Push for ``t_push`` then brake to rest: ``[(a, h), (a, h)]`` and the velocity at the brake."""
    vb = v1 + sense * push * t_push
    a_b = -np.sign(vb) * brake
    return [(sense * push, t_push), (a_b, abs(vb) / brake if vb else 0.0)], vb


def plan_escape(*, t0_s, z0_m, vz0_m_s, az0_m_s2, sense, push_m_s2, brake_m_s2, t_cpa_s, reaction_s,
                hold_s, cruise_altitude_m, band_m, reverse_fully: bool = False,
                max_brake_m_s2: float | None = None) -> Escape:
    """The escape plan of the module docstring.

    Args:
        t0_s, z0_m, vz0_m_s, az0_m_s2: the action time and the reference's z, vz, az there.
        sense: +1 climbs, -1 descends.
        push_m_s2, brake_m_s2: push and braking accelerations (> 0).
        t_cpa_s: the predicted closest approach (the push ends there at the latest).
        reaction_s: the current acceleration is kept this long first (>= 0).
        hold_s: the offset is held this long after max(brake end, closest approach).
        cruise_altitude_m, band_m: the plan returns to the cruise altitude; the push is cut so
            that the sense side of the band (cruise +- band) is not left.
        reverse_fully: the push lasts at least until a vertical motion against the sense has
            stopped, so that the other side is reached by at most v^2 / (2 push); otherwise a
            push ended by ``t_cpa_s`` leaves the rest of that motion to the (weaker) braking.
        max_brake_m_s2: when even no push leaves the band (a start moving fast toward its edge),
            brake harder, as little as stops at the edge, up to this (None: ``brake_m_s2``
            only). The return keeps ``brake_m_s2``'s pace.
    """
    if sense not in (1, -1):
        raise ValueError(f"sense={sense!r} must be +1 or -1")
    if not (push_m_s2 > 0.0 and brake_m_s2 > 0.0):
        raise ValueError(f"push_m_s2={push_m_s2!r} and brake_m_s2={brake_m_s2!r} must be > 0")
    z0, v0, a0, h_r = float(z0_m), float(vz0_m_s), float(az0_m_s2), max(float(reaction_s), 0.0)
    z1 = z0 + v0 * h_r + 0.5 * a0 * h_r * h_r
    v1 = v0 + a0 * h_r
    t_p = t0_s + h_r
    t_max = max(float(t_cpa_s) - t_p, 0.0)
    if reverse_fully:
        t_max = max(t_max, -sense * v1 / push_m_s2)
    limit = sense * (cruise_altitude_m + sense * band_m)  # sense x z may not exceed this
    brake = float(brake_m_s2)

    def extreme(t_push, b=None):
        return _sense_extreme(z1, v1, _profile(z1, v1, sense, push_m_s2, brake if b is None else b, t_push)[0],
                              sense)

    if max_brake_m_s2 is not None and max_brake_m_s2 > brake and extreme(0.0) > limit:
        if extreme(0.0, max_brake_m_s2) > limit:
            brake = float(max_brake_m_s2)
        else:  # the extreme falls as the braking grows: bisect the braking that stops at the edge
            lo, hi = brake, float(max_brake_m_s2)
            for _ in range(80):
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if extreme(0.0, mid) <= limit else (mid, hi)
            brake = hi
    if extreme(t_max) <= limit:
        t_push = t_max
    elif extreme(0.0) > limit:
        t_push = 0.0
    else:  # the sense-side extreme grows with the push: bisect its band crossing
        lo, hi = 0.0, t_max
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if extreme(mid) <= limit else (lo, mid)
        t_push = lo
    segs, _ = _profile(z1, v1, sense, push_m_s2, brake, t_push)
    pieces, z, v, t = [], z0, v0, float(t0_s)
    for a, h in [(a0, h_r)] + segs:
        if h > 0.0:
            pieces.append((t, h, _quadratic(z, v, a, h)))
            z, v, t = z + v * h + 0.5 * a * h * h, v + a * h, t + h
    v = 0.0  # at rest after braking (exactly: the braking time is |v| / brake)
    hold = max(t, float(t_cpa_s)) + max(float(hold_s), 0.0) - t
    if hold > 0.0:
        pieces.append((t, hold, _quadratic(z, 0.0, 0.0, hold)))
        t += hold
    dz = cruise_altitude_m - z
    if dz:
        h = float(np.sqrt(SMOOTHSTEP_PEAK_CURVATURE * abs(dz) / brake_m_s2))
        c = dz * _SMOOTHSTEP
        c[0] += z
        pieces.append((t, h, c))
        t += h
    if not pieces:  # nothing to do at all: one resting segment
        pieces.append((t, 1.0, _quadratic(z, 0.0, 0.0, 1.0)))
        t += 1.0
    breaks = np.array([p[0] for p in pieces] + [t])
    return Escape(breaks, np.array([p[2] for p in pieces]), int(sense), float(push_m_s2), t_p + t_push)


def escape_coefficients(escape: Escape, p_xy, v_xy, t_ref_s: float) -> np.ndarray:
    """3-D normalised coefficients ``(S, 8, 3)``: x-y on the line ``p_xy + v_xy (t - t_ref_s)``,
    z the escape's."""
    b = escape.breaks_s
    h = np.diff(b)
    c = np.zeros((len(h), N_COEF, 3))
    c[:, 0, :2] = np.asarray(p_xy, float) + np.asarray(v_xy, float) * (b[:-1, None] - t_ref_s)
    c[:, 1, :2] = np.asarray(v_xy, float) * h[:, None]
    c[:, :, 2] = escape.z_coefficients
    return c


def evaluate(breaks, coeffs, t, derivative: int = 0) -> np.ndarray:
    """Value (0), velocity (1) or acceleration (2) of normalised coefficients ``(S, 8, d)`` at
    times ``t`` ``(N,)`` -> ``(N, d)``; outside the span straight at the end (start) velocity
    (:func:`drake_ca.core.flat_inverse.plan_derivatives` inside it)."""
    breaks = np.asarray(breaks, float)
    t = np.atleast_1d(np.asarray(t, float))
    tc = np.clip(t, breaks[0], breaks[-1])
    if derivative == 0:
        p, v = plan_derivatives(breaks, coeffs, tc, (0, 1))
        return p + v * (t - tc)[:, None]
    out = plan_derivatives(breaks, coeffs, tc, (derivative,))[0]
    if derivative >= 2:
        out = np.where((t == tc)[:, None], out, 0.0)
    return out


def evaluate_with_velocity(breaks, coeffs, t) -> tuple[np.ndarray, np.ndarray]:
    """``(evaluate(breaks, coeffs, t), evaluate(breaks, coeffs, t, 1))`` from one
    :func:`~drake_ca.core.flat_inverse.plan_derivatives` call: the value's own velocity is the
    velocity's (each order is summed alone), so both are the two calls' bits."""
    breaks = np.asarray(breaks, float)
    t = np.atleast_1d(np.asarray(t, float))
    tc = np.clip(t, breaks[0], breaks[-1])
    p, v = plan_derivatives(breaks, coeffs, tc, (0, 1))
    return p + v * (t - tc)[:, None], v


def predicted_min_separation(breaks, coeffs, peer_p, peer_v, t0_s: float, t1_s: float):
    """``(d_min, t_min)`` over [t0_s, t1_s] between the 3-D plan ``(breaks, coeffs)`` and a
    peer at ``peer_p + peer_v (t - t0_s)``: sampled every :data:`PREDICTION_STEP_S`, then
    40 samples around the sampled minimum."""
    peer_p, peer_v = np.asarray(peer_p, float), np.asarray(peer_v, float)
    n = max(int(np.ceil((t1_s - t0_s) / PREDICTION_STEP_S)), 1)
    t = np.linspace(t0_s, max(t1_s, t0_s + PREDICTION_STEP_S), n + 1)

    def dist(tt):
        return np.linalg.norm(evaluate(breaks, coeffs, tt) - (peer_p + peer_v * (tt - t0_s)[:, None]), axis=1)

    d = dist(t)
    i = int(np.argmin(d))
    fine = np.linspace(t[max(i - 1, 0)], t[min(i + 1, n)], 41)
    df = dist(fine)
    j = int(np.argmin(df))
    return (float(df[j]), float(fine[j])) if df[j] < d[i] else (float(d[i]), float(t[i]))


FLOOR_SLACK_M = 1e-6
"""What :func:`horizontal_floor_m` gives away to rounding: the plan's evaluation differs from its
lines by ~1e-13 m, so a floor this far above a threshold proves the sampled minimum above it."""


def horizontal_floor_m(breaks, coeffs, peer_p, peer_v, t0_s: float, t1_s: float) -> float:
    """A lower bound on :func:`predicted_min_separation` over [t0_s, t1_s], in closed form: the
    least horizontal distance between the plan and the peer when the plan's x-y is piecewise linear
    (every x-y power above the first is zero, as on the own line), else 0 (no bound). The 3-D
    distance is at least the horizontal one, and the sampled minimum at least the true one, so a
    check whose threshold is below this floor (less :data:`FLOOR_SLACK_M`) can skip the sampling
    and get its answer."""
    c = np.asarray(coeffs, float)
    if c.shape[2] < 2 or np.any(c[:, 2:, :2]):
        return 0.0
    b = np.asarray(breaks, float)
    h = np.diff(b)
    # each segment's line over its span, the first extended back and the last on (the straight
    # extrapolation of evaluate), cut to the sampled window (predicted_min_separation's)
    lo = np.maximum(np.concatenate(([-np.inf], b[1:-1])), t0_s)
    hi = np.minimum(np.concatenate((b[1:-1], [np.inf])), max(t1_s, t0_s + PREDICTION_STEP_S))
    v = c[:, 1, :2] / h[:, None]
    rel_p = c[:, 0, :2] + v * (t0_s - b[:-1])[:, None] - np.asarray(peer_p, float)[:2]
    rel_v = v - np.asarray(peer_v, float)[:2]
    ww = np.sum(rel_v * rel_v, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        tau = np.where(ww > 0.0, -np.sum(rel_p * rel_v, axis=1) / ww, 0.0)
    keep = lo <= hi
    tau = np.clip(tau, lo - t0_s, hi - t0_s)
    d = np.hypot(*(rel_p + rel_v * tau[:, None]).T)
    return float(d[keep].min()) if keep.any() else 0.0


def closest_approach_time(p_own, v_own, p_peer, v_peer, t_s: float) -> float:
    """Time of the horizontal closest approach of two straight lines seen at ``t_s``."""
    dp = np.asarray(p_peer, float)[:2] - np.asarray(p_own, float)[:2]
    dv = np.asarray(v_peer, float)[:2] - np.asarray(v_own, float)[:2]
    ww = float(dot(dv, dv))
    return float(t_s - dot(dp, dv) / ww) if ww > 0.0 else float(t_s)


def clearing_time(p_own, v_own, p_peer, v_peer, t_s: float, radius_m: float,
                  max_s: float = MAX_HOLD_S) -> float:
    """When two straight lines seen at ``t_s`` are last within ``radius_m`` horizontally (the
    later root of the horizontal distance = radius; ``t_s`` if they are never within it), at
    most ``t_s + max_s``."""
    dp = np.asarray(p_peer, float)[:2] - np.asarray(p_own, float)[:2]
    dv = np.asarray(v_peer, float)[:2] - np.asarray(v_own, float)[:2]
    a, b, c = float(dot(dv, dv)), float(dot(dp, dv)), float(dot(dp, dp)) - radius_m * radius_m
    if a <= 0.0:
        return float(t_s + max_s) if c < 0.0 else float(t_s)
    disc = b * b - a * c
    if disc < 0.0:
        return float(t_s)
    return float(t_s + min(max((-b + np.sqrt(disc)) / a, 0.0), max_s))


def choose_sense(*, own_vz_m_s, peer_vz_m_s, own_is_reference: bool, separation_by_sense: dict,
                 threshold_m_s: float = VERTICAL_SPEED_THRESHOLD_M_S) -> int:
    """The escape's sense (+1 climbs, -1 descends), docs/safety.md "Monitor".

    Both moving vertically the same way (``|vz| > threshold``: the roles came out wrong): the
    non-reference UAV reverses, the reference one keeps its sense. The peer moving and the own
    UAV not (or the other way): away from the peer. The peer level: the sense of the larger
    predicted separation (``separation_by_sense`` {+1: d, -1: d}; a tie climbs).
    """
    own_moving, peer_moving = abs(own_vz_m_s) > threshold_m_s, abs(peer_vz_m_s) > threshold_m_s
    if peer_moving:
        peer_sense = 1 if peer_vz_m_s > 0.0 else -1
        own_sense = 1 if own_vz_m_s > 0.0 else -1
        if own_moving and own_sense == peer_sense and own_is_reference:
            return own_sense
        return -peer_sense
    return 1 if separation_by_sense[1] >= separation_by_sense[-1] else -1


__all__ = ["FLOOR_SLACK_M", "MAX_ESCAPES", "MAX_HOLD_S", "MIN_GAIN_M", "PREDICTION_AFTER_S", "PREDICTION_STEP_S", "VERTICAL_SPEED_THRESHOLD_M_S", "Escape",
           "choose_sense", "clearing_time", "closest_approach_time", "escape_coefficients", "evaluate",
           "evaluate_with_velocity", "horizontal_floor_m", "plan_escape",
           "predicted_min_separation"]
