"""The vertical strategy (``vc``): an altitude change planned by the same min-snap bump.

Each UAV's plan is its original level line plus a vertical offset times a scalar bump,

    P_i(t) = q_i(t) + role_i (m / b_peak) b(t) e_z,

with ``m`` the magnitude (the largest altitude change of the plan, in metres), ``b`` the
min-snap spline through (0, 0, 1, 0, 0) at rest at both ends (:mod:`drake_ca.core.minsnap`)
and ``b_peak = max_t |b(t)|``, found exactly. Dividing by the peak makes the magnitude the
plan's largest excursion, so a magnitude in [0, altitude_band_m] never leaves the band
(the bump overshoots 1 by up to 9 %; with an early push far more, see docs/vertical.md).

Roles follow the SC reference rule (:func:`drake_ca.core.maneuvers.sees_other_on_left`): by
default the reference UAV climbs (+1) and the other descends (-1); ``climb/level`` and
``level/descend`` keep one UAV level (role 0).

Timing: the paper's segments (t_r, tau, tau, tau) by default, so the bump is exactly the SC
and DC one (:func:`drake_ca.core.minsnap.bump_from_ratio`). With ``push_fraction`` f and
``return_factor`` k (:class:`drake_ca.core.config.VerticalEncounterConfig`) the segments are
(t_r, f tau, k tau, k tau): the offset waypoint comes early and the return is slower. The
spline is scale-invariant (fixed waypoints, rest at both ends), so in normalised time it
depends only on (t_r / tau, f, k).

Profile ``step`` (``vertical_profile="step"``, :mod:`drake_ca.core.vertical.step`): a
collective-thrust step held through the closest approach, then braking, a hold and a slow
min-snap return, in 5 segments; the magnitude is the climber's push acceleration in g.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from drake_ca.core.config import EncounterConfig, VerticalEncounterConfig, as_vertical_config
from drake_ca.core.errors import check_range
from drake_ca.core.maneuvers import DecisionContext, EncounterPlan
from drake_ca.core.minsnap import bump_from_ratio, min_snap_coefficients
from drake_ca.core.policy import VC
from drake_ca.core.portable import arctan2, powers
from drake_ca.core.unit_roots import unit_interval_roots
from drake_ca.core.vertical.step import (
    SEGMENTS,
    role_push_acceleration,
    signed_push_acceleration,
    step_push,
    step_shape,
)

MAGNITUDE_NAME = "magnitude (vertical, m)"
"""How errors name the vertical magnitude (``bump``)."""
STEP_MAGNITUDE_NAME = "magnitude (vertical push, g)"
"""How errors name the vertical magnitude (``step``)."""
_ROLE_PAIRS = {"climb/descend": (1.0, -1.0), "climb/level": (1.0, 0.0), "level/descend": (0.0, -1.0)}


def check_vertical_magnitude(magnitude, config: EncounterConfig) -> None:
    """Raise ValueError unless every magnitude is in [0, magnitude_bound] (band in m, or g)."""
    cfg = as_vertical_config(config)
    name = MAGNITUDE_NAME if cfg.vertical_profile == "bump" else STEP_MAGNITUDE_NAME
    check_range(name, magnitude, 0.0, cfg.magnitude_bound)


def segment_units(rho, config: VerticalEncounterConfig) -> np.ndarray:
    """Segment durations in units of tau, ``(..., 4)``: (rho, f, k, k)."""
    rho = np.asarray(rho, dtype=float)
    units = np.empty(rho.shape + (4,))
    units[..., 0] = rho
    units[..., 1] = config.push_fraction
    units[..., 2:] = config.return_factor
    return units


def _extrema(coefs: np.ndarray):
    """Exact ``(min, max)`` over s in [0, 1] of polynomials ``(Q, n + 1)`` (ascending powers).

    Candidates are the ends and every root of the derivative (real parts, clipped to
    [0, 1]): a superset of the extremal points, so the result is exact to root accuracy.
    """
    ends = np.stack([coefs[:, 0], coefs.sum(axis=-1)], axis=-1)
    deriv = coefs[:, 1:] * np.arange(1, coefs.shape[-1])
    roots, _ = unit_interval_roots(deriv)
    vals = np.concatenate([ends, np.einsum("qrc,qc->qr", powers(roots, coefs.shape[-1]), coefs)], axis=-1)
    return vals.min(axis=-1), vals.max(axis=-1)


@dataclass(frozen=True)
class VerticalShape:
    """The bump of a vertical plan and its exact extremes (arrays over the plans)."""

    bump: np.ndarray
    """(..., 4, 8) normalised-time coefficients of b."""
    units: np.ndarray
    """(..., 4) segment durations in units of tau."""
    peak: np.ndarray
    """max_t |b(t)|."""
    curvature_min: np.ndarray
    """min_t b''(t) tau^2 (dimensionless: b'' in 1/s^2 times tau^2)."""
    curvature_max: np.ndarray
    """max_t b''(t) tau^2."""


def _shapes(rho: np.ndarray, config: VerticalEncounterConfig) -> VerticalShape:
    units = segment_units(rho, config)
    if config.paper_timing:
        bump = bump_from_ratio(rho)
    else:
        breaks = np.concatenate([np.zeros(rho.shape + (1,)), np.cumsum(units, axis=-1)], axis=-1)
        wp = np.zeros(rho.shape + (5, 1))
        wp[..., 2, 0] = 1.0
        zero = np.zeros(rho.shape + (1,))
        bump = min_snap_coefficients(breaks, wp, zero, zero)[..., 0]
    n = rho.size
    flat = bump.reshape(n * 4, 8)
    lo, hi = _extrema(flat)
    peak = np.maximum(hi, -lo).reshape(n, 4).max(axis=-1)
    k = np.arange(2, 8)
    acc = flat[:, 2:] * (k * (k - 1))  # b'' in normalised time
    a_lo, a_hi = _extrema(acc)
    scale = units.reshape(n * 4) ** 2  # b''(t) tau^2 = b''(s) / units^2
    return VerticalShape(bump, units, peak.reshape(rho.shape),
                         (a_lo / scale).reshape(n, 4).min(axis=-1).reshape(rho.shape),
                         (a_hi / scale).reshape(n, 4).max(axis=-1).reshape(rho.shape))


def vertical_shapes(rho, config: EncounterConfig) -> VerticalShape:
    """:class:`VerticalShape` for ratios ``rho = t_r / tau``, computed once per distinct value."""
    cfg = as_vertical_config(config)
    flat = np.ravel(np.asarray(rho, dtype=float))
    uniq, inverse = np.unique(flat, return_inverse=True)
    s = _shapes(uniq, cfg)
    shape = np.shape(rho)
    pick = lambda x, tail=(): x[inverse].reshape(shape + tail)  # noqa: E731
    return VerticalShape(pick(s.bump, (4, 8)), pick(s.units, (4,)), pick(s.peak), pick(s.curvature_min),
                         pick(s.curvature_max))


def a_takes_reference_role(ctx: DecisionContext, config: EncounterConfig) -> np.ndarray:
    """Whether UAV a takes the reference role (climbs, by default) under ``role_rule``.

    ``course``: a when its world course angle atan2(v_y, v_x) in [0, 2 pi) is the larger one.
    Both UAVs compute the same two angles from swapped views, so the choice is complementary
    bitwise; under noise it can differ only when the courses are nearly equal, where the
    reference rule decides instead (below ``course_rule_min_deg``). Head-on, where the
    reference rule's side is near zero and noise flips it, the courses differ by 180 deg.
    """
    return upper_by_role_rule(ctx.encounter.v_a, ctx.encounter.v_b, ctx.a_is_reference, config)


def upper_by_role_rule(v_a, v_b, a_is_reference, config: EncounterConfig) -> np.ndarray:
    """:func:`a_takes_reference_role` from the states: ``a_is_reference`` the reference rule's
    answer (:func:`drake_ca.core.maneuvers.sees_other_on_left`), ``v_a``, ``v_b`` the courses."""
    cfg = as_vertical_config(config)
    ref = np.asarray(a_is_reference, dtype=bool)
    upper = ref if cfg.role_rule == "reference" else course_order(v_a, v_b, min_deg=cfg.course_rule_min_deg,
                                                                  fallback=ref)
    if not cfg.speed_order_ratio:
        return upper
    return speed_order(v_a, v_b, ratio=cfg.speed_order_ratio, fallback=upper)


def speed_order(v_a, v_b, *, ratio: float, fallback) -> np.ndarray:
    """True where a's horizontal speed is at least ``ratio`` times b's, False where b's is at least
    ``ratio`` times a's, ``fallback`` between (``ratio`` > 1, so at most one holds)."""
    v_a, v_b = np.asarray(v_a, dtype=float), np.asarray(v_b, dtype=float)
    s_a, s_b = np.hypot(v_a[..., 0], v_a[..., 1]), np.hypot(v_b[..., 0], v_b[..., 1])
    return np.where(s_a >= ratio * s_b, True, np.where(s_b >= ratio * s_a, False, np.asarray(fallback, dtype=bool)))


