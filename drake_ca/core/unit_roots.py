"""Real roots in [0, 1] of batched polynomials, by Bernstein subdivision (no eigenvalues).

The roots are isolated exactly: on an interval, the number of sign changes of a polynomial's
Bernstein coefficients bounds the number of its roots there (Descartes' rule in the
Bernstein basis; zeros are skipped). No change: no root; one change: exactly one, found by
bracketed Newton iterations to machine precision; more: the interval is halved by de
Casteljau's algorithm and both halves are checked again. Subdivision never adds sign changes,
so a polynomial of degree n has at most n roots reported. Two roots closer than
``2 ** -MAX_DEPTH`` (a double root) are reported once, at the middle of their interval.

Every step is elementwise IEEE arithmetic, so the roots are the same bits on every CPU, which
the companion matrix's LAPACK eigenvalues are not (:mod:`drake_ca.core.portable`).
"""

from __future__ import annotations

from functools import cache
from math import comb

import numpy as np

MAX_DEPTH = 40
"""Deepest halving of [0, 1]: intervals down to 2**-40 (about 1e-12)."""
NEWTON_ITERS = 40
"""Bracketed Newton (or bisection) steps per isolated root: converges far sooner; a fixed count
keeps the arithmetic the same for every root."""


@cache
def _to_bernstein(n: int) -> np.ndarray:
    """(n + 1, n + 1): ascending monomial coefficients -> Bernstein coefficients on [0, 1]."""
    m = np.zeros((n + 1, n + 1))
    for i in range(n + 1):
        for j in range(i + 1):
            m[j, i] = comb(i, j) / comb(n, j)
    return m


def _horner(coefs: np.ndarray, x: np.ndarray) -> np.ndarray:
    out = coefs[..., -1].copy()
    for k in range(coefs.shape[-1] - 2, -1, -1):
        out = out * x + coefs[..., k]
    return out


def _variations(b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sign changes of each row (zeros skipped), and the sign of its first non-zero entry."""
    s = np.sign(b)
    cols = np.arange(b.shape[-1])
    last = np.maximum.accumulate(np.where(s != 0, cols, 0), axis=-1)
    filled = np.take_along_axis(s, last, axis=-1)
    changes = np.sum(filled[:, 1:] * filled[:, :-1] < 0, axis=-1)
    first = np.take_along_axis(s, np.argmax(s != 0, axis=-1)[:, None], axis=-1)[:, 0]
    return changes, first


def _halves(b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """De Casteljau at 1/2: Bernstein coefficients of the left and the right half."""
    n = b.shape[-1] - 1
    left, right = np.empty_like(b), np.empty_like(b)
    left[:, 0], right[:, n] = b[:, 0], b[:, n]
    w = b
    for j in range(1, n + 1):
        w = 0.5 * (w[:, :-1] + w[:, 1:])
        left[:, j], right[:, n - j] = w[:, 0], w[:, -1]
    return left, right


def _refine(coefs, lo, hi, sign_lo) -> np.ndarray:
    """The root in (lo, hi) of each row, where f has sign ``sign_lo`` just right of lo."""
    deriv = coefs[:, 1:] * np.arange(1, coefs.shape[-1])
    x = 0.5 * (lo + hi)
    for _ in range(NEWTON_ITERS):
        fx = _horner(coefs, x)
        zero = fx == 0.0
        below = np.sign(fx) == sign_lo
        lo = np.where(below | zero, x, lo)
        hi = np.where(below & ~zero, hi, x)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = x - fx / _horner(deriv, x)
        inside = (step > lo) & (step < hi)
        x = np.where(zero, x, np.where(inside, step, 0.5 * (lo + hi)))
    return x


def unit_interval_roots(coefs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Real roots in [0, 1] of polynomials ``(Q, n + 1)`` (ascending powers).

    Returns:
        ``(roots, valid)``, both ``(Q, n)``: the roots of each row in its first entries, in
        increasing order, where ``valid``; the other entries are 0.0 (an end of the interval,
        so a caller that evaluates every entry only adds a point it checks anyway).
    """
    coefs = np.asarray(coefs, dtype=float)
    q_count, n = coefs.shape[0], coefs.shape[-1] - 1
    roots = np.zeros((q_count, max(n, 0)))
    valid = np.zeros((q_count, max(n, 0)), dtype=bool)
    if n < 1 or q_count == 0:
        return roots, valid
    b = np.einsum("qj,ji->qi", coefs, _to_bernstein(n))
    row = np.arange(q_count)
    lo, width = np.zeros(q_count), np.ones(q_count)
    found_row, found_x = [], []
    isolated = ([], [], [], [])
    for depth in range(MAX_DEPTH + 1):
        changes, first = _variations(b)
        one = changes == 1
        if np.any(one):
            for acc, v in zip(isolated, (row[one], lo[one], lo[one] + width[one], first[one]), strict=True):
                acc.append(v)
        more = changes >= 2
        if depth == MAX_DEPTH:
            found_row.append(row[more])
            found_x.append(lo[more] + 0.5 * width[more])
            break
        if not np.any(more):
            break
        left, right = _halves(b[more])
        half = 0.5 * width[more]
        b = np.concatenate([left, right])
        row = np.concatenate([row[more], row[more]])
        lo = np.concatenate([lo[more], lo[more] + half])
        width = np.concatenate([half, half])
    if isolated[0]:
        rows = np.concatenate(isolated[0])
        found_row.append(rows)
        found_x.append(_refine(coefs[rows], *(np.concatenate(v) for v in isolated[1:])))
    rows = np.concatenate(found_row) if found_row else np.zeros(0, dtype=int)
    xs = np.concatenate(found_x) if found_x else np.zeros(0)
    order = np.lexsort((xs, rows))
    rows, xs = rows[order], xs[order]
    rank = np.arange(rows.size) - np.searchsorted(rows, rows, side="left")
    keep = rank < n  # never more than n (subdivision adds no sign change)
    roots[rows[keep], rank[keep]] = np.clip(xs[keep], 0.0, 1.0)
    valid[rows[keep], rank[keep]] = True
    return roots, valid


__all__ = ["MAX_DEPTH", "unit_interval_roots"]
