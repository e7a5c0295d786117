"""Exact minimum separation of two planned UAVs, vectorised across encounters.

The relative position is ``r(t) = c + w t + D b(t)`` (original lines plus the offset
difference times the shared bump), so on each segment ``|r|^2`` is a degree-14 polynomial
in normalised time. Its minimum is taken over the segment ends and the real roots of its
derivative, which are isolated *exactly*, not sampled: on each of 4 subintervals the
derivative's Bernstein coefficients are checked (Descartes' rule for the Bernstein basis).
No sign variation means no root; one variation means exactly one root, found by
bracketed Newton iterations to machine precision; two or more (rare) send that segment to
all its real roots by Bernstein subdivision (:mod:`drake_ca.core.unit_roots`). After t5 both fly their original lines:
closed form.

The offsets may be 3-D (the vertical strategy, :mod:`drake_ca.core.vertical.plan`): the original
lines are level (z = 0), so ``c`` and ``w`` get a zero z component and ``|r|^2`` is the same
degree-14 polynomial with 3-D dot products; the isolation above is unchanged.
"""

from __future__ import annotations

from math import comb

import numpy as np

from drake_ca.core.maneuvers import EncounterPlan
from drake_ca.core.portable import dot, matmul, powers
from drake_ca.core.unit_roots import unit_interval_roots

_DEG = 14
_NSUB = 4
_NEWTON_ITERS = 14


def _bernstein_matrices() -> np.ndarray:
    """(14, NSUB * 14): monomial coefs of a degree-13 polynomial -> Bernstein coefs per subinterval."""
    n = _DEG - 1
    blocks = []
    for k in range(_NSUB):
        u0, dl = k / _NSUB, 1.0 / _NSUB
        shift = np.zeros((n + 1, n + 1))  # a_j -> a'_m
        for j in range(n + 1):
            for m in range(j + 1):
                shift[j, m] = comb(j, m) * u0 ** (j - m) * dl**m
        bern = np.zeros((n + 1, n + 1))  # a'_m -> b_i
        for i in range(n + 1):
            for m in range(i + 1):
                bern[m, i] = comb(i, m) / comb(n, m)
        blocks.append(matmul(shift, bern))
    return np.concatenate(blocks, axis=1)


_BERN = _bernstein_matrices()
_DERIV = np.arange(1, _DEG + 1, dtype=float)


_dot = dot


def _polyval(coefs: np.ndarray, s: np.ndarray) -> np.ndarray:
    out = coefs[..., -1].copy()
    for k in range(coefs.shape[-1] - 2, -1, -1):
        out = out * s + coefs[..., k]
    return out


def _subset(plan: EncounterPlan, idx: np.ndarray) -> EncounterPlan:
    """The flat rows ``idx`` of a plan (only the fields the separation needs)."""
    flat = lambda x, k: x.reshape((-1,) + x.shape[x.ndim - k :])[idx]  # noqa: E731
    return EncounterPlan(
        plan.context.take(idx), None, None, None, None,
        flat(plan.offset_a, 1), flat(plan.offset_b, 1), flat(plan.bump, 2), flat(plan.bump_sq, 2),
    )


def separation_polynomials(plan: EncounterPlan) -> np.ndarray:
    """``|r|^2`` per segment: ``(..., 4, 15)`` ascending powers of normalised time."""
    enc = plan.context.encounter
    c, w = enc.p_b - enc.p_a, enc.v_b - enc.v_a
    delta = plan.offset_b - plan.offset_a
    if delta.shape[-1] > c.shape[-1]:
        # 3-D offsets over level original lines: pad c and w with z = 0.
        pad = [(0, 0)] * (c.ndim - 1) + [(0, delta.shape[-1] - c.shape[-1])]
        c, w = np.pad(c, pad), np.pad(w, pad)
    t = plan.context.breaks_s
    h = np.diff(t, axis=-1)
    a = c[..., None, :] + w[..., None, :] * t[..., :-1, None]  # (..., 4, 2)
    e = w[..., None, :] * h[..., :, None]
    d = delta[..., None, :]
    b = plan.bump  # (..., 4, 8)
    poly = np.zeros(b.shape[:-1] + (_DEG + 1,))
    poly[..., 0] += _dot(a, a)
    poly[..., 1] += 2.0 * _dot(a, e)
    poly[..., 2] += _dot(e, e)
    poly[..., 0:8] += 2.0 * _dot(a, d)[..., None] * b
    poly[..., 1:9] += 2.0 * _dot(e, d)[..., None] * b
    poly += _dot(delta, delta)[..., None, None] * plan.bump_sq
    return poly


