"""Minimum-snap trajectories: the batched numpy fast path (pure numpy, no Drake).

Each trajectory has 4 segments of one 7th-order polynomial per axis, through 5 waypoints,
with given velocity and zero acceleration and jerk at both ends. Every polynomial is written
in *normalised* time ``s = (t - t_i) / h_i`` in [0, 1]: coefficient arrays have shape
``(..., 4 segments, 8 powers[, axes])`` in ascending powers of ``s``.

The QP (:func:`drake_ca.systems.min_snap.min_snap_program`, stated in Drake) minimises the integrated squared snap subject to the
waypoints, the end conditions and continuity of derivatives 1-3 at the interior knots. Its
optimum is the unique 7th-order spline that is continuous up to the 6th derivative, which
is what the fast path (:func:`min_snap_coefficients`) computes directly: with values and
derivatives 1-3 at every knot as the unknowns (Hermite form), continuity of derivatives 4-6
at the 3 interior knots gives a 9 x 9 linear system per axis, solved batched. Unknowns and
equations are scaled by the local segment length so that 0.1 s segments next to 10 s
segments stay well conditioned.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from drake_ca.core.portable import det3, ipow, matmul, powers, solve_spd

N_SEG = 4
"""Segments per trajectory."""
N_COEF = 8
"""Coefficients per 7th-order polynomial."""
_SNAP = 4


def _fraction_solve(a, b):
    """Exact Gauss-Jordan solve of a (n, n) system with (n, m) right-hand side (Fractions)."""
    n = len(a)
    aug = [list(a[r]) + list(b[r]) for r in range(n)]
    for col in range(n):
        piv = next(r for r in range(col, n) if aug[r][col] != 0)
        aug[col], aug[piv] = aug[piv], aug[col]
        pv = aug[col][col]
        aug[col] = [x / pv for x in aug[col]]
        for r in range(n):
            if r != col and aug[r][col] != 0:
                f = aug[r][col]
                aug[r] = [x - f * y for x, y in zip(aug[r], aug[col], strict=True)]
    return [row[n:] for row in aug]


def _hermite_matrix() -> np.ndarray:
    """M with c = M @ [p(0), p'(0), p''(0), p'''(0), p(1), p'(1), p''(1), p'''(1)] (in s).

    Inverted in exact rational arithmetic: its entries are integers and rationals, and a
    floating-point inverse would add 1e-13 errors that the 9 x 9 system amplifies.
    """
    rows = []
    for s in (0, 1):
        for k in range(4):
            rows.append(
                [
                    Fraction(math.factorial(j), math.factorial(j - k)) * s ** (j - k)
                    if j >= k
                    else Fraction(0)
                    for j in range(N_COEF)
                ]
            )
    identity = [[Fraction(int(i == r)) for i in range(N_COEF)] for r in range(N_COEF)]
    return np.array([[float(x) for x in row] for row in _fraction_solve(rows, identity)])


HERMITE = _hermite_matrix()


def _deriv_row(k: int, s: float) -> np.ndarray:
    """Row vector giving d^k/ds^k of the polynomial at s from its coefficients."""
    return np.array(
        [
            math.factorial(j) / math.factorial(j - k) * s ** (j - k) if j >= k else 0.0
            for j in range(N_COEF)
        ]
    )


def _segment_durations(breaks: np.ndarray) -> np.ndarray:
    breaks = np.asarray(breaks, dtype=float)
    if breaks.shape[-1] != N_SEG + 1:
        raise ValueError(f"breaks must have {N_SEG + 1} entries per trajectory, got {breaks.shape}")
    h = np.diff(breaks, axis=-1)
    if not np.all(np.isfinite(h)) or np.any(h <= 0):
        raise ValueError(f"breaks must be finite and strictly increasing, got {breaks}")
    return h


_K_HERMITE = None


def _snap_hessian(h: np.ndarray) -> np.ndarray:
    """Batched (..., 20, 20) Hessian of the snap cost on the knot data (5 knots x p, v, a, j).

    Segment ``i`` contributes ``h_i^-7 S_i K S_i`` on its two knots, with ``K = H^T Q0 H`` in
    normalised time and ``S_i = diag(h_i^0..3, h_i^0..3)``.
    """
    global _K_HERMITE
    if _K_HERMITE is None:
        _K_HERMITE = matmul(matmul(HERMITE.T, snap_cost_matrix()), HERMITE)
    batch = h.shape[:-1]
    hess = np.zeros(batch + ((N_SEG + 1) * 4, (N_SEG + 1) * 4))
    for seg in range(N_SEG):
        hs = h[..., seg, None]
        s = np.concatenate([powers(hs[..., 0], 4)] * 2, axis=-1)  # (..., 8): h^0..3 twice
        block = ipow(hs[..., None], -(2 * _SNAP - 1)) * s[..., :, None] * s[..., None, :] * _K_HERMITE
        hess[..., 4 * seg : 4 * seg + 8, 4 * seg : 4 * seg + 8] += block
    return hess


_FREE = np.array([4 * k + o for k in range(1, N_SEG) for o in (1, 2, 3)])
_KNOWN = np.setdiff1d(np.arange((N_SEG + 1) * 4), _FREE)


def min_snap_coefficients(breaks, waypoints, start_velocity, end_velocity) -> np.ndarray:
    """Batched fast path: the reduced KKT solve of the min-snap QP, in numpy.

    The unknowns are velocity, acceleration and jerk at the 3 interior knots (9 per axis);
    everything else is fixed by the waypoints and end conditions. The optimality condition
    ``H_ff x_f = -H_fk x_k`` is solved after Jacobi scaling (see :func:`min_snap_program`).

    Args:
        breaks: ``(..., 5)`` knot times in seconds, strictly increasing.
        waypoints: ``(..., 5, d)`` positions at the knots in metres.
        start_velocity: ``(..., d)`` velocity at the first knot (m/s).
        end_velocity: ``(..., d)`` velocity at the last knot (m/s).

    Returns:
        ``(..., 4, 8, d)`` coefficients in normalised time per segment.
    """
    h = _segment_durations(breaks)
    t = np.asarray(breaks, dtype=float)
    v0 = np.asarray(start_velocity, dtype=float)
    # Solve for the residual from the straight line through the start state: the line has no
    # snap, so it is part of the optimum exactly, and the residual is far smaller than the
    # absolute positions (hundreds of metres), which keeps 1e-9 m accuracy.
    line = np.asarray(waypoints, dtype=float)[..., :1, :] + v0[..., None, :] * (t - t[..., :1])[..., :, None]
    wp = np.asarray(waypoints, dtype=float) - line
    batch = h.shape[:-1]
    dim = wp.shape[-1]
    data = np.zeros(batch + (N_SEG + 1, 4, dim))
    data[..., :, 0, :] = wp
    data[..., -1, 1, :] = np.asarray(end_velocity, dtype=float) - v0
    data = data.reshape(batch + ((N_SEG + 1) * 4, dim))
    hess = _snap_hessian(h)
    diag = np.diagonal(hess, axis1=-2, axis2=-1)
    scale = np.sqrt(diag)
    hess_y = hess / (scale[..., :, None] * scale[..., None, :])
    y_known = data[..., _KNOWN, :] * scale[..., _KNOWN, None]
    rhs = -matmul(hess_y[..., _FREE[:, None], _KNOWN[None, :]], y_known)
    y_free = solve_spd(hess_y[..., _FREE[:, None], _FREE[None, :]], rhs)
    data[..., _FREE, :] = y_free / scale[..., _FREE, None]
    coeffs = _coefficients_from_knots(h, data.reshape(batch + (N_SEG + 1, 4, dim)))
    coeffs[..., 0, :] += line[..., :-1, :]
    coeffs[..., 1, :] += v0[..., None, :] * h[..., :, None]
    return coeffs


def _coefficients_from_knots(h: np.ndarray, data: np.ndarray) -> np.ndarray:
    """Normalised coefficients (..., 4, 8, d) from knot data (..., 5, 4, d) in physical units."""
    coeffs = np.empty(h.shape[:-1] + (N_SEG, N_COEF, data.shape[-1]))
    for seg in range(N_SEG):
        scale_h = powers(h[..., seg], 4)[..., :, None]
        local = np.concatenate([data[..., seg, :, :] * scale_h, data[..., seg + 1, :, :] * scale_h], axis=-2)
        coeffs[..., seg, :, :] = np.einsum("cm,...md->...cd", HERMITE, local)
    return coeffs


def _bump_constants():
    """Exact constants of the bump in tau units (segments rho, 1, 1, 1).

    Only segment 1 depends on rho = h_1 / tau, and it touches only knot 1's unknowns, so the
    rho-independent part is reduced exactly (Schur complement onto knot 1) once, here.
    """
    q0 = [[Fraction(0)] * N_COEF for _ in range(N_COEF)]
    for a in range(_SNAP, N_COEF):
        for b in range(_SNAP, N_COEF):
            fa = Fraction(math.factorial(a), math.factorial(a - _SNAP))
            fb = Fraction(math.factorial(b), math.factorial(b - _SNAP))
            q0[a][b] = fa * fb / (a + b - 2 * _SNAP + 1)
    herm = [[Fraction(x).limit_denominator(10**6) for x in row] for row in HERMITE]
    k = [
        [sum(herm[i][a] * q0[i][j] * herm[j][b] for i in range(N_COEF) for j in range(N_COEF)) for b in range(8)]
        for a in range(8)
    ]
    n = (N_SEG + 1) * 4
    hess = [[Fraction(0)] * n for _ in range(n)]
    for seg in range(1, N_SEG):  # unit-length segments
        for a in range(8):
            for b in range(8):
                hess[4 * seg + a][4 * seg + b] += k[a][b]
    free = [int(i) for i in _FREE]
    value2 = 8  # knot 2's position: the bump's only non-zero datum (1)
    a_ff = [[hess[i][j] for j in free] for i in free]
    rhs = [[-hess[i][value2]] for i in free]
    # Reduce onto knot 1 (first 3 unknowns): x2 = A22^-1 (b2 - A21 x1).
    a22 = [row[3:] for row in a_ff[3:]]
    a21 = [row[:3] for row in a_ff[3:]]
    sol = _fraction_solve(a22, [r + list(c) for r, c in zip(rhs[3:], a21, strict=True)])
    p = [row[0] for row in sol]  # A22^-1 b2
    m = [row[1:] for row in sol]  # A22^-1 A21
    c = [[a_ff[i][j] - sum(a_ff[i][3 + q] * m[q][j] for q in range(6)) for j in range(3)] for i in range(3)]
    g = [rhs[i][0] - sum(a_ff[i][3 + q] * p[q] for q in range(6)) for i in range(3)]
    k11 = [[k[4 + a][4 + b] for b in range(1, 4)] for a in range(1, 4)]
    f = lambda x: np.array(x, dtype=float)  # noqa: E731
    return f(c), f(g), f(p), f(m), f(k11)


_BUMP_C, _BUMP_G, _BUMP_P, _BUMP_M, _BUMP_K11 = _bump_constants()


def bump_from_ratio(rho) -> np.ndarray:
    """Fast exact bump for segments (rho, 1, 1, 1) x tau: normalised coefficients (..., 4, 8).

    Segment 1 adds ``rho^-7 S K11 S`` (``S = diag(rho, rho^2, rho^3)``) to the reduced 3 x 3
    system of knot 1; it is Jacobi-scaled and solved by Cramer's rule, batched.
    """
    rho = np.asarray(rho, dtype=float)
    s = powers(rho, 4)[..., 1:]
    a = _BUMP_C + ipow(rho[..., None, None], -7) * s[..., :, None] * s[..., None, :] * _BUMP_K11
    d = np.sqrt(np.diagonal(a, axis1=-2, axis2=-1))
    a = a / (d[..., :, None] * d[..., None, :])
    g = _BUMP_G / d
    det = det3(a)
    x1 = np.empty(rho.shape + (3,))
    for col in range(3):
        ac = a.copy()
        ac[..., :, col] = g
        x1[..., col] = det3(ac) / det
    x1 = x1 / d
    x2 = _BUMP_P - np.einsum("qj,...j->...q", _BUMP_M, x1)
    data = np.zeros(rho.shape + (N_SEG + 1, 4))
    data[..., 2, 0] = 1.0
    data[..., 1, 1:] = x1
    data[..., 2:4, 1:] = x2.reshape(rho.shape + (2, 3))
    h = np.ones(rho.shape + (N_SEG,))
    h[..., 0] = rho
    return _coefficients_from_knots(h, data[..., None])[..., 0]


def bump_coefficients(breaks) -> np.ndarray:
    """The scalar "bump": min-snap spline through (0, 0, 1, 0, 0) at rest at both ends.

    Every maneuver plan is its original straight line plus an offset vector times this
    curve (the spline is linear in its data and reproduces straight flight exactly).

    Args:
        breaks: ``(..., 5)`` knot times.

    Returns:
        ``(..., 4, 8)`` normalised-time coefficients.
    """
    breaks = np.asarray(breaks, dtype=float)
    wp = np.zeros(breaks.shape + (1,))
    wp[..., 2, 0] = 1.0
    zero = np.zeros(breaks.shape[:-1] + (1,))
    return min_snap_coefficients(breaks, wp, zero, zero)[..., 0]


def snap_cost_matrix() -> np.ndarray:
    """Q0 with integral_0^1 (d^4 p / ds^4)^2 ds = c^T Q0 c for normalised coefficients c."""
    q = np.zeros((N_COEF, N_COEF))
    for a in range(_SNAP, N_COEF):
        for b in range(_SNAP, N_COEF):
            fa = math.factorial(a) / math.factorial(a - _SNAP)
            fb = math.factorial(b) / math.factorial(b - _SNAP)
            q[a, b] = fa * fb / (a + b - 2 * _SNAP + 1)
    return q


def evaluate(breaks, coeffs, t, derivative: int = 0) -> np.ndarray:
    """Evaluate one normalised-coefficient trajectory (4, 8, d) at times ``t`` (clamped)."""
    breaks = np.asarray(breaks, dtype=float)
    h = _segment_durations(breaks)
    t = np.atleast_1d(np.asarray(t, dtype=float))
    seg = np.clip(np.searchsorted(breaks, t, side="right") - 1, 0, N_SEG - 1)
    s = np.clip((t - breaks[seg]) / h[seg], 0.0, 1.0)
    rows = np.stack([_deriv_row(derivative, si) for si in s])  # (T, 8)
    return np.einsum("tc,tcd->td", rows, coeffs[seg]) / ipow(h[seg][:, None], derivative)