def course_order(v_a, v_b, *, min_deg: float, fallback) -> np.ndarray:
    """True where a's world course angle atan2(v_y, v_x) in [0, 2 pi) is the larger; where the
    courses differ by less than ``min_deg`` (or are equal), ``fallback``."""
    v_a, v_b = np.asarray(v_a, dtype=float), np.asarray(v_b, dtype=float)
    course_a = np.mod(arctan2(v_a[..., 1], v_a[..., 0]), 2.0 * np.pi)
    course_b = np.mod(arctan2(v_b[..., 1], v_b[..., 0]), 2.0 * np.pi)
    diff = np.abs(course_a - course_b)
    apart = np.minimum(diff, 2.0 * np.pi - diff) >= np.deg2rad(min_deg)
    return np.where(apart & (course_a != course_b), course_a > course_b, np.asarray(fallback, dtype=bool))


def vertical_roles(a_is_reference, config: EncounterConfig):
    """``(role_a, role_b)``: +1 climbs, -1 descends, 0 stays level (module docstring)."""
    ref, other = _ROLE_PAIRS[as_vertical_config(config).vertical_roles]
    a_ref = np.asarray(a_is_reference, dtype=bool)
    return np.where(a_ref, ref, other), np.where(a_ref, other, ref)


def _bump_square(bump: np.ndarray) -> np.ndarray:
    sq = np.zeros(bump.shape[:-1] + (15,))
    for i in range(8):
        sq[..., i : i + 8] += bump[..., i : i + 1] * bump
    return sq


