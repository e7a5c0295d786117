"""Encounter geometry and collision prediction (paper eqs. 1-2), vectorised, pure numpy.

States are horizontal: positions and velocities are arrays ``(..., 2)`` in a world frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drake_ca.core.config import EncounterConfig
from drake_ca.core.errors import check_finite, check_range
from drake_ca.core.rotations import rotate_xy_each


def check_angle(angle_deg) -> np.ndarray:
    """Validate approach angles: finite and in (0, 180] degrees."""
    check_range("angle_deg", angle_deg, 0.0, 180.0, low_open=True)
    return np.asarray(angle_deg, dtype=float)


@dataclass(frozen=True)
class Encounter:
    """Two UAVs in straight flight: ``p`` (m) and ``v`` (m/s), each ``(..., 2)``, at t = 0."""

    p_a: np.ndarray
    v_a: np.ndarray
    p_b: np.ndarray
    v_b: np.ndarray

    def __post_init__(self) -> None:
        for name in ("p_a", "v_a", "p_b", "v_b"):
            check_finite(name, getattr(self, name))

    def swapped(self) -> Encounter:
        """The same encounter with the UAV labels exchanged."""
        return Encounter(self.p_b, self.v_b, self.p_a, self.v_a)

    def take(self, idx: np.ndarray) -> Encounter:
        """The flat rows ``idx`` of a batch, as a 1-D batch."""
        return Encounter(*(x.reshape(-1, 2)[idx] for x in (self.p_a, self.v_a, self.p_b, self.v_b)))

    def at(self, t) -> Encounter:
        """Straight-flight states at time ``t`` (broadcast over the batch)."""
        t = np.asarray(t, dtype=float)[..., None]
        return Encounter(self.p_a + self.v_a * t, self.v_a, self.p_b + self.v_b * t, self.v_b)

    def mirrored(self, mirror=True) -> Encounter:
        """The encounter reflected about the world x-axis (y -> -y in both UAVs' positions and
        velocities) where ``mirror`` (a bool or a boolean array broadcast over the batch) is
        true; the other rows are unchanged."""
        flip = np.where(np.asarray(mirror, dtype=bool), -1.0, 1.0)
        return Encounter(*(np.stack(np.broadcast_arrays(x[..., 0], flip * x[..., 1]), axis=-1)
                           for x in (self.p_a, self.v_a, self.p_b, self.v_b)))

    def turned(self, heading_rad) -> Encounter:
        """Every row turned about the origin by its own world heading (counter-clockwise;
        :func:`drake_ca.core.rotations.rotate_xy_each`)."""
        return Encounter(*(rotate_xy_each(x, heading_rad) for x in (self.p_a, self.v_a, self.p_b, self.v_b)))


def standard_encounter(angle_deg, range_m, *, speed_m_s: float, speed_b_m_s: float | None = None) -> Encounter:
    """docs/model.md's scenario: both UAVs at speed V reach the origin at the same instant.

    UAV A flies along +x; B's velocity is A's turned counter-clockwise by the approach angle
    (180 deg is head-on). At t = 0 their separation is ``range_m``, so each is
    ``L = r / (2 sin(theta / 2))`` from the crossing point. With ``speed_b_m_s`` (B's own speed,
    a pair of different UAVs) A flies at ``speed_m_s`` and B at ``speed_b_m_s``, still reaching
    the origin together: each is ``V_i r / |v_a - v_b|`` from it, the time to go being
    ``r / |v_a - v_b|`` (None: today's formula, bit for bit).
    """
    theta = np.radians(check_angle(angle_deg))
    check_range("range_m", range_m, 0.0, np.inf, low_open=True)
    check_range("speed_m_s", speed_m_s, 0.0, np.inf, low_open=True)
    theta, r = np.broadcast_arrays(theta, np.asarray(range_m, dtype=float))
    u_a = np.stack([np.ones_like(theta), np.zeros_like(theta)], axis=-1)
    u_b = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    if speed_b_m_s is None:
        dist = r / (2.0 * np.sin(theta / 2.0))
        return Encounter(-dist[..., None] * u_a, speed_m_s * u_a, -dist[..., None] * u_b, speed_m_s * u_b)
    check_range("speed_b_m_s", speed_b_m_s, 0.0, np.inf, low_open=True)
    # |v_a - v_b| by the law of cosines, as a square root of a sum (no cancellation at 180 deg)
    half, dv = np.sin(theta / 2.0), speed_m_s - speed_b_m_s
    closing = np.sqrt(dv * dv + 4.0 * speed_m_s * speed_b_m_s * half * half)
    t_go = r / closing
    return Encounter(-(speed_m_s * t_go)[..., None] * u_a, speed_m_s * u_a,
                     -(speed_b_m_s * t_go)[..., None] * u_b, speed_b_m_s * u_b)


@dataclass(frozen=True)
class CollisionPrediction:
    """Closest approach of straight flight from t = 0 (arrays over the batch).

    Attributes:
        t_min_s: time of closest approach, clamped to >= 0.
        d_min_m: separation at ``t_min_s``.
        t_col_s: first time the separation is <= d_col (NaN when never).
        predicted: ``0 < t_min <= horizon`` and ``d_min < d_col``.
    """

    t_min_s: np.ndarray
    d_min_m: np.ndarray
    t_col_s: np.ndarray
    predicted: np.ndarray


def _first_time_within(p: np.ndarray, w: np.ndarray, radius) -> np.ndarray:
    """First t >= 0 with |p + w t| <= radius for straight relative motion (NaN if never)."""
    a = np.einsum("...i,...i->...", w, w)
    b = np.einsum("...i,...i->...", p, w)
    c = np.einsum("...i,...i->...", p, p) - np.asarray(radius, dtype=float) ** 2
    disc = b * b - a * c
    with np.errstate(invalid="ignore", divide="ignore"):
        root = (-b - np.sqrt(np.maximum(disc, 0.0))) / a
    t = np.where(c <= 0.0, 0.0, np.where((disc >= 0.0) & (a > 0.0) & (root >= 0.0), root, np.nan))
    return t


def horizon_time_s(p: np.ndarray, w: np.ndarray, t_min: np.ndarray, config: EncounterConfig) -> np.ndarray:
    """The time the decision horizon counts to: the closest approach t_min (the paper), or, for
    the vertical family, the first predicted entry within the conflict distance if earlier.
    Near parallel the closing speed is small and the UAVs are inside the conflict distance long
    before the closest approach: a horizon on t_min would let them close to within d_col
    before anyone decides (docs/safety.md, "Near parallel")."""
    if not config.horizon_at_conflict_entry:
        return t_min
    t_in = _first_time_within(p, w, config.conflict_distance_m)
    return np.where(np.isnan(t_in), t_min, np.minimum(t_in, t_min))


def predict_collision(enc: Encounter, *, horizon_s: float, collision_distance_m: float,
                      config: EncounterConfig | None = None) -> CollisionPrediction:
    """Closed-form collision prediction for straight flight (paper eqs. 1-2); with ``config``
    the horizon counts to :func:`horizon_time_s` (the vertical family's entry time)."""
    p = enc.p_b - enc.p_a
    w = enc.v_b - enc.v_a
    ww = np.einsum("...i,...i->...", w, w)
    with np.errstate(invalid="ignore", divide="ignore"):
        t_min = np.where(ww > 0.0, -np.einsum("...i,...i->...", p, w) / ww, 0.0)
    t_min = np.maximum(t_min, 0.0)
    d_min = np.linalg.norm(p + w * t_min[..., None], axis=-1)
    t_h = t_min if config is None else horizon_time_s(p, w, t_min, config)
    predicted = (t_min > 0.0) & (t_h <= horizon_s) & (d_min < collision_distance_m)
    return CollisionPrediction(t_min, d_min, _first_time_within(p, w, collision_distance_m), predicted)


def decision_time(enc: Encounter, *, detection_range_m, config: EncounterConfig) -> np.ndarray:
    """First instant with the other UAV within range AND a collision predicted (NaN: never).

    For straight flight: ``t1 = max(0, t_in_range, t_h - t_H)``, valid while ``t1 < t_min``
    and the closest approach is below ``config.conflict_distance_m`` (d_col, plus the vertical
    family's conflict margin); t_h is :func:`horizon_time_s` (t_min, or the vertical family's
    entry time).
    """
    pred = predict_collision(enc, horizon_s=np.inf, collision_distance_m=config.collision_distance_m)
    p, w = enc.p_b - enc.p_a, enc.v_b - enc.v_a
    t_range = _first_time_within(p, w, detection_range_m)
    t1 = np.maximum(np.maximum(t_range, horizon_time_s(p, w, pred.t_min_s, config) - config.horizon_s), 0.0)
    ok = (pred.d_min_m < config.conflict_distance_m) & (t1 < pred.t_min_s)
    return np.where(ok, t1, np.nan)


RANGE_TOLERANCE_M = 1e-6
"""Slack of the range test: integrated states differ from the exact lines by ~1e-12 m."""


def closest_approach_floats(px: float, py: float, wx: float, wy: float) -> tuple[float, float, float]:
    """``(|w|^2, t_min, d_min)`` of straight relative horizontal motion ``p + w t`` in plain floats
    (paper eq. 1; ``t_min`` not clipped at 0, ``d_min`` at it): the scalar path of the per-tick
    checks, where numpy's per-call cost would dominate."""
    ww = wx * wx + wy * wy
    t_min = -(px * wx + py * wy) / ww if ww > 0.0 else 0.0
    return ww, t_min, math.hypot(px + wx * t_min, py + wy * t_min)


def _clear_in_floats(p_own, v_own, p_oth, v_oth, conflict_m: float) -> bool:
    """Whether plain floats show the pair predicts no conflict: moving apart, or a closest approach
    beyond ``conflict_m``, each by a margin far above the ~1e-15 by which these sums and numpy's
    differ. Only then is :func:`predict_collision`'s array work (most of a tick's cost, with every
    peer in range checked every tick) skipped; its answer would be the same."""
    px, py = float(p_oth[0]) - float(p_own[0]), float(p_oth[1]) - float(p_own[1])
    _, t_min, d_min = closest_approach_floats(px, py, float(v_oth[0]) - float(v_own[0]),
                                              float(v_oth[1]) - float(v_own[1]))
    if t_min < -1e-9:
        return True
    if t_min < 0.0:  # numpy clips the closest approach at now
        d_min = math.hypot(px, py)
    return d_min > conflict_m + RANGE_TOLERANCE_M


def trigger_prediction(p_own, v_own, p_oth, v_oth, *, range_m: float, config: EncounterConfig):
    """A UAV's decision trigger on one peer's horizontal track (docs/model.md): ``(separation,
    prediction)`` when the peer is within ``range_m`` (plus :data:`RANGE_TOLERANCE_M`) and a
    conflict below ``config.conflict_distance_m`` is predicted within ``config.horizon_s``, else None."""
    sep = float(math.hypot(*(np.asarray(p_oth) - np.asarray(p_own))))
    if sep > range_m + RANGE_TOLERANCE_M or _clear_in_floats(p_own, v_own, p_oth, v_oth, config.conflict_distance_m):
        return None
    pred = predict_collision(Encounter(p_own, v_own, p_oth, v_oth), horizon_s=config.horizon_s,
                             collision_distance_m=config.conflict_distance_m, config=config)
    return (sep, pred) if bool(pred.predicted) else None

def general_encounter(angle_deg, range_m, *, speed_a_m_s, speed_b_m_s, miss_distance_m=0.0,
                      miss_side=1.0) -> Encounter:
    """Two UAVs at their own speeds on lines at ``angle_deg``, missing by ``miss_distance_m``.

    A flies along +x at ``speed_a_m_s``; B's velocity is (cos theta, sin theta) times
    ``speed_b_m_s``. Unmitigated (straight) flight has its closest approach, of horizontal
    distance ``miss_distance_m`` (>= 0), at ``t_c``; there the two UAVs are placed
    symmetrically about the origin, B on the side ``sign(miss_side)`` of the relative velocity
    w = v_B - v_A (rotated +90 deg). At t = 0 their separation is ``max(range_m,
    miss_distance_m)``, so ``t_c = sqrt(R^2 - m^2) / |w|``. With equal speeds and no miss this is
    :func:`standard_encounter` (up to rounding). Broadcasts over its arguments.
    """
    theta = np.radians(check_angle(angle_deg))
    check_range("range_m", range_m, 0.0, np.inf, low_open=True)
    check_range("speed_a_m_s", speed_a_m_s, 0.0, np.inf, low_open=True)
    check_range("speed_b_m_s", speed_b_m_s, 0.0, np.inf, low_open=True)
    check_range("miss_distance_m", miss_distance_m, 0.0, np.inf)
    check_finite("miss_side", miss_side)
    theta, r, s_a, s_b, m, side = np.broadcast_arrays(
        theta, *(np.asarray(x, dtype=float) for x in (range_m, speed_a_m_s, speed_b_m_s,
                                                       miss_distance_m, miss_side)))
    v_a = np.stack([s_a, np.zeros_like(s_a)], axis=-1)
    v_b = np.stack([s_b * np.cos(theta), s_b * np.sin(theta)], axis=-1)
    w = v_b - v_a
    w_len = np.linalg.norm(w, axis=-1)
    if np.any(w_len <= 0.0):
        raise ValueError("general_encounter: the UAVs have equal velocities (no closing speed)")
    normal = np.stack([-w[..., 1], w[..., 0]], axis=-1) / w_len[..., None]
    sign = np.where(side < 0.0, -1.0, 1.0)
    d_c = (sign * m)[..., None] * normal  # B - A at the closest approach
    sep0 = np.maximum(r, m)
    t_c = np.sqrt(np.maximum(sep0 * sep0 - m * m, 0.0)) / w_len
    p_a = -0.5 * d_c - v_a * t_c[..., None]
    p_b = 0.5 * d_c - v_b * t_c[..., None]
    return Encounter(p_a, v_a, p_b, v_b)
