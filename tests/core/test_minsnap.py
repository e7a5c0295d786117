"""Min-snap: QP in MathematicalProgram vs the batched fast path vs exact rationals."""

import numpy as np
import pytest

from drake_ca.core import minsnap as ms
from drake_ca.core.maneuvers import single_uav_maneuver
from drake_ca.systems import min_snap as dms
from tests.core.exact_spline import exact_min_snap

TAUS = [0.05, 0.3, 1.0, 3.0, 9.9]
V = 16.67


def dc_waypoints(tau, phi_deg=30.0):
    breaks = np.array([0.0, 0.1, 0.1 + tau, 0.1 + 2 * tau, 0.1 + 3 * tau])
    wp = np.stack([V * breaks, np.zeros(5)], axis=-1)
    wp[2, 1] += tau * V * np.tan(np.radians(phi_deg))
    return breaks, wp, np.array([V, 0.0])


@pytest.mark.parametrize("tau", TAUS)
def test_fast_path_and_program_agree_to_1e9(tau):
    breaks, wp, v = dc_waypoints(tau)
    fast = ms.min_snap_coefficients(breaks, wp, v, v)
    qp = dms.solve_min_snap_program(breaks, wp, v, v)
    t = np.linspace(breaks[0], breaks[-1], 4001)
    np.testing.assert_allclose(ms.evaluate(breaks, fast, t), ms.evaluate(breaks, qp, t), rtol=0, atol=1e-9)


@pytest.mark.parametrize("tau", TAUS)
def test_bump_path_agrees_with_program_and_exact(tau):
    breaks, coeffs = single_uav_maneuver(speed_m_s=V, strategy=1, magnitude=30.0, tau_s=tau, role=0, reaction_time_s=0.1)
    wp = ms.evaluate(breaks, coeffs, breaks)
    qp = dms.solve_min_snap_program(breaks, wp, [V, 0.0], [V, 0.0])
    exact = exact_min_snap(breaks, wp, [V, 0.0], [V, 0.0])
    t = np.linspace(breaks[0], breaks[-1], 4001)
    ref = ms.evaluate(breaks, exact, t)
    np.testing.assert_allclose(ms.evaluate(breaks, coeffs, t), ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ms.evaluate(breaks, qp, t), ref, rtol=0, atol=1e-9)


@pytest.mark.parametrize("tau", TAUS)
def test_waypoints_and_end_conditions_met(tau):
    breaks, wp, v = dc_waypoints(tau)
    for coeffs in (ms.min_snap_coefficients(breaks, wp, v, v), dms.solve_min_snap_program(breaks, wp, v, v)):
        np.testing.assert_allclose(ms.evaluate(breaks, coeffs, breaks), wp, rtol=0, atol=1e-9)
        for t in (breaks[0], breaks[-1]):
            np.testing.assert_allclose(ms.evaluate(breaks, coeffs, [t], 1)[0], v, atol=1e-9)
            for k in (2, 3):
                np.testing.assert_allclose(ms.evaluate(breaks, coeffs, [t], k)[0], 0.0, atol=1e-6)


@pytest.mark.parametrize("tau", TAUS)
def test_derivatives_1_to_6_continuous_at_knots(tau):
    breaks, wp, v = dc_waypoints(tau)
    coeffs = ms.min_snap_coefficients(breaks, wp, v, v)
    h = np.diff(breaks)
    for k in range(1, 7):
        for j in range(3):
            left = ms._deriv_row(k, 1.0) @ coeffs[j] / h[j] ** k
            right = ms._deriv_row(k, 0.0) @ coeffs[j + 1] / h[j + 1] ** k
            scale = max(1.0, np.abs(left).max(), np.abs(right).max())
            # Relative to the derivative's size; the 6th derivative of a 0.1 s segment is ~1e9.
            np.testing.assert_allclose(left, right, rtol=0, atol=1e-6 * scale)


def test_straight_flight_reproduced_exactly():
    breaks = np.array([0.0, 0.1, 2.1, 4.1, 6.1])
    wp = np.stack([V * breaks, 3.0 + 0 * breaks], axis=-1)
    coeffs = ms.min_snap_coefficients(breaks, wp, [V, 0.0], [V, 0.0])
    t = np.linspace(0, 6.1, 500)
    np.testing.assert_allclose(ms.evaluate(breaks, coeffs, t), np.stack([V * t, 3.0 + 0 * t], -1), atol=1e-10)


def test_piecewise_polynomial_matches_coefficients():
    breaks, wp, v = dc_waypoints(2.0)
    coeffs = ms.min_snap_coefficients(breaks, wp, v, v)
    traj = dms.to_piecewise_polynomial(breaks, coeffs)
    for t in np.linspace(0, breaks[-1], 37):
        np.testing.assert_allclose(traj.value(t).ravel(), ms.evaluate(breaks, coeffs, [t])[0], atol=1e-9)
        np.testing.assert_allclose(traj.EvalDerivative(t, 2).ravel(), ms.evaluate(breaks, coeffs, [t], 2)[0], atol=1e-6)
    traj2 = dms.min_snap_trajectory(breaks, wp, v, v)
    np.testing.assert_allclose(traj2.value(1.3), traj.value(1.3), atol=1e-9)


def test_bad_breaks_rejected():
    with pytest.raises(ValueError, match="strictly increasing"):
        ms.min_snap_coefficients([0, 1, 1, 2, 3], np.zeros((5, 2)), [0, 0], [0, 0])
    with pytest.raises(ValueError, match="5 entries"):
        ms.bump_coefficients([0, 1, 2])
