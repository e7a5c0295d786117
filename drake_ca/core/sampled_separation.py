"""Minimum separation of two sampled trajectories (logged states), numpy only.

The exact separation of two *planned* UAVs is :mod:`drake_ca.core.separation`; this is its
counterpart for *flown* ones, whose states are known only at the samples a simulation logged
(positions and velocities). The Hermite error is O(jerk h^3): about 1e-4 m at 20 Hz during
maneuvers, far less at the integrator-step samples the encounter diagram logs.
"""

from __future__ import annotations

import math

import numpy as np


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
    powers = s[None, :] ** np.arange(4)[:, None]  # (4, S)
    sampled = np.linalg.norm(np.einsum("kS,nkd->nSd", powers, c), axis=2).min(axis=1)
    for i in np.flatnonzero(sampled <= sampled.min() + 0.5):
        sq = np.zeros(7)  # |p(s)|^2, ascending powers
        for ax in range(c.shape[2]):
            sq += np.convolve(c[i, :, ax], c[i, :, ax])
        roots = np.roots((np.arange(1, 7) * sq[1:])[::-1])
        cand = [0.0, 1.0] + [r.real for r in roots if abs(r.imag) < 1e-9 and 0.0 < r.real < 1.0]
        for si in cand:
            val = math.sqrt(max(float(np.polyval(sq[::-1], si)), 0.0))
            if val < best[0]:
                best = (val, float(t[i] + si * h[i]))
    return best


__all__ = ["hermite_min_separation"]
