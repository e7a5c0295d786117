"""Exact minimum separation of two planned UAVs, vectorised across encounters.

The relative position is ``r(t) = c + w t + D b(t)`` (original lines plus the offset
difference times the shared bump), so on each segment ``|r|^2`` is a degree-14 polynomial
in normalised time. Its minimum is taken over the segment ends and the real roots of its
derivative, which are isolated *exactly*, not sampled: on each of 4 subintervals the
derivative's Bernstein coefficients are checked (Descartes' rule for the Bernstein basis).
No sign variation means no root; one variation means exactly one root, found by
bracketed Newton iterations to machine precision; two or more (rare) send that segment to
all real roots from companion-matrix eigenvalues. After t5 both fly their original lines:
closed form.
"""

from __future__ import annotations

from math import comb

import numpy as np

from drake_ca.maneuvers import EncounterPlan

_DEG = 14
_NSUB = 4
_NEWTON_ITERS = 14


def _conv_matrix() -> np.ndarray:
    m = np.zeros((64, 15))
    for i in range(8):
        for j in range(8):
            m[8 * i + j, i + j] = 1.0
    return m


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
        blocks.append(shift @ bern)
    return np.concatenate(blocks, axis=1)


_CONV = _conv_matrix()
_BERN = _bernstein_matrices()
_DERIV = np.arange(1, _DEG + 1, dtype=float)


def _dot(a, b):
    return np.einsum("...i,...i->...", a, b)


def _polyval(coefs: np.ndarray, s: np.ndarray) -> np.ndarray:
    out = coefs[..., -1].copy()
    for k in range(coefs.shape[-1] - 2, -1, -1):
        out = out * s + coefs[..., k]
    return out


def separation_polynomials(plan: EncounterPlan) -> np.ndarray:
    """``|r|^2`` per segment: ``(..., 4, 15)`` ascending powers of normalised time."""
    enc = plan.context.encounter
    c, w = enc.p_b - enc.p_a, enc.v_b - enc.v_a
    delta = plan.offset_b - plan.offset_a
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
    outer = (b[..., :, None] * b[..., None, :]).reshape(b.shape[:-1] + (64,))
    poly += _dot(delta, delta)[..., None, None] * (outer @ _CONV)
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


def _segment_min_by_eigen(fcoef: np.ndarray, pcoef: np.ndarray) -> np.ndarray:
    """Min of p over [0, 1] from all real roots of f = p' (companion eigenvalues), batched."""
    n = fcoef.shape[-1] - 1
    out = np.minimum(_polyval(pcoef, np.zeros(len(pcoef))), _polyval(pcoef, np.ones(len(pcoef))))
    for i in range(len(fcoef)):
        roots = np.roots(np.trim_zeros(fcoef[i][::-1], "f")) if np.any(fcoef[i][1:] != 0) else []
        real = np.real(roots[np.abs(np.imag(roots)) <= 1e-9 * (1 + np.abs(roots))]) if len(roots) else []
        real = [r for r in real if 0.0 <= r <= 1.0]
        if real:
            out[i] = min(out[i], _polyval(pcoef[i][None, :], np.array(real)).min())
    del n
    return out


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
        poly = separation_polynomials(plan).reshape(-1, 4, _DEG + 1)[act]  # (M, 4, 15)
        d2[act] = np.minimum(d2[act], _active_min(poly))
    return np.sqrt(np.maximum(d2, 0.0)).reshape(np.shape(ctx.active))


def _active_min(poly: np.ndarray) -> np.ndarray:
    """Exact min over the 4 segments of each row's ``(4, 15)`` polynomials."""
    m = poly.shape[0]
    grid = np.linspace(0.0, 1.0, _NSUB + 1)
    vander = grid[None, :] ** np.arange(_DEG + 1)[:, None]  # (15, NSUB+1)
    best = (poly @ vander).min(axis=(-1, -2))  # values at subinterval ends
    fcoef = poly[..., 1:] * _DERIV  # (M, 4, 14)
    bern = (fcoef @ _BERN).reshape(m, 4, _NSUB, _DEG)
    signs = np.sign(bern)
    changes = np.sum(signs[..., 1:] * signs[..., :-1] < 0, axis=-1)  # (M, 4, NSUB)
    unique_min = (changes == 1) & (bern[..., 0] < 0.0)
    idx = np.nonzero(unique_min)
    if idx[0].size:
        lo = grid[idx[2]]
        s = _newton_min(fcoef[idx[0], idx[1]], lo, lo + 1.0 / _NSUB)
        vals = _polyval(poly[idx[0], idx[1]], s)
        np.minimum.at(best, idx[0], vals)
    hard = np.nonzero(np.any(changes >= 2, axis=-1))
    if hard[0].size:
        vals = _segment_min_by_eigen(fcoef[hard], poly[hard])
        np.minimum.at(best, hard[0], vals)
    return best
