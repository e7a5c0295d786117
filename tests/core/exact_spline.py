"""Exact rational reference for the min-snap spline (the C6 7th-order interpolant)."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np


def exact_min_snap(breaks, waypoints, v0, v1) -> np.ndarray:
    """Solve the 32 x 32 C6 spline system per axis in Fractions; (4, 8, d) normalised coeffs."""
    br = [Fraction(float(b)) for b in breaks]
    h = [br[i + 1] - br[i] for i in range(4)]
    out = []
    for ax in range(len(v0)):
        rows, rhs = [], []

        def drow(seg, k, s):
            r = [Fraction(0)] * 32
            for j in range(k, 8):
                r[8 * seg + j] = Fraction(math.factorial(j), math.factorial(j - k)) * Fraction(s) ** (j - k) / h[seg] ** k
            return r

        for seg in range(4):
            rows += [drow(seg, 0, 0), drow(seg, 0, 1)]
            rhs += [Fraction(float(waypoints[seg][ax])), Fraction(float(waypoints[seg + 1][ax]))]
        for k, val in ((1, v0[ax]), (2, 0), (3, 0)):
            rows.append(drow(0, k, 0))
            rhs.append(Fraction(float(val)))
        for k, val in ((1, v1[ax]), (2, 0), (3, 0)):
            rows.append(drow(3, k, 1))
            rhs.append(Fraction(float(val)))
        for seg in range(3):
            for k in range(1, 7):
                a, b = drow(seg, k, 1), drow(seg + 1, k, 0)
                rows.append([x - y for x, y in zip(a, b, strict=True)])
                rhs.append(Fraction(0))
        m = [r + [q] for r, q in zip(rows, rhs, strict=True)]
        for c in range(32):
            p = next(i for i in range(c, 32) if m[i][c] != 0)
            m[c], m[p] = m[p], m[c]
            for i in range(32):
                if i != c and m[i][c] != 0:
                    f = m[i][c] / m[c][c]
                    m[i] = [x - f * y for x, y in zip(m[i], m[c], strict=True)]
        out.append([m[i][32] / m[i][i] for i in range(32)])
    return np.array([[[float(out[ax][8 * s + j]) for ax in range(len(v0))] for j in range(8)] for s in range(4)])