def plan_vertical(ctx: DecisionContext, magnitude, *, config: EncounterConfig, a_upper=None,
                  hedge_push_g: float = 0.0) -> EncounterPlan:
    """Both UAVs' vertical plans (3-D offsets ``(..., 3)``) for magnitudes in metres.

    Magnitudes are clipped to [0, altitude_band_m] (they are network outputs); inactive pairs
    get zero offsets and bumps. With the paper's timing the context's breaks are kept;
    otherwise they become (t1, t2, t2 + f tau, t2 + (f + k) tau, t2 + (f + 2 k) tau).
    ``a_upper`` (``step``) replaces the role rule (True: a takes the reference role, the upper),
    as a broadcast identity orders the roles; ``hedge_push_g`` > 0 makes the lower role climb at
    that level first (the hedge, docs/protocol.md; its monitor resolves it in Drake).
    """
    cfg = as_vertical_config(config)
    active = ctx.active
    magnitude = np.where(active, np.clip(np.asarray(magnitude, dtype=float), 0.0, cfg.magnitude_bound), 0.0)
    tau = np.where(active, ctx.tau_s, 1.0)
    rho = np.where(active, ctx.breaks_s[..., 1] - ctx.breaks_s[..., 0], 1.0) / tau
    if cfg.vertical_profile == "step":
        return _plan_step(ctx, magnitude, tau, rho, cfg, a_upper, hedge_push_g)
    shape = vertical_shapes(rho, cfg)
    if not cfg.paper_timing:
        t = np.empty_like(ctx.breaks_s)
        t[..., :2] = ctx.breaks_s[..., :2]
        t[..., 2:] = ctx.breaks_s[..., 1:2] + tau[..., None] * np.cumsum(shape.units[..., 1:], axis=-1)
        ctx = replace(ctx, breaks_s=t)
    role_a, role_b = vertical_roles(a_takes_reference_role(ctx, cfg), cfg)
    dz = magnitude / shape.peak
    off_a = np.zeros(np.shape(magnitude) + (3,))
    off_b = np.zeros_like(off_a)
    off_a[..., 2], off_b[..., 2] = role_a * dz, role_b * dz
    bump = np.where(active[..., None, None], shape.bump, 0.0)
    return EncounterPlan(ctx, np.full(np.shape(magnitude), VC), magnitude, role_a, role_b, off_a, off_b,
                         bump, _bump_square(bump))


def _plan_step(ctx: DecisionContext, magnitude, tau, rho, cfg: VerticalEncounterConfig, a_upper=None,
               hedge_push_g: float = 0.0) -> EncounterPlan:
    """:func:`plan_vertical` for the ``step`` profile (5 segments)."""
    _, _, f = step_push(magnitude, tau, cfg)
    bump, units = step_shape(rho, f, cfg)
    breaks = np.empty(np.shape(magnitude) + (SEGMENTS + 1,))
    breaks[..., :2] = ctx.breaks_s[..., :2]
    breaks[..., 2:] = ctx.breaks_s[..., 1:2] + tau[..., None] * np.cumsum(units[..., 1:], axis=-1)
    ref = a_takes_reference_role(ctx, cfg) if a_upper is None else np.asarray(a_upper, dtype=bool)
    role_a, role_b = vertical_roles(ref, cfg)
    off_a = np.zeros(np.shape(magnitude) + (3,))
    off_b = np.zeros_like(off_a)
    if hedge_push_g > 0.0:
        off_a[..., 2] = signed_push_acceleration(magnitude, tau, role_a, cfg, hedge_push_g) * tau**2
        off_b[..., 2] = signed_push_acceleration(magnitude, tau, role_b, cfg, hedge_push_g) * tau**2
    else:
        off_a[..., 2] = role_a * role_push_acceleration(magnitude, tau, role_a, cfg) * tau**2
        off_b[..., 2] = role_b * role_push_acceleration(magnitude, tau, role_b, cfg) * tau**2
    bump = np.where(ctx.active[..., None, None], bump, 0.0)
    return EncounterPlan(replace(ctx, breaks_s=breaks), np.full(np.shape(magnitude), VC), magnitude, role_a,
                         role_b, off_a, off_b, bump, _bump_square(bump))


