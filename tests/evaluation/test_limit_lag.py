"""The physical limit with rotor lag (issue 25, item 2): the collocation gets the rotor states.

The lagged vertical split's closed form (rotors ``1 - exp(-t / tau)`` of their step commands) is
checked against a dense time grid and against the Drake flight through the
``FirstOrderLowPassFilter``; one small lagged collocation solve (14 knots, one start) has 16
states, rotor thrusts in ``[0, u_max]`` that start at hover, and what Drake flies on its commands
is its state trajectory.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from drake_ca.core.config import EncounterConfig, VehicleConfig
from drake_ca.evaluation.limit import kinematic_bound
from drake_ca.evaluation.limit_program import solve_once
from drake_ca.evaluation.limit_vertical import (
    fly_vertical_split,
    lagged_step_offset,
    vertical_split_range,
)
from drake_ca.systems.plant import hover_thrust_n

TAU = 0.05
LAGGED = EncounterConfig(vehicle=VehicleConfig(motor_time_constant_s=TAU))


def test_lagged_step_offset_is_the_double_integral_of_the_lagged_step():
    s = np.linspace(0.0, 0.5, 500_001)
    acc = 1.0 - np.exp(-s / TAU)
    vel = np.concatenate([[0.0], np.cumsum(0.5 * (acc[1:] + acc[:-1]) * np.diff(s))])
    pos = np.concatenate([[0.0], np.cumsum(0.5 * (vel[1:] + vel[:-1]) * np.diff(s))])
    np.testing.assert_allclose(lagged_step_offset(s, TAU), pos, atol=1e-10)
    np.testing.assert_array_equal(lagged_step_offset(s, 0.0), 0.5 * s * s)
    assert lagged_step_offset(-1.0, TAU) == 0.0


def test_lag_needs_more_range_and_the_minimum_is_exact():
    r0, r = vertical_split_range(180.0), vertical_split_range(180.0, config=LAGGED)
    assert r0 == vertical_split_range(180.0, config=EncounterConfig(vehicle=VehicleConfig(motor_time_constant_s=0.0)))
    assert r > r0 + 1.0  # 11.67 m against 10.22 m: 72 ms of a 8 g push are lost to the lag
    w, a, t_r = 2.0 * LAGGED.speed_m_s, 8.0 * 9.81, LAGGED.reaction_time_s
    t = np.linspace(0.0, 1.0, 1_000_001)

    def min_sep(rr):
        return np.min(np.hypot(rr - w * (t_r + t), a * lagged_step_offset(t, TAU)))

    assert min_sep(r) == pytest.approx(1.52, abs=1e-5)
    assert min_sep(r - 0.01) < 1.52


@pytest.mark.parametrize("angle", [30.0, 180.0])
def test_lagged_split_flown_in_drake_is_the_closed_form(angle):
    r = vertical_split_range(angle, config=LAGGED, separation_m=1.521)
    flight = fly_vertical_split(angle, r, config=LAGGED)
    assert flight.simulation_deviation_m < 1e-8  # Drake's filter is the closed form
    assert flight.min_separation_verified_m == pytest.approx(1.521, abs=1e-6)
    assert flight.separation_growing_at_end and flight.max_tilt_deg < 1e-9


@pytest.mark.slow  # a collocation solve: about 4 s
def test_lagged_collocation_has_rotor_states_within_the_limits():
    u_max, hover = LAGGED.vehicle.max_rotor_thrust_n, hover_thrust_n(LAGGED.vehicle)
    start = solve_once(math.pi, LAGGED, family="perpendicular", side=1.0, mirror=False, num_knots=14,
                       knot_margin_m=0.005, max_pitch_rad=1.45, solver_name="snopt", horizon_s=0.5,
                       r_guess=2.5 * kinematic_bound(180.0, config=LAGGED), sub_points=(0.5,))
    assert start.result.is_success()
    assert start.r_m > vertical_split_range(180.0) - 1.0  # the lag costs range: no-lag limit ~10.1 m
    t_s, xa, xb, d_min = start.fly(LAGGED, 0.5)
    assert d_min > 1.51
    for dc, flown in zip(start.dcs, (xa, xb), strict=True):
        x = dc.GetStateSamples(start.result)
        u = dc.GetInputSamples(start.result)
        assert x.shape == (16, 14) and flown.shape[0] == 16
        np.testing.assert_allclose(x[12:, 0], hover, rtol=1e-9)
        assert np.all(x[12:] >= -1e-6) and np.all(x[12:] <= u_max * (1 + 1e-6))
        assert np.all(u >= -1e-6) and np.all(u <= u_max * (1 + 1e-6))
        assert np.ptp(x[12:]) > 0.1 * u_max  # the rotors do move
        traj = dc.ReconstructStateTrajectory(start.result)
        ref = np.hstack([traj.value(t) for t in t_s[::100]])
        assert np.max(np.abs(flown[12:, ::100] - ref[12:])) < 0.02 * u_max  # Drake's lag flies it
        # open loop on 14 knots: the flight drifts off the collocation late (6 cm measured)
        assert np.max(np.linalg.norm(flown[0:3, ::100] - ref[0:3], axis=0)) < 0.1
