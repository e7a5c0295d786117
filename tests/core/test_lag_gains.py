"""Tracking gains for lagging rotors (drake_ca.core.gains, ``TrackingGains.for_rotor_lag``).

The expected values do not come from the module's formulas: stability is read from the
eigenvalues of the loops' state-space matrices, built from the physics (a double integrator
behind a first-order lag, and the lateral cascade near hover), not from Routh-Hurwitz.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from drake_ca.core.flatness_law import FlatnessConstants, FlatnessGains
from drake_ca.core.gains import LAG_MARGIN, TrackingGains, lag_margin, lag_scale
from drake_ca.core.vehicles import PRESETS

G = 9.81
LAGGED_TAUS = sorted({p.motor_time_constant_s for p in PRESETS.values()} - {0.0})


def _loop_matrix(kp, kd, tau):
    """[e, e', u] with e'' = u and tau u' + u = -kp e - kd e'."""
    return np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-kp / tau, -kd / tau, -1.0 / tau]])


def _lateral_matrix(g: TrackingGains, tau):
    """Near hover, one horizontal axis: x'' = g theta, theta'' = u,
    tau u' + u = -ka (theta - theta_d) - kb theta', theta_d = -(kp x + kd x') / g."""
    ka, kb = g.attitude_kp_1_s2, g.attitude_kd_1_s
    kp, kd = g.position_kp_1_s2, g.position_kd_1_s
    a = np.zeros((5, 5))  # x, x', theta, theta', u
    a[0, 1] = 1.0
    a[1, 2] = G
    a[2, 3] = 1.0
    a[3, 4] = 1.0
    a[4] = np.array([-ka * kp / G, -ka * kd / G, -ka, -kb, -1.0]) / tau
    return a


def _max_real(a):
    return float(np.max(np.linalg.eigvals(a).real))


def _damping(a):
    ev = np.linalg.eigvals(a)
    return float(np.min(-ev.real / np.abs(ev)))


def test_instant_rotors_keep_the_gains_themselves():
    for gains in (FlatnessGains(), TrackingGains(), FlatnessGains(euler_yaw_feedforward=True)):
        assert gains.for_rotor_lag(0.0) is gains
    # the altitude loop defaults to the position gains, and the law's constants are the same
    c = FlatnessConstants.create(vehicle=PRESETS["paper"].vehicle_config(), gains=FlatnessGains(),
                                 yaw_reference_rad=0.3)
    assert c.fast_t[-2:] == (25.0, 10.0)
    assert FlatnessGains().vertical_gains == (25.0, 10.0)


def test_the_default_attitude_loop_is_unstable_above_kd_over_kp():
    """The defect: 900 1/s^2 and 60 1/s lose stability at tau = 60 / 900 s (the Crazyflie's 72 ms)."""
    g = FlatnessGains()
    bound = g.attitude_kd_1_s / g.attitude_kp_1_s2
    assert _max_real(_loop_matrix(900.0, 60.0, 0.99 * bound)) < 0.0
    assert _max_real(_loop_matrix(900.0, 60.0, 1.01 * bound)) > 0.0
    assert _max_real(_loop_matrix(900.0, 60.0, PRESETS["crazyflie"].motor_time_constant_s)) > 0.0
    assert lag_margin(900.0, 60.0, 0.072) == pytest.approx(60.0 / (0.072 * 900.0))


