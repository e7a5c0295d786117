"""Lateral (DC) plus vertical (``step``) offsets together, measured by the sampled offline optimum.

A measurement, not a maneuver family (issue 16, item 3): each UAV flies its original level line
plus its DC lateral offset times the DC bump (4 segments, :func:`drake_ca.core.maneuvers.plan_encounter`)
plus its vertical offset times the step profile (5 segments, :func:`drake_ca.core.vertical.plan.plan_vertical`
with ``vertical_profile="step"``). Positions and all their derivatives are the sums of the two parts.

At one detection range r a pair ``(push_g, dc_deg)`` is **feasible** when both hold:

* the sampled 3-D minimum separation over t >= t1 is >= ``required_separation_m``: ``samples``
  uniform times over [t1, t_end] (the later end of the two profiles), twice refined on a finer
  grid around the smallest sample, then the closed-form minimum of the straight flight after
  t_end (both UAVs are back on their lines);
* both UAVs' rotor thrusts stay in [0, u_max]: the flat inverse
  (:func:`drake_ca.core.flat_inverse.flat_rotor_thrusts`, no yaw moment, as
  :func:`drake_ca.core.flat_inverse.plan_rotor_thrusts`) of the summed acceleration, jerk and snap,
  yaw = the UAV's heading + :data:`drake_ca.core.lateral.flyability.PLANT_YAW_ALONG_X_RAD` (the plant
  convention), at ``thrust_points`` times inside each interval between consecutive knots of the
  union of both profiles' knots (the first and last 1e-9 of the interval inside it, so the one-sided
  values at every knot, where the step's acceleration jumps, are sampled).

The smallest feasible r is searched as :mod:`drake_ca.core.detection` does: a geometric scan of
``scan_points`` ranges from d_col to the relevant cap (w t_H, at most r_max), the first feasible scan
point, then bisection between it and the scan point below to ``tol_m``. **Assumed**: feasibility is
monotone in r inside that bracket (and nothing is claimed below the last infeasible scan point),
the same assumption as the committed r* search.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from drake_ca.core.config import VerticalEncounterConfig, as_vertical_config
from drake_ca.core.detection import relevant_range_cap
from drake_ca.core.encounter import check_angle, standard_encounter
from drake_ca.core.errors import check_range
from drake_ca.core.flat_inverse import flat_rotor_thrusts
from drake_ca.core.lateral.flyability import PLANT_YAW_ALONG_X_RAD
from drake_ca.core.maneuvers import decision_context, plan_encounter
from drake_ca.core.policy import DC
from drake_ca.core.vertical.plan import plan_vertical


@dataclass(frozen=True, kw_only=True)
class CombinedVerticalSampling:
    """Sampling and search settings of the measurement."""

    samples: int = 20_000
    """Uniform separation samples over [t1, t_end]."""
    refine_samples: int = 201
    """Samples of each of the two refinements around the smallest separation sample."""
    thrust_points: int = 64
    """Rotor-thrust samples per interval between consecutive knots (both profiles' knots)."""
    tol_m: float = 0.01
    """Final bracket width of the r search (m)."""
    scan_points: int = 16
    """Geometric scan grid from d_col to the relevant cap (as :class:`drake_ca.core.detection.SearchConfig`)."""

    def __post_init__(self) -> None:
        check_range("samples", self.samples, 2, 1e7)
        check_range("refine_samples", self.refine_samples, 3, 1e6)
        check_range("thrust_points", self.thrust_points, 2, 1e5)
        check_range("tol_m", self.tol_m, 0.0, math.inf, low_open=True)
        check_range("scan_points", self.scan_points, 2, 10_000)


def step_config() -> VerticalEncounterConfig:
    """The vertical step of the measurement: ``vertical_profile="step"``, +-8 m band."""
    return VerticalEncounterConfig(vertical_profile="step", altitude_band_m=8.0)


def profile_values(breaks, coeffs, t, order: int) -> np.ndarray:
    """d^order/dt^order of scalar piecewise polynomials at times ``t`` (K, N); 0 outside the plan.

    ``breaks`` (K, S + 1), ``coeffs`` (K, S, n) normalised-time coefficients (ascending powers).
    """
    n_seg, n_coef = coeffs.shape[1], coeffs.shape[2]
    seg = np.zeros(t.shape, dtype=int)
    for j in range(1, n_seg):
        seg += t >= breaks[:, j : j + 1]
    lo = np.take_along_axis(breaks, seg, 1)
    h = np.take_along_axis(breaks, seg + 1, 1) - lo
    with np.errstate(invalid="ignore", divide="ignore"):
        x = np.where(h > 0.0, (t - lo) / h, 0.0)
    fall = np.array([math.perm(i, order) for i in range(n_coef)], dtype=float)
    val = np.zeros(t.shape)
    for i in range(n_coef - 1, order - 1, -1):
        val = val * x + fall[i] * np.take_along_axis(coeffs[:, :, i], seg, 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        val = np.where(h > 0.0, val / h**order, 0.0)
    inside = (t >= breaks[:, :1]) & (t <= breaks[:, -1:])
    return np.where(inside, val, 0.0)


def plans(angle_deg, range_m, push_g, dc_deg, config: VerticalEncounterConfig):
    """Context and both parts' plans of K pairs: ``(ctx, lateral, vertical)`` (arrays (K,))."""
    enc = standard_encounter(angle_deg, range_m, speed_m_s=config.speed_m_s)
    ctx = decision_context(enc, detection_range_m=range_m, config=config)
    lateral = plan_encounter(ctx, np.full(np.shape(range_m), DC), dc_deg)
    vertical = plan_vertical(ctx, push_g, config=config)
    return ctx, lateral, vertical


def _offsets(lateral, vertical, uav: str):
    lat = lateral.offset_a if uav == "a" else lateral.offset_b
    ver = vertical.offset_a if uav == "a" else vertical.offset_b
    return np.concatenate([lat, np.zeros(lat.shape[:-1] + (1,))], axis=-1), ver


def minimum_separation_sampled(ctx, lateral, vertical, sampling: CombinedVerticalSampling) -> np.ndarray:
    """Sampled 3-D d_min over t >= t1 of the combined plans (module docstring), (K,)."""
    enc = ctx.encounter
    lb, vb = lateral.context.breaks_s, vertical.context.breaks_s
    la, va = _offsets(lateral, vertical, "a")
    lbo, vbo = _offsets(lateral, vertical, "b")
    d_lat, d_ver = lbo - la, vbo - va  # relative offsets (B - A), (K, 3)
    c = np.concatenate([enc.p_b - enc.p_a, np.zeros(enc.p_a.shape[:-1] + (1,))], axis=-1)
    w = np.concatenate([enc.v_b - enc.v_a, np.zeros(enc.v_a.shape[:-1] + (1,))], axis=-1)
    t1 = lb[:, :1]
    t_end = np.maximum(lb[:, -1:], vb[:, -1:])

    def dist(t):
        rel = (c[:, None, :] + w[:, None, :] * t[..., None]
               + d_lat[:, None, :] * profile_values(lb, lateral.bump, t, 0)[..., None]
               + d_ver[:, None, :] * profile_values(vb, vertical.bump, t, 0)[..., None])
        return np.linalg.norm(rel, axis=-1)

    t = t1 + (t_end - t1) * np.linspace(0.0, 1.0, sampling.samples)[None, :]
    d = dist(t)
    k = np.argmin(d, axis=1)
    best = d[np.arange(d.shape[0]), k]
    step = (t_end - t1)[:, 0] / (sampling.samples - 1)
    centre = t[np.arange(d.shape[0]), k]
    frac = np.linspace(-1.0, 1.0, sampling.refine_samples)[None, :]
    for _ in range(2):
        tt = np.clip(centre[:, None] + step[:, None] * frac, t1, t_end)
        dd = dist(tt)
        j = np.argmin(dd, axis=1)
        centre = tt[np.arange(dd.shape[0]), j]
        best = np.minimum(best, dd[np.arange(dd.shape[0]), j])
        step = step * 2.0 / (sampling.refine_samples - 1)
    # straight flight after t_end: both UAVs are on their original lines (offsets are zero)
    p_end = c + w * t_end
    ww = np.einsum("ki,ki->k", w, w)
    s = np.maximum(-np.einsum("ki,ki->k", p_end, w) / np.where(ww > 0.0, ww, 1.0), 0.0)
    after = np.linalg.norm(p_end + w * s[:, None], axis=-1)
    return np.minimum(best, after)


def thrust_sample_times(lateral, vertical, points: int) -> np.ndarray:
    """(K, M) times: ``points`` per interval of the union of both profiles' knots, 1e-9 inside."""
    knots = np.sort(np.concatenate([lateral.context.breaks_s, vertical.context.breaks_s], axis=-1), axis=-1)
    lo, hi = knots[:, :-1, None], knots[:, 1:, None]
    h = hi - lo
    s = np.linspace(1e-9, 1.0 - 1e-9, points)
    return (lo + h * s).reshape(knots.shape[0], -1)


def rotor_thrusts(ctx, lateral, vertical, uav: str, times, *, vehicle) -> np.ndarray:
    """(K, M, 4) rotor thrusts of one UAV's combined plan at ``times`` (K, M) (module docstring)."""
    lat, ver = _offsets(lateral, vertical, uav)
    lb, vb = lateral.context.breaks_s, vertical.context.breaks_s
    derivs = [lat[:, None, :] * profile_values(lb, lateral.bump, times, k)[..., None]
              + ver[:, None, :] * profile_values(vb, vertical.bump, times, k)[..., None] for k in (2, 3, 4)]
    v = ctx.encounter.v_a if uav == "a" else ctx.encounter.v_b
    yaw = np.arctan2(v[:, 1], v[:, 0]) + PLANT_YAW_ALONG_X_RAD
    yaw = np.broadcast_to(yaw[:, None], times.shape).ravel()
    u = flat_rotor_thrusts(*(d.reshape(-1, 3) for d in derivs), yaw_rad=yaw, vehicle=vehicle,
                           include_yaw_moment=False)
    return u.reshape(times.shape + (4,))


def feasible(angle_deg, range_m, push_g, dc_deg, *, config: VerticalEncounterConfig,
             sampling: CombinedVerticalSampling) -> np.ndarray:
    """Both conditions of the module docstring for K pairs at ranges ``range_m`` (all (K,))."""
    ctx, lateral, vertical = plans(angle_deg, range_m, push_g, dc_deg, config)
    ok = ctx.active.copy()
    if np.any(ok):
        j = np.flatnonzero(ok)
        sub = [ctx.take(j), _take(lateral, j), _take(vertical, j)]
        ok[j] = minimum_separation_sampled(*sub, sampling) >= config.required_separation_m
    if np.any(ok):
        j = np.flatnonzero(ok)
        sub = [ctx.take(j), _take(lateral, j), _take(vertical, j)]
        times = thrust_sample_times(sub[1], sub[2], sampling.thrust_points)
        u_max = config.vehicle.max_rotor_thrust_n
        fly = np.ones(j.size, dtype=bool)
        for uav in ("a", "b"):
            u = rotor_thrusts(*sub, uav, times, vehicle=config.vehicle)
            fly &= np.all((u >= 0.0) & (u <= u_max), axis=(1, 2))
        ok[j] = fly
    return ok


def _take(plan, j):
    """Rows ``j`` of a plan (its own breaks kept)."""
    pick = lambda x: None if x is None else np.asarray(x)[j]  # noqa: E731
    return replace(plan, context=plan.context.take(j), strategy=pick(plan.strategy), magnitude=pick(plan.magnitude),
                   role_a=pick(plan.role_a), role_b=pick(plan.role_b), offset_a=pick(plan.offset_a),
                   offset_b=pick(plan.offset_b), bump=pick(plan.bump), bump_sq=pick(plan.bump_sq),
                   heading_change_deg=pick(plan.heading_change_deg))


def smallest_ranges(angle_deg: float, push_g, dc_deg, *, config: VerticalEncounterConfig | None = None,
                    sampling: CombinedVerticalSampling | None = None) -> np.ndarray:
    """Smallest feasible detection range (m) of each pair, (K,); inf where no scanned range works."""
    cfg = step_config() if config is None else as_vertical_config(config)
    smp = CombinedVerticalSampling() if sampling is None else sampling
    push, dc = np.broadcast_arrays(*(np.atleast_1d(np.asarray(x, dtype=float)) for x in (push_g, dc_deg)))
    angle = float(check_angle(angle_deg))
    n = push.size
    cap = float(relevant_range_cap(np.array([angle]), config=cfg)[0])
    grid = cfg.r_min_m * (cap / cfg.r_min_m) ** np.linspace(0.0, 1.0, smp.scan_points)
    found = np.zeros(n, dtype=bool)
    k_star = np.zeros(n, dtype=int)
    for k, r in enumerate(grid):
        j = np.flatnonzero(~found)
        if j.size == 0:
            break
        ok = feasible(angle, np.full(j.size, r), push[j], dc[j], config=cfg, sampling=smp)
        k_star[j[ok]] = k
        found[j[ok]] = True
    hi = grid[k_star]
    lo = np.where(k_star > 0, grid[np.maximum(k_star - 1, 0)], hi)
    while True:
        j = np.flatnonzero(found & (hi - lo > smp.tol_m))
        if j.size == 0:
            return np.where(found, hi, np.inf)
        mid = 0.5 * (lo[j] + hi[j])
        ok = feasible(angle, mid, push[j], dc[j], config=cfg, sampling=smp)
        hi[j[ok]], lo[j[~ok]] = mid[ok], mid[~ok]


PUSH_GRID_G = tuple(np.linspace(0.0, 5.0, 11))
"""Default climber pushes (g): 0, 0.5, ..., 5."""
DC_GRID_DEG = tuple(np.linspace(0.0, 30.0, 13))
"""Default heading changes (deg): 0, 2.5, ..., 30 (left, as the committed DC)."""


def combined_vertical_optimum(angles_deg, *, push_g=PUSH_GRID_G, dc_deg=DC_GRID_DEG,
                              config: VerticalEncounterConfig | None = None,
                              sampling: CombinedVerticalSampling | None = None) -> dict:
    """Per angle, the best pair on the (push, heading change) grid and the vertical-only best.

    Returns:
        ``{"angles_deg", "push_g", "dc_deg", "r_m" (A, P, D), "vertical", "lateral", "combined",
        "wall_time_s"}``; ``vertical`` (dc = 0 column), ``lateral`` (push = 0 row) and ``combined``
        (the whole grid) each hold ``r_star_m``, ``push_g`` and ``dc_deg`` arrays over the angles.
    """
    angles = np.atleast_1d(check_angle(angles_deg)).astype(float)
    push = np.atleast_1d(np.asarray(push_g, dtype=float))
    dc = np.atleast_1d(np.asarray(dc_deg, dtype=float))
    cfg = step_config() if config is None else as_vertical_config(config)
    check_range("push_g", push, 0.0, cfg.max_push_g)
    check_range("dc_deg", dc, 0.0, cfg.max_heading_change_deg)
    gp, gd = (x.ravel() for x in np.meshgrid(push, dc, indexing="ij"))
    t0 = time.perf_counter()
    r = np.stack([smallest_ranges(a, gp, gd, config=cfg, sampling=sampling) for a in angles])  # (A, P*D)
    out = {"angles_deg": angles, "push_g": push, "dc_deg": dc, "r_m": r.reshape(angles.size, push.size, dc.size)}
    for name, sel in (("vertical", gd == 0.0), ("lateral", gp == 0.0), ("combined", np.ones(gp.size, bool))):
        rr = np.where(sel[None, :], r, np.inf)
        k = np.argmin(rr, axis=1)
        out[name] = {"r_star_m": rr[np.arange(angles.size), k], "push_g": gp[k], "dc_deg": gd[k]}
    out["wall_time_s"] = time.perf_counter() - t0
    return out


__all__ = ["DC_GRID_DEG", "PUSH_GRID_G", "CombinedVerticalSampling", "combined_vertical_optimum", "feasible", "minimum_separation_sampled",
           "profile_values", "rotor_thrusts", "smallest_ranges", "step_config", "thrust_sample_times"]
