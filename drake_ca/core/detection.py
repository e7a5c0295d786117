"""Detection range r*_theta of a policy: scan, then Illinois Regula Falsi, batched.

For every (policy, angle) pair, ``g(r) = d_min(r) - d_req`` for the maneuver that the policy
picks when the UAVs decide at range r, with ``g = -d_req`` (as if d_min were 0) when the
maneuver is vetoed by the flyability predicate or none happens; ``d_req = d_col +
separation_margin_m`` (0.1 m by default, for tracking error; 0 gives docs/model.md's d_col).
r* is the smallest r in [d_col, r_max] with ``g(r) >= 0``. With a veto, g need not change sign once, so the search
does not assume monotonicity: it scans a geometric grid from d_col up to the largest range
that matters, takes the first feasible grid point, and refines the bracket below it with the
Illinois variant of Regula Falsi (bisection when a step stalls) until it is narrower than
``tol_m``. The reported r* is the bracket's feasible end, so it is always a feasible range.
A decision is only taken once a collision is predicted within the horizon, so every range
above ``w t_H`` (w = closing speed) behaves as ``w t_H``: the scan stops there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_ca.core.config import EncounterConfig
from drake_ca.core.encounter import Encounter, check_angle, standard_encounter
from drake_ca.core.errors import check_range
from drake_ca.core.family import family_of
from drake_ca.core.maneuvers import decision_context
from drake_ca.core.policy import (
    DC,
    SC,
    BatchPolicy,
    as_batch_policy,
)
from drake_ca.core.portable import power
from drake_ca.core.separation import minimum_separation, peak_bump_acceleration


@dataclass(frozen=True, kw_only=True)
class SearchConfig:
    """Settings of the r* search."""

    tol_m: float = 1e-3
    """Final bracket width (m)."""
    scan_points: int = 16
    """Geometric scan grid size from d_col to the largest relevant range."""
    max_iterations: int = 60
    """Refinement iterations at most (a pair that has not converged keeps its bracket)."""

    def __post_init__(self) -> None:
        check_range("tol_m", self.tol_m, 0.0, np.inf, low_open=True)
        check_range("scan_points", self.scan_points, 2, 10_000)
        check_range("max_iterations", self.max_iterations, 1, 10_000)


@dataclass(frozen=True)
class Evaluation:
    """The outcome of deciding at range r (arrays over the batch)."""

    g: np.ndarray
    d_min_m: np.ndarray
    feasible: np.ndarray
    strategy: np.ndarray
    magnitude: np.ndarray
    tau_s: np.ndarray
    plan: object


def standard_builder(angles_deg, ranges_m, *, config: EncounterConfig) -> Encounter:
    """docs/model.md's encounter at the given angles and ranges (the default builder)."""
    return standard_encounter(angles_deg, ranges_m, speed_m_s=config.speed_m_s)


def evaluate_at_range(
    policy: BatchPolicy,
    angles_deg,
    ranges_m,
    *,
    config: EncounterConfig,
    flyability=None,
    mask=None,
    builder=standard_builder,
) -> Evaluation:
    """Plan, separation and flyability for P policies at ranges ``(P, A)`` and angles ``(A,)``.

    The policy sees every pair (its batch is rectangular); planning, separation and
    flyability are computed only where ``mask`` is True (elsewhere ``g`` is NaN and
    ``feasible`` False).
    """
    shape = np.shape(ranges_m)
    enc = builder(np.broadcast_to(angles_deg, shape), ranges_m, config=config)
    ctx = decision_context(enc, detection_range_m=ranges_m, config=config)
    outputs = policy(ctx.inputs)
    idx = np.flatnonzero(np.ones(shape, dtype=bool) if mask is None else mask)
    sub = ctx.take(idx)
    strategy, magnitude, plan = family_of(config).plan(sub, outputs, idx, config=config, flyability=flyability)
    d_sub = minimum_separation(plan)
    d_req = config.required_separation_m
    geometric_ok = sub.active & (d_sub >= d_req)
    ok = geometric_ok.copy()
    if flyability is not None and np.any(ok):
        j = np.flatnonzero(ok)
        # One call for both UAVs (the predictor's per-call overhead is what costs).
        both = np.concatenate([j, j])
        role = np.concatenate([plan.role_a[j], plan.role_b[j]])
        speed = np.full(both.shape, config.speed_m_s)
        extra = {} if plan.heading_change_deg is None else {"heading_change_deg": plan.heading_change_deg[both]}
        fly = np.asarray(flyability(plan.strategy[both], speed, plan.magnitude[both], sub.tau_s[both], role, **extra),
                         dtype=bool)
        ok[j] = fly[: j.size] & fly[j.size :]
    # Vetoed or no maneuver: as if d_min were 0. Geometrically infeasible: d_min - d_req < 0.
    g_sub = np.where(ok, d_sub - d_req, np.where(geometric_ok | ~sub.active, -d_req, d_sub - d_req))
    full = lambda v, fill: _scatter(shape, idx, v, fill)  # noqa: E731
    return Evaluation(
        full(g_sub, np.nan), full(d_sub, np.nan), full(ok, False), strategy, magnitude, ctx.tau_s, plan
    )


def _scatter(shape, idx, values, fill):
    out = np.full(int(np.prod(shape)), fill, dtype=np.asarray(values).dtype)
    out[idx] = values
    return out.reshape(shape)