def vertical_trajectory_coefficients(plan: EncounterPlan, uav: str, *, altitude_m: float = 0.0) -> np.ndarray:
    """Normalised coefficients ``(..., S, 8, 3)`` (S = 4, or 5 for ``step``) of one UAV's 3-D plan (level line at
    ``altitude_m`` plus the vertical offset times the bump)."""
    enc = plan.context.encounter
    p0, v, off = (enc.p_a, enc.v_a, plan.offset_a) if uav == "a" else (enc.p_b, enc.v_b, plan.offset_b)
    t = plan.context.breaks_s
    h = np.diff(t, axis=-1)
    coeffs = plan.bump[..., None] * off[..., None, None, :]
    coeffs[..., 0, :2] += p0[..., None, :] + v[..., None, :] * t[..., :-1, None]
    coeffs[..., 1, :2] += v[..., None, :] * h[..., :, None]
    coeffs[..., 0, 2] += altitude_m
    return coeffs


def single_uav_vertical_maneuver(*, speed_m_s, magnitude, tau_s, role, config: EncounterConfig):
    """One UAV's vertical plan from the origin along +x at altitude 0 (as
    :func:`drake_ca.core.maneuvers.single_uav_maneuver`, in 3-D).

    Returns:
        ``(breaks (S + 1,), coefficients (S, 8, 3))`` in normalised time (S = 4, or 5 for ``step``).
    """
    cfg = as_vertical_config(config)
    check_vertical_magnitude(magnitude, cfg)
    check_range("tau_s", tau_s, 0.0, np.inf, low_open=True)
    check_range("role", role, -1.0, 1.0)
    tau, t_r = float(tau_s), cfg.reaction_time_s
    if cfg.vertical_profile == "step":
        _, _, f = step_push(magnitude, tau, cfg)
        bump, units = step_shape(t_r / tau, f, cfg)
        dz = float(role) * float(role_push_acceleration(magnitude, tau, role, cfg)) * tau**2
    else:
        shape = vertical_shapes(np.array(t_r / tau), cfg)
        bump, units = shape.bump, shape.units
        dz = float(role) * float(magnitude) / float(shape.peak)
    breaks = np.concatenate([[0.0, t_r], t_r + tau * np.cumsum(units[1:])])
    v = np.array([float(speed_m_s), 0.0, 0.0])
    coeffs = bump[..., None] * np.array([0.0, 0.0, dz])
    coeffs[:, 0, :] += v * breaks[:-1, None]
    coeffs[:, 1, :] += v * np.diff(breaks)[:, None]
    return breaks, coeffs


class VerticalManeuverBatch:
    """``P`` fixed vertical maneuvers (a batch policy for the ``vc`` family).

    Args:
        magnitude: per policy, ``(P,)`` or ``(P, A)`` (as :class:`drake_ca.core.policy.ManeuverBatch`),
            in [0, magnitude_bound]: the largest altitude change (m, ``bump``) or the climber's
            push (g, ``step``).
        config: whose band bounds the magnitudes (default :class:`VerticalEncounterConfig`).
    """

    def __init__(self, magnitude, *, config: EncounterConfig | None = None) -> None:
        mag = np.asarray(magnitude, dtype=float)
        if mag.ndim == 0 or mag.ndim > 2 or mag.size == 0:
            raise ValueError("magnitude must be a (P,) or (P, A) array, P > 0")
        check_vertical_magnitude(mag, VerticalEncounterConfig() if config is None else config)
        self.magnitude = mag if mag.ndim == 2 else mag[:, None]
        self.n_policies = self.magnitude.shape[0]

    def __call__(self, inputs: np.ndarray) -> np.ndarray:
        out = np.zeros(np.asarray(inputs).shape[:-1] + (3,))
        out[..., 0] = self.magnitude
        return out


__all__ = ["MAGNITUDE_NAME", "STEP_MAGNITUDE_NAME", "VerticalManeuverBatch", "VerticalShape", "a_takes_reference_role",
           "check_vertical_magnitude", "course_order", "plan_vertical", "segment_units", "single_uav_vertical_maneuver", "speed_order", "vertical_roles",
           "vertical_shapes", "vertical_trajectory_coefficients"]