@pytest.mark.parametrize("tau", LAGGED_TAUS)
def test_every_lagged_loop_is_stable_up_to_three_times_its_tau(tau):
    base = FlatnessGains()
    g = base.for_rotor_lag(tau)
    loops = {"attitude": (g.attitude_kp_1_s2, g.attitude_kd_1_s),
             "yaw": (g.yaw_kp_1_s2, g.yaw_kd_1_s), "vertical": g.vertical_gains}
    for name, (kp, kd) in loops.items():
        assert _max_real(_loop_matrix(kp, kd, tau)) < 0.0, name
        # stable for every lag below 3 tau: the eigenvalues cross at 3 tau or later
        assert _max_real(_loop_matrix(kp, kd, 0.999 * LAG_MARGIN * tau)) < 0.0, name
    kp, kd = loops["attitude"]
    # the attitude loop had to be slowed for every preset (kd / kp = 66.7 ms < 3 x 30 ms):
    # its crossing is at 3 tau exactly
    assert _max_real(_loop_matrix(kp, kd, 1.001 * LAG_MARGIN * tau)) > 0.0
    # the damping ratio of the scaled loop is kept: kd / (2 sqrt(kp)) = 1
    assert kd / (2.0 * math.sqrt(kp)) == pytest.approx(1.0, rel=1e-12)
    # the vertical loop (kd / kp = 0.4 s > 3 x 72 ms) is unchanged
    assert g.vertical_gains == (base.position_kp_1_s2, base.position_kd_1_s)


def test_scaled_loop_has_the_stated_poles_for_every_vehicle():
    """With x = s tau the scaled loop's poles are the same for every tau (docstring: -0.407 and
    -0.296 +- 1.002 j, damping 0.284)."""
    for tau in LAGGED_TAUS:
        g = FlatnessGains().for_rotor_lag(tau)
        ev = np.sort_complex(np.linalg.eigvals(_loop_matrix(g.attitude_kp_1_s2, g.attitude_kd_1_s, tau)) * tau)
        np.testing.assert_allclose(ev, [-0.407 + 0j, -0.296 - 1.002j, -0.296 + 1.002j], atol=1e-3)
        assert _damping(_loop_matrix(g.attitude_kp_1_s2, g.attitude_kd_1_s, tau)) == pytest.approx(0.284, abs=1e-3)


@pytest.mark.parametrize("tau", LAGGED_TAUS)
def test_the_lateral_cascade_is_stable_with_the_position_loop_scaled(tau):
    base = FlatnessGains()
    g = base.for_rotor_lag(tau)
    # the attitude-to-position bandwidth ratio of the defaults (30 / 5) is kept
    assert math.sqrt(g.attitude_kp_1_s2 / g.position_kp_1_s2) == pytest.approx(6.0, rel=1e-12)
    lateral = _lateral_matrix(g, tau)
    assert _max_real(lateral) < 0.0
    assert _damping(lateral) == pytest.approx(0.31, abs=0.005)
    assert _max_real(_lateral_matrix(g, 2.5 * tau)) < 0.0 < _max_real(_lateral_matrix(g, 2.6 * tau))
    # the attitude loop alone scaled, the position loop left at 5 rad/s: for the Crazyflie
    # (attitude at 9.3 rad/s) the cascade is unstable, at 50 ms (13.3 rad/s) damped at 0.14 only
    unscaled = _lateral_matrix(FlatnessGains(attitude_kp_1_s2=g.attitude_kp_1_s2,
                                             attitude_kd_1_s=g.attitude_kd_1_s), tau)
    if tau == PRESETS["crazyflie"].motor_time_constant_s:
        assert _max_real(unscaled) > 0.0
    if tau == PRESETS["px4_sih_quadx"].motor_time_constant_s:
        assert _damping(unscaled) < 0.15


def test_lag_scale_and_validation():
    assert lag_scale(900.0, 60.0, 0.01) == 1.0  # margin 6.7 already
    assert lag_scale(900.0, 60.0, 0.072) == pytest.approx(60.0 / (900.0 * 0.072 * 3.0))
    assert lag_margin(1.0, 1.0, 0.0) == math.inf
    for bad in (-0.01, 1.5, math.nan):
        with pytest.raises(ValueError, match="tau_s"):
            FlatnessGains().for_rotor_lag(bad)
    with pytest.raises(ValueError, match="margin"):
        FlatnessGains().for_rotor_lag(0.05, margin=1.0)
    with pytest.raises(ValueError, match="vertical_kd_1_s"):
        FlatnessGains(vertical_kd_1_s=0.0)
    scaled = FlatnessGains(max_rate_rad_s=4.0).for_rotor_lag(0.05)
    assert isinstance(scaled, FlatnessGains) and scaled.max_rate_rad_s == 4.0
