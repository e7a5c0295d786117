"""Minimum snap stated in Drake: the ``MathematicalProgram`` QP and ``PiecewisePolynomial``s.

The batched numpy path that training uses is :mod:`drake_ca.core.minsnap`; this module
states the same QP in ``MathematicalProgram`` (the reference the fast path is tested
against) and turns normalised coefficients into Drake trajectories for the systems.
"""

from __future__ import annotations

import numpy as np
from pydrake.polynomial import Polynomial
from pydrake.solvers import MathematicalProgram, Solve
from pydrake.trajectories import PiecewisePolynomial

from drake_ca.core.minsnap import HERMITE, N_COEF, N_SEG, _segment_durations, _snap_hessian
from drake_ca.core.portable import matmul, powers


def _hermite_maps(h: np.ndarray) -> list[np.ndarray]:
    """Per segment, the (8, 20) map from all knot data (5 knots x [p, v, a, j]) to coeffs."""
    maps = []
    for seg in range(N_SEG):
        e = np.zeros((N_COEF, (N_SEG + 1) * 4))
        scale = powers(h[seg], 4)
        e[:, 4 * seg : 4 * seg + 4] = HERMITE[:, :4] * scale
        e[:, 4 * seg + 4 : 4 * seg + 8] = HERMITE[:, 4:] * scale
        maps.append(e)
    return maps


def min_snap_program(breaks, waypoints, start_velocity, end_velocity):
    """State the min-snap QP for one trajectory as a Drake ``MathematicalProgram``.

    Each segment is written in Hermite form on its end-knot data (position, velocity,
    acceleration, jerk), so continuity of derivatives 0-3 at the interior knots holds by
    construction; the waypoints, the end velocities and zero end acceleration and jerk are
    linear equality constraints, and the cost is the integrated squared snap in physical time.
    A 0.1 s segment next to 10 s segments weighs 1e14 times more, so the decision variables
    are the knot data Jacobi-scaled by the square root of the cost Hessian's diagonal: the
    same QP, well conditioned (unscaled, ``EqConstrainedQP`` loses metres at tau = 10 s).

    Returns:
        ``(prog, y, scale, maps)``: the program, the (20, d) scaled knot-data variables, the
        (20,) scale (physical data = y / scale) and the per-segment (8, 20) coefficient maps.
    """
    h = _segment_durations(breaks)
    wp = np.asarray(waypoints, dtype=float)
    v0 = np.asarray(start_velocity, dtype=float)
    v1 = np.asarray(end_velocity, dtype=float)
    dim = wp.shape[-1]
    maps = _hermite_maps(h)
    hess = _snap_hessian(h)
    diag = np.diag(hess)
    scale = np.sqrt(np.where(diag > 0, diag, 1.0))
    hess_y = hess / np.outer(scale, scale)
    prog = MathematicalProgram()
    y = prog.NewContinuousVariables((N_SEG + 1) * 4, dim, "y")
    for ax in range(dim):
        prog.AddQuadraticCost(2.0 * hess_y, np.zeros(len(scale)), y[:, ax], is_convex=True)
        known = {4 * k: wp[k, ax] for k in range(N_SEG + 1)}
        known.update({1: v0[ax], 2: 0.0, 3: 0.0, 4 * N_SEG + 1: v1[ax]})
        known.update({4 * N_SEG + 2: 0.0, 4 * N_SEG + 3: 0.0})
        idx = sorted(known)
        sel = np.zeros((len(idx), len(scale)))
        sel[np.arange(len(idx)), idx] = 1.0
        values = np.array([known[i] * scale[i] for i in idx])
        prog.AddLinearEqualityConstraint(sel, values, y[:, ax])
    return prog, y, scale, maps


def solve_min_snap_program(breaks, waypoints, start_velocity, end_velocity) -> np.ndarray:
    """Solve :func:`min_snap_program` with Drake's default solver; return (4, 8, d) coeffs."""
    prog, y, scale, maps = min_snap_program(breaks, waypoints, start_velocity, end_velocity)
    result = Solve(prog)
    if not result.is_success():
        raise RuntimeError(f"min-snap QP failed: {result.get_solution_result()}")
    data = np.asarray(result.GetSolution(y), dtype=float).reshape(y.shape) / scale[:, None]
    return np.stack([matmul(m, data) for m in maps])


def to_piecewise_polynomial(breaks, coeffs):
    """Drake ``PiecewisePolynomial`` from normalised coefficients (4, 8, d) and 5 breaks."""
    breaks = np.asarray(breaks, dtype=float)
    h = _segment_durations(breaks)
    coeffs = np.asarray(coeffs, dtype=float)
    dim = coeffs.shape[-1]
    segments = []
    for seg in range(N_SEG):
        # Drake wants ascending powers of (t - break): c_j / h^j.
        raw = coeffs[seg] / powers(h[seg], N_COEF)[:, None]
        segments.append(np.array([[Polynomial(raw[:, ax])] for ax in range(dim)], dtype=object))
    return PiecewisePolynomial(segments, list(breaks))


def min_snap_trajectory(breaks_s, waypoints_m, start_velocity_m_s, end_velocity_m_s):
    """The min-snap trajectory stated in ``MathematicalProgram``, as a ``PiecewisePolynomial``."""
    coeffs = solve_min_snap_program(breaks_s, waypoints_m, start_velocity_m_s, end_velocity_m_s)
    return to_piecewise_polynomial(breaks_s, coeffs)
