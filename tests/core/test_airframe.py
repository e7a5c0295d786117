"""The X airframe of drake_ca.core.airframe: nose offset, yaw reference and the rotor mixer.

Expected values are worked out by hand from Drake's "+" layout (rotor 0 at +x, 1 at +y, 2 at
-x, 3 at -y): T = sum u, Mx = L (u1 - u3), My = L (u2 - u0), Mz = kM (u0 - u1 + u2 - u3).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from drake_ca.core.airframe import NOSE_YAW_OFFSET_RAD, RotorMixer, yaw_reference_for_heading
from drake_ca.core.config import NUM_ROTORS, VehicleConfig

VEHICLE = VehicleConfig()
L = 0.355
KM = 0.0245
U_MAX = 2.0 * 9.81  # 2 m g for the 1 kg vehicle
MIXER = RotorMixer.from_vehicle(VEHICLE)


def test_mixer_is_built_from_the_vehicle():
    assert (MIXER.arm_m, MIXER.yaw_moment_coefficient_m) == pytest.approx((L, KM), rel=1e-15)
    assert MIXER.max_rotor_thrust_n == pytest.approx(U_MAX, rel=1e-15)
    assert MIXER == RotorMixer.from_vehicle(VehicleConfig())
    assert MIXER != RotorMixer.from_vehicle(VehicleConfig(diameter_m=0.5))
    assert NUM_ROTORS == 4 and MIXER.matrix.shape == (4, 4)


def test_unmix_by_hand():
    # Thrust only: a quarter each. Mx = L: u1 - u3 = 1. My = -L: u2 - u0 = -1.
    # Mz = kM: (u0 + u2) - (u1 + u3) = 1.
    np.testing.assert_allclose(MIXER.unmix(10.0, [0.0, 0.0, 0.0]), [2.5, 2.5, 2.5, 2.5])
    np.testing.assert_allclose(MIXER.unmix(10.0, [L, 0.0, 0.0]), [2.5, 3.0, 2.5, 2.0])
    np.testing.assert_allclose(MIXER.unmix(10.0, [0.0, -L, 0.0]), [3.0, 2.5, 2.0, 2.5])
    np.testing.assert_allclose(MIXER.unmix(10.0, [0.0, 0.0, KM]), [2.75, 2.25, 2.75, 2.25])


def test_unmix_inverts_the_matrix_and_is_vectorised():
    rng = np.random.default_rng(1)
    thrust, moment = rng.uniform(0, 60, 50), rng.normal(size=(50, 3))
    u = MIXER.unmix(thrust, moment)
    assert u.shape == (50, 4)
    np.testing.assert_allclose(u @ MIXER.matrix.T, np.c_[thrust, moment], atol=1e-12)


def test_allocate_is_the_exact_inverse_inside_the_limits():
    u = MIXER.allocate(12.0, 0.3, -0.2, 0.01)
    np.testing.assert_allclose(u, MIXER.unmix(12.0, [0.3, -0.2, 0.01]), atol=1e-12)
    np.testing.assert_allclose(MIXER.mix(12.0, [0.3, -0.2, 0.01]), u, rtol=0, atol=0)


def test_allocate_gives_up_yaw_before_roll_pitch_and_collective():
    # T = 40 N and Mx = 2 N m: u = 10 + [0, 2.82, 0, -2.82] N. Mz = 1 N m asks each rotor for
    # +-10.2 N, more than rotor 3's 7.18 N: the yaw share is scaled to 7.18 / 10.2 (rotor 3 at
    # 0), so Mz = 0.704 N m, while the thrust and the roll moment are kept.
    u = np.array(MIXER.allocate(40.0, 2.0, 0.0, 1.0))
    t, mx, my, mz = MIXER.matrix @ u
    assert t == pytest.approx(40.0) and mx == pytest.approx(2.0) and my == pytest.approx(0.0)
    assert mz == pytest.approx((10.0 - 1.0 / L) / (1.0 / (4.0 * KM)), rel=1e-12)
    assert u.min() == pytest.approx(0.0, abs=1e-12) and u.max() <= U_MAX


def test_allocate_shifts_the_collective_to_fit_roll_pitch():
    # Mx = 6 N m needs u1 - u3 = 16.9 N: at T = 4 N (1 N per rotor) the collective rises.
    u = np.array(MIXER.allocate(4.0, 6.0, 0.0, 0.0))
    assert (MIXER.matrix @ u)[1] == pytest.approx(6.0)
    assert u.min() == pytest.approx(0.0, abs=1e-12) and u.sum() > 4.0


def test_allocate_scales_roll_pitch_beyond_the_rotors_to_span_u_max():
    u = np.array(MIXER.allocate(40.0, 10.0, 0.0, 0.0))
    assert u[1] - u[3] == pytest.approx(U_MAX)
    assert u.min() >= 0.0 and u.max() <= U_MAX + 1e-12


def test_allocate_survives_saturated_roll_pitch_without_yaw():
    """Roll/pitch moments beyond the rotors are scaled to span exactly u_max; rounding can then
    leave one rotor at -1e-16 with no yaw moment. The mixer must hand the Saturation a finite
    command, not divide by the zero yaw share (found by a flatness flyability sample)."""
    u = MIXER.allocate(16.179780624713008, 8.405293456391218, 27.420272609349862, 0.0)
    assert all(math.isfinite(x) for x in u)
    assert min(u) > -1e-12 and max(u) < U_MAX + 1e-12


def test_nose_offset_and_yaw_reference():
    assert NOSE_YAW_OFFSET_RAD == pytest.approx(math.radians(45.0))
    assert yaw_reference_for_heading(0.0) == pytest.approx(-math.pi / 4)
    assert yaw_reference_for_heading(math.pi) == pytest.approx(3 * math.pi / 4)
    assert yaw_reference_for_heading(-math.pi) == pytest.approx(3 * math.pi / 4)
    # the nose (body diagonal between rotors 0 and 1) lies along the heading
    heading = 2.0
    nose = yaw_reference_for_heading(heading) + NOSE_YAW_OFFSET_RAD
    assert math.cos(nose) == pytest.approx(math.cos(heading))
    assert math.sin(nose) == pytest.approx(math.sin(heading))