def _newton_min(fcoef: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The unique root of f in [lo, hi] (f(lo) < 0 < f(hi)), bracketed Newton, batched."""
    dcoef = fcoef[..., 1:] * np.arange(1, fcoef.shape[-1])
    flo = _polyval(fcoef, lo)
    fhi = _polyval(fcoef, hi)
    x = np.clip(lo - flo * (hi - lo) / (fhi - flo), lo, hi)
    for _ in range(_NEWTON_ITERS):
        fx = _polyval(fcoef, x)
        neg = fx < 0.0
        lo = np.where(neg, x, lo)
        hi = np.where(neg, hi, x)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = x - fx / _polyval(dcoef, x)
        inside = (step >= lo) & (step <= hi)
        x = np.where(inside, step, 0.5 * (lo + hi))
    return x


def _segment_min_by_roots(fcoef: np.ndarray, pcoef: np.ndarray) -> np.ndarray:
    """Min of p over [0, 1] from all real roots of f = p' (:mod:`drake_ca.core.unit_roots`), batched."""
    roots, valid = unit_interval_roots(fcoef)
    vals = np.where(valid, _polyval(pcoef[:, None, :], roots), np.inf)
    return np.minimum(np.minimum(pcoef[:, 0], pcoef.sum(axis=-1)), vals.min(axis=-1))


def peak_bump_acceleration(bump: np.ndarray, breaks: np.ndarray) -> np.ndarray:
    """Exact max over t of |b''(t)| (1/s^2) for bumps ``(N, 4, 8)`` with breaks ``(N, 5)``.

    Candidates are the segment ends and the real roots of b''' (degree 4) per segment. The
    peak planned acceleration of a UAV is the norm of its offset times this (its original
    straight line has no acceleration).
    """
    h = np.diff(breaks, axis=-1)  # (N, 4)
    k = np.arange(8)
    acc = bump[..., 2:] * (k[2:] * (k[2:] - 1))  # (N, 4, 6): b'' in s
    jerk = acc[..., 1:] * np.arange(1, 6)  # (N, 4, 5)
    roots, valid = unit_interval_roots(jerk.reshape(-1, 5))
    vals = np.abs(_polyval(acc.reshape(-1, 1, 6), roots))
    vals = np.where(valid, vals, 0.0).max(axis=-1).reshape(h.shape)
    ends = np.maximum(np.abs(acc[..., 0]), np.abs(acc.sum(axis=-1)))
    return (np.maximum(vals, ends) / h**2).max(axis=-1)


def minimum_separation(plan: EncounterPlan) -> np.ndarray:
    """Exact d_min over t >= t1 (planned trajectories, then original lines after t5)."""
    ctx = plan.context
    enc = ctx.encounter
    c, w = enc.p_b - enc.p_a, enc.v_b - enc.v_a
    ww = _dot(w, w)
    # Straight flight: from t5 when maneuvering, from t1 (or 0) otherwise.
    t_from = np.where(ctx.active, ctx.breaks_s[..., -1], np.nan_to_num(ctx.breaks_s[..., 0]))
    t_from = np.where(ctx.active | np.isfinite(ctx.tau_s), t_from, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        t_star = np.where(ww > 0, -_dot(c, w) / ww, t_from)
    t_star = np.maximum(t_star, t_from)
    d2 = _dot(c + w * t_star[..., None], c + w * t_star[..., None])
    act = np.flatnonzero(np.ravel(ctx.active))
    d2 = d2.ravel().copy()
    if act.size:
        poly = separation_polynomials(_subset(plan, act))  # (M, 4, 15)
        d2[act] = np.minimum(d2[act], _active_min(poly))
    return np.sqrt(np.maximum(d2, 0.0)).reshape(np.shape(ctx.active))


def _bernstein_full() -> np.ndarray:
    """(15, 15): monomial -> Bernstein coefficients of a degree-14 polynomial on [0, 1]."""
    n = _DEG
    m = np.zeros((n + 1, n + 1))
    for i in range(n + 1):
        for j in range(i + 1):
            m[j, i] = comb(i, j) / comb(n, j)
    return m


_BERN_FULL = _bernstein_full()


def _active_min(poly: np.ndarray) -> np.ndarray:
    """Exact min over the 4 segments of each row's ``(4, 15)`` polynomials."""
    grid = np.linspace(0.0, 1.0, _NSUB + 1)
    vander = powers(grid, _DEG + 1).T  # (15, NSUB+1)
    ends = np.einsum("msk,kj->msj", poly, vander)  # (M, 4, NSUB+1): values at subinterval ends
    best = ends.min(axis=(-1, -2))
    # A segment whose Bernstein lower bound is above a known value cannot hold the minimum.
    lower = np.einsum("msk,kj->msj", poly, _BERN_FULL).min(axis=-1)
    rows, segs = np.nonzero(lower < best[:, None])
    if rows.size == 0:
        return best
    sub_poly = poly[rows, segs]  # (Q, 15)
    fcoef = sub_poly[:, 1:] * _DERIV  # (Q, 14)
    bern = np.einsum("qk,kj->qj", fcoef, _BERN).reshape(-1, _NSUB, _DEG)
    neg = bern < 0.0
    changes = np.sum(neg[..., 1:] != neg[..., :-1], axis=-1)  # (Q, NSUB)
    q, sub = np.nonzero((changes == 1) & neg[..., 0])
    if q.size:
        lo = grid[sub]
        s = _newton_min(fcoef[q], lo, lo + 1.0 / _NSUB)
        np.minimum.at(best, rows[q], _polyval(sub_poly[q], s))
    hard = np.nonzero(np.any(changes >= 2, axis=-1))[0]
    if hard.size:
        np.minimum.at(best, rows[hard], _segment_min_by_roots(fcoef[hard], sub_poly[hard]))
    return best
