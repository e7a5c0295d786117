"""Minimum separation of two sampled trajectories (logged states), numpy only.

The exact separation of two *planned* UAVs is :mod:`drake_ca.core.separation`; this is its
counterpart for *flown* ones, whose states are known only at the samples a simulation logged
(positions and velocities). The Hermite error is O(jerk h^3): about 1e-4 m at 20 Hz during
maneuvers, far less at the integrator-step samples the encounter diagram logs.
"""

from __future__ import annotations

import numpy as np

from drake_ca.core.portable import powers
from drake_ca.core.unit_roots import unit_interval_roots


def hermite_min_separation(t: np.ndarray, pa, va, pb, vb) -> tuple[float, float]:
    """``(minimum of |p_b - p_a|, its time)`` over sampled positions and velocities.

    Args:
        t: Sample times ``(N,)``, increasing.
        pa, va, pb, vb: Positions and velocities of A and B at the samples, ``(N, d)``.

    Between two samples the relative position is the cubic Hermite interpolant of the sampled
    relative positions and velocities; on every interval whose sampled distance is within
    0.5 m of the smallest, its minimum is found exactly (real roots of the derivative of the
    squared distance, a quintic).
    """
    d, w = pb - pa, vb - va
    dist = np.linalg.norm(d, axis=1)
    best_i = int(np.argmin(dist))
    best = (float(dist[best_i]), float(t[best_i]))
    if len(t) < 2:
        return best
    h = np.diff(t)
    d0, d1, w0, w1 = d[:-1], d[1:], w[:-1] * h[:, None], w[1:] * h[:, None]
    # p(s) = c0 + c1 s + c2 s^2 + c3 s^3 on s in [0, 1] (standard Hermite basis)
    c = np.stack([d0, w0, -3 * d0 - 2 * w0 + 3 * d1 - w1, 2 * d0 + w0 - 2 * d1 + w1], axis=1)
    s = np.linspace(0.0, 1.0, 11)
    sampled = np.linalg.norm(np.einsum("kS,nkd->nSd", powers(s, 4).T, c), axis=2).min(axis=1)
    near = np.flatnonzero(sampled <= sampled.min() + 0.5)
    cn = c[near]  # (Q, 4, d)
    sq = np.zeros((near.size, 7))  # |p(s)|^2, ascending powers (the convolution written out)
    for ax in range(c.shape[2]):
        for j in range(4):
            sq[:, j : j + 4] += cn[:, j, ax, None] * cn[:, :, ax]
    roots, valid = unit_interval_roots(sq[:, 1:] * np.arange(1, 7))
    cand = np.concatenate([np.zeros((near.size, 1)), np.ones((near.size, 1)), roots], axis=1)
    ok = np.concatenate([np.ones((near.size, 2), dtype=bool), valid], axis=1)
    vals = np.zeros(cand.shape)
    for k in range(6, -1, -1):  # Horner
        vals = vals * cand + sq[:, k, None]
    vals = np.where(ok, np.sqrt(np.maximum(vals, 0.0)), np.inf).ravel()
    k = int(np.argmin(vals))  # the first of equal minima, in interval then candidate order
    if vals[k] < best[0]:
        q, j = divmod(k, cand.shape[1])
        best = (float(vals[k]), float(t[near[q]] + cand[q, j] * h[near[q]]))
    return best


__all__ = ["hermite_min_separation"]
