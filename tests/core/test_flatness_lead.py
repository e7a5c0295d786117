"""The flatness law's lead for lagging rotors (drake_ca.core.flatness_lead).

Expected values from the physics, not from the module: a level UAV's thrust is m g plus the
vertical push it will need; a pitch acceleration theta'' = x'''' / g is what a snap x'''' asks of
a hovering UAV (x'' = g theta near hover).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from drake_ca.core.config import VehicleConfig
from drake_ca.core.flatness_law import FlatnessConstants, FlatnessGains, flatness_control_floats
from drake_ca.core.flatness_lead import FEEDFORWARD_SIZE, flatness_lead_floats

VEHICLE = VehicleConfig()
G = VEHICLE.gravity_m_s2
M = VEHICLE.mass_kg
IYY = float(VEHICLE.inertia_kg_m2[1, 1])


def _constants(yaw=0.0):
    return FlatnessConstants.create(vehicle=VEHICLE, gains=FlatnessGains(), yaw_reference_rad=yaw)


def _hover(yaw=0.0):
    state = [0.0] * 12
    state[2], state[5] = 10.0, yaw
    ref = [0.0] * 15
    ref[2] = 10.0
    return state, ref


def test_with_the_feedforward_of_now_it_is_the_law():
    rng = np.random.default_rng(3)
    c = _constants(0.3)
    for _ in range(200):
        s = (rng.normal(size=12) * 0.2).tolist()
        r = rng.normal(size=15).tolist()
        s[2] += 10.0
        r[2] += 10.0
        np.testing.assert_allclose(flatness_lead_floats(s, r, r[6:], c), flatness_control_floats(s, r, c),
                                   rtol=1e-12, atol=1e-12)


def test_a_coming_lateral_push_leads_neither_the_attitude_nor_the_thrust():
    """Hovering on the plan, which will accelerate 2 m/s^2 along x tau from now: the full preview
    tilts the UAV now (a pitch moment toward the tilted target); the lead holds it level at m g."""
    state, ref = _hover()
    ff = [2.0, 0.0, 0.0] + [0.0] * 6
    thrust, mx, my, mz = flatness_lead_floats(state, ref, ff, _constants())
    assert thrust == pytest.approx(M * G, rel=1e-12)  # f_ahead . z_b with z_b vertical
    assert (mx, my, mz) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    previewed = ref[:6] + ff
    assert abs(flatness_control_floats(state, previewed, _constants())[2]) > 1.0  # pitches now


def test_a_coming_climb_is_commanded_now():
    state, ref = _hover()
    ff = [0.0, 0.0, 3.0] + [0.0] * 6
    thrust, *moment = flatness_lead_floats(state, ref, ff, _constants())
    assert thrust == pytest.approx(M * (G + 3.0), rel=1e-12)
    assert moment == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)


@pytest.mark.parametrize("yaw", [0.0, 0.7])
def test_a_coming_snap_is_the_angular_acceleration_it_needs(yaw):
    """theta'' = snap / g about the axis across the snap (world x snap: pitch for yaw 0)."""
    state, ref = _hover(yaw)
    snap = 4.0
    ff = [0.0] * 6 + [snap, 0.0, 0.0]
    thrust, mx, my, mz = flatness_lead_floats(state, ref, ff, _constants(yaw))
    assert thrust == pytest.approx(M * G, rel=1e-12)
    # the world-y axis angular acceleration snap / g, in the body frame rotated by yaw
    wy = snap / G
    body = (math.sin(yaw) * wy, math.cos(yaw) * wy)  # R_z(yaw)^T (0, wy, 0)
    ixx = float(VEHICLE.inertia_kg_m2[0, 0])
    assert mx == pytest.approx(ixx * body[0], rel=1e-9, abs=1e-12)
    assert my == pytest.approx(IYY * body[1], rel=1e-9)
    assert mz == pytest.approx(0.0, abs=1e-12)


def test_non_finite_input_is_refused():
    state, ref = _hover()
    with pytest.raises(ValueError, match="feedforward"):
        flatness_lead_floats(state, ref, [math.nan] + [0.0] * (FEEDFORWARD_SIZE - 1), _constants())