def relevant_range_cap(angles_deg, *, config: EncounterConfig, builder=standard_builder) -> np.ndarray:
    """Largest range that matters: w t_H (the decision waits for the horizon), at most r_max."""
    enc = builder(angles_deg, np.full(np.shape(angles_deg), config.r_max_m), config=config)
    closing = np.linalg.norm(enc.v_b - enc.v_a, axis=-1)
    return np.clip(closing * config.horizon_s, config.r_min_m, config.r_max_m)


@dataclass(frozen=True)
class DetectionResult:
    """r* per (policy, angle) and the decision taken there; arrays of shape (P, A)."""

    angles_deg: np.ndarray
    r_star_m: np.ndarray
    iterations: np.ndarray
    d_min_m: np.ndarray
    feasible: np.ndarray
    strategy: np.ndarray
    magnitude: np.ndarray
    tau_s: np.ndarray
    peak_accel_m_s2: np.ndarray

    def r_min(self) -> np.ndarray:
        """R_min per policy: the worst r* over the angles (paper eq. 4)."""
        return self.r_star_m.max(axis=-1)


def detection_ranges(
    policy,
    angles_deg,
    *,
    config: EncounterConfig | None = None,
    search: SearchConfig | None = None,
    flyability=None,
    builder=standard_builder,
) -> DetectionResult:
    """r*_theta for every policy of a batch at every angle (see the module docstring).

    Args:
        policy: a batch policy ``(P, K, 4) -> (P, K, 3)`` or a single-policy callable.
        angles_deg: approach angles in (0, 180].
        config: encounter configuration (default ``EncounterConfig()``).
        search: search settings (default ``SearchConfig()``).
        flyability: optional predicate (see ``drake_ca.core.policy``) that vetoes maneuvers.
        builder: ``(angles, ranges, config=) -> Encounter`` placing the UAVs; the default is
            docs/model.md's standard encounter (tests pass swapped or mirrored ones).
    """
    config = EncounterConfig() if config is None else config
    search = SearchConfig() if search is None else search
    policy = as_batch_policy(policy)
    angles = np.atleast_1d(check_angle(angles_deg))
    n_pol, n_ang = policy.n_policies, angles.size
    shape = (n_pol, n_ang)
    lo_r = np.full(shape, config.r_min_m)
    cap = np.broadcast_to(relevant_range_cap(angles, config=config, builder=builder), shape)
    frac = np.linspace(0.0, 1.0, search.scan_points)
    grid = lo_r[..., None] * power((cap / lo_r)[..., None], frac)  # (P, A, K)
    found = np.zeros(shape, dtype=bool)
    k_star = np.zeros(shape, dtype=int)
    g_grid = np.empty(shape + (search.scan_points,))
    for k in range(search.scan_points):
        ev = evaluate_at_range(policy, angles, grid[..., k], config=config, flyability=flyability, mask=~found, builder=builder)
        g_grid[..., k] = ev.g
        first = ev.feasible & ~found
        k_star = np.where(first, k, k_star)
        found |= ev.feasible
    iterations = np.where(found, k_star + 1, search.scan_points)
    take = lambda k: np.take_along_axis(grid, k[..., None], -1)[..., 0]  # noqa: E731
    take_g = lambda k: np.take_along_axis(g_grid, k[..., None], -1)[..., 0]  # noqa: E731
    hi, g_hi = take(k_star), take_g(k_star)
    lo, g_lo = take(np.maximum(k_star - 1, 0)), take_g(np.maximum(k_star - 1, 0))
    active = found & (k_star > 0) & (hi - lo > search.tol_m)
    side = np.zeros(shape, dtype=int)  # Illinois bookkeeping: which end was kept last
    width0 = hi - lo
    for it in range(search.max_iterations):
        if not np.any(active):
            break
        with np.errstate(invalid="ignore", divide="ignore"):
            x = (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
        stalled = (it % 4 == 3) & (hi - lo > 0.5 * width0)
        bad = ~np.isfinite(x) | (x <= lo) | (x >= hi) | stalled
        x = np.where(bad, 0.5 * (lo + hi), x)
        x = np.where(active, x, hi)
        ev = evaluate_at_range(policy, angles, x, config=config, flyability=flyability, mask=active, builder=builder)
        iterations += active
        ok = ev.feasible & active
        fail = ~ev.feasible & active
        # Illinois: halve the function value at the end that is retained twice in a row.
        g_lo = np.where(ok & (side == 1), 0.5 * g_lo, g_lo)
        g_hi = np.where(fail & (side == -1), 0.5 * g_hi, g_hi)
        hi, g_hi = np.where(ok, x, hi), np.where(ok, ev.g, g_hi)
        lo, g_lo = np.where(fail, x, lo), np.where(fail, ev.g, g_lo)
        side = np.where(ok, 1, np.where(fail, -1, side))
        width0 = np.where((it % 4 == 3) & active, hi - lo, width0)
        active &= hi - lo > search.tol_m
    r_star = np.where(found, hi, config.penalty_range_m)
    final = evaluate_at_range(
        policy, angles, np.where(found, hi, cap), config=config, flyability=flyability, builder=builder
    )
    plan = final.plan
    offset = np.maximum(np.linalg.norm(plan.offset_a, axis=-1), np.linalg.norm(plan.offset_b, axis=-1))
    peak = (offset * peak_bump_acceleration(plan.bump, plan.context.breaks_s)).reshape(shape)
    return DetectionResult(
        angles, r_star, iterations, final.d_min_m, found, final.strategy, final.magnitude, final.tau_s, peak
    )


__all__ = ["DC", "SC", "DetectionResult", "SearchConfig", "detection_ranges", "evaluate_at_range"]
