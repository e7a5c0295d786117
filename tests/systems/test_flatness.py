"""The flat inverse (drake_ca.core.flat_inverse), the FlatnessController and its wiring."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from drake_ca.core.airframe import RotorMixer
from drake_ca.core.config import VehicleConfig
from drake_ca.core.flat_inverse import flat_state, plan_is_feasible, plan_rotor_thrusts
from drake_ca.core.flatness_law import FlatnessGains
from drake_ca.core.minsnap import min_snap_coefficients
from drake_ca.core.rotations import body_rate_from_rpy_rate, rotation_from_rpy
from drake_ca.sim.tracking import dc_test_maneuver, simulate_tracking, straight_trajectory
from drake_ca.systems.controller import ControllerGains, PdController
from drake_ca.systems.flatness_controller import FlatnessController
from drake_ca.systems.plant import MakeQuadrotorPlant, yaw_reference_for_heading
from drake_ca.systems.trajectory import Plan, PlanTrajectorySource
from drake_ca.systems.uav import AddUavToBuilder, MakeUavDiagram

VEHICLE = VehicleConfig()
SPEED = VEHICLE.cruise_speed_m_s
YAW = yaw_reference_for_heading(0.0)


def _flat_outputs(trajectory, times):
    """(a, j, s) of a 2-row PiecewisePolynomial at ``times``, padded with z = 0."""
    out = []
    for k in (2, 3, 4):
        d = np.array([trajectory.EvalDerivative(t, k)[:, 0] for t in times])
        out.append(np.c_[d, np.zeros(len(times))])
    return out


def _dc_coefficients(phi_deg: float, tau_s: float):
    breaks = np.array([0.0, 0.1, 0.1 + tau_s, 0.1 + 2 * tau_s, 0.1 + 3 * tau_s])
    offset = tau_s * SPEED * math.tan(math.radians(phi_deg))
    waypoints = np.stack([SPEED * breaks, [0.0, 0.0, offset, 0.0, 0.0]], axis=1)
    v = np.array([SPEED, 0.0])
    return breaks, min_snap_coefficients(breaks, waypoints, v, v)


def test_feedforward_terms_match_finite_differences():
    trajectory = dc_test_maneuver(phi_deg=30.0, tau_s=2.0, speed_m_s=SPEED)
    times = np.linspace(0.3, 6.0, 12)
    dt = 1e-5
    center = flat_state(*_flat_outputs(trajectory, times), yaw_rad=YAW, vehicle=VEHICLE)
    plus = flat_state(*_flat_outputs(trajectory, times + dt), yaw_rad=YAW, vehicle=VEHICLE)
    minus = flat_state(*_flat_outputs(trajectory, times - dt), yaw_rad=YAW, vehicle=VEHICLE)
    # the Euler yaw is held, the thrust direction is f / |f|
    np.testing.assert_allclose(center.rpy[:, 2], YAW)
    a = _flat_outputs(trajectory, times)[0]
    z_b = rotation_from_rpy(center.rpy)[:, :, 2]
    np.testing.assert_allclose(center.thrust_n[:, None] * z_b,
                               VEHICLE.mass_kg * (a + [0, 0, VEHICLE.gravity_m_s2]), atol=1e-12)
    # body rates from jerk = E(rpy) d(rpy)/dt
    rpy_dot = (plus.rpy - minus.rpy) / (2 * dt)
    np.testing.assert_allclose(center.body_rate, body_rate_from_rpy_rate(center.rpy, rpy_dot),
                               atol=1e-6)
    # angular acceleration from snap = d(w)/dt
    w_dot = (plus.body_rate - minus.body_rate) / (2 * dt)
    np.testing.assert_allclose(center.body_acceleration, w_dot, atol=1e-4)
    # the moment inverts the plant's rotational dynamics
    inertia = VEHICLE.inertia_kg_m2
    w = center.body_rate
    np.testing.assert_allclose(center.moment_n_m,
                               center.body_acceleration @ inertia + np.cross(w, w @ inertia),
                               atol=1e-12)


def _on_reference_state(state, position, velocity):
    return np.r_[position, state.rpy[0], velocity, state.rpy_rate[0]]


def test_controller_on_the_reference_outputs_the_flat_inverse():
    trajectory = dc_test_maneuver(phi_deg=30.0, tau_s=3.0, speed_m_s=SPEED)
    t = 2.0
    a, j, s = _flat_outputs(trajectory, [t])
    exact = flat_state(a, j, s, yaw_rad=YAW, vehicle=VEHICLE)
    assert np.all(exact.rotor_thrusts_n > 0) and np.all(
        exact.rotor_thrusts_n < VEHICLE.max_rotor_thrust_n)
    p = np.r_[trajectory.value(t)[:, 0], 10.0]
    v = np.r_[trajectory.EvalDerivative(t, 1)[:, 0], 0.0]
    controller = FlatnessController(vehicle=VEHICLE, yaw_reference_rad=YAW,
                                    gains=FlatnessGains(euler_yaw_feedforward=True))
    context = controller.CreateDefaultContext()
    controller.GetInputPort("state").FixValue(context, _on_reference_state(exact, p, v))
    controller.GetInputPort("reference").FixValue(context, np.r_[p, v, a[0], j[0], s[0]])
    u = controller.GetOutputPort("propeller_force").Eval(context)
    np.testing.assert_allclose(u, exact.rotor_thrusts_n[0], rtol=1e-12, atol=1e-12)


def test_controller_in_hover_holds_each_rotor_at_a_quarter_of_the_weight():
    controller = FlatnessController(vehicle=VEHICLE, yaw_reference_rad=0.3)
    context = controller.CreateDefaultContext()
    controller.GetInputPort("state").FixValue(context, np.r_[0, 0, 10, 0, 0, 0.3, np.zeros(6)])
    controller.GetInputPort("reference").FixValue(context, np.r_[0.0, 0.0, 10.0, np.zeros(12)])
    u = controller.GetOutputPort("propeller_force").Eval(context)
    np.testing.assert_allclose(u, VEHICLE.mass_kg * VEHICLE.gravity_m_s2 / 4, rtol=1e-14)


def test_controller_rejects_non_finite_inputs():
    controller = FlatnessController(vehicle=VEHICLE, yaw_reference_rad=0.0)
    context = controller.CreateDefaultContext()
    controller.GetInputPort("state").FixValue(context, np.full(12, np.nan))
    controller.GetInputPort("reference").FixValue(context, np.zeros(15))
    with pytest.raises(ValueError, match="not finite"):
        controller.GetOutputPort("propeller_force").Eval(context)


class _FlatThrustSource(LeafSystem):
    """Open-loop rotor thrusts of the flat inverse at the context time."""

    def __init__(self, trajectory) -> None:
        super().__init__()
        self._trajectory = trajectory
        self.DeclareVectorOutputPort("u", 4, self._calc,
                                     prerequisites_of_calc={self.time_ticket()})

    def _calc(self, context, output) -> None:
        state = flat_state(*_flat_outputs(self._trajectory, [context.get_time()]), yaw_rad=YAW,
                           vehicle=VEHICLE)
        output.SetFromVector(state.rotor_thrusts_n[0])


@pytest.mark.slow
def test_flat_inverse_thrusts_fed_open_loop_reproduce_the_plan():
    trajectory = dc_test_maneuver(phi_deg=30.0, tau_s=2.0, speed_m_s=SPEED)
    t0, horizon = 1.0, 0.5
    builder = DiagramBuilder()
    plant = builder.AddSystem(MakeQuadrotorPlant(VEHICLE))
    source = builder.AddSystem(_FlatThrustSource(trajectory))
    builder.Connect(source.get_output_port(0), plant.get_input_port(0))
    simulator = Simulator(builder.Build())
    context = simulator.get_mutable_context()
    context.SetTime(t0)
    state = flat_state(*_flat_outputs(trajectory, [t0]), yaw_rad=YAW, vehicle=VEHICLE)
    p0 = np.r_[trajectory.value(t0)[:, 0], 10.0]
    v0 = np.r_[trajectory.EvalDerivative(t0, 1)[:, 0], 0.0]
    plant.GetMyMutableContextFromRoot(context).SetContinuousState(
        _on_reference_state(state, p0, v0))
    simulator.get_mutable_integrator().set_target_accuracy(1e-9)
    for t in np.linspace(t0 + 0.05, t0 + horizon, 10):
        simulator.AdvanceTo(t)
        x = plant.GetMyContextFromRoot(context).get_continuous_state_vector().CopyToVector()
        np.testing.assert_allclose(x[0:3], np.r_[trajectory.value(t)[:, 0], 10.0], atol=1e-3)


def test_plan_thrusts_and_feasibility():
    breaks, coeffs = _dc_coefficients(30.0, 3.0)
    u = plan_rotor_thrusts(breaks, coeffs, vehicle=VEHICLE, yaw_rad=YAW, num_samples=50)
    assert u.shape == (50, 4)
    # level flight at the ends (a = j = 0): the collective is the weight
    np.testing.assert_allclose(u[[0, -1]].sum(axis=1), VEHICLE.mass_kg * VEHICLE.gravity_m_s2,
                               atol=1e-6)
    # the same as the PiecewisePolynomial's derivatives
    trajectory = dc_test_maneuver(phi_deg=30.0, tau_s=3.0, speed_m_s=SPEED)
    times = np.linspace(0.05, 9.0, 7)
    both = plan_rotor_thrusts(breaks, coeffs, vehicle=VEHICLE, yaw_rad=YAW, times=times,
                              include_yaw_moment=True)
    np.testing.assert_allclose(
        both, flat_state(*_flat_outputs(trajectory, times), yaw_rad=YAW,
                         vehicle=VEHICLE).rotor_thrusts_n, atol=1e-6)
    assert plan_is_feasible(breaks, coeffs, vehicle=VEHICLE, yaw_rad=YAW)
    assert not plan_is_feasible(*_dc_coefficients(30.0, 1.0), vehicle=VEHICLE, yaw_rad=YAW)
    # a margin larger than the headroom makes the plan infeasible
    assert not plan_is_feasible(breaks, coeffs, vehicle=VEHICLE, yaw_rad=YAW,
                                margin_fraction=0.49)


def test_trajectory_source_outputs_exact_jerk_and_snap():
    trajectory = dc_test_maneuver(phi_deg=30.0, tau_s=1.5, speed_m_s=SPEED)
    plan = Plan(0, trajectory)
    extended = PlanTrajectorySource(initial_plan=plan, altitude_m=10.0, derivative_order=4)
    basic = PlanTrajectorySource(initial_plan=plan, altitude_m=10.0)
    ce, cb = extended.CreateDefaultContext(), basic.CreateDefaultContext()
    assert extended.GetOutputPort("reference").size() == 15
    for t in (0.0, 0.05, 0.7, 1.6, 3.0, 4.6, 6.0):
        ce.SetTime(t)
        cb.SetTime(t)
        r = extended.GetOutputPort("reference").Eval(ce)
        np.testing.assert_array_equal(r[0:9], basic.GetOutputPort("reference").Eval(cb))
        if t <= trajectory.end_time():
            for k in (3, 4):
                np.testing.assert_allclose(r[3 * k:3 * k + 2],
                                           trajectory.EvalDerivative(t, k)[:, 0],
                                           rtol=1e-12, atol=1e-9)
        else:
            np.testing.assert_array_equal(r[6:15], 0.0)
        np.testing.assert_array_equal(r[[11, 14]], 0.0)


def test_straight_flight_started_on_the_reference_stays_on_it():
    result = simulate_tracking(straight_trajectory(speed_m_s=SPEED, duration_s=5.0),
                               controller="flatness")
    assert not result.diverged
    assert result.max_error_m < 1e-6


def test_flatness_tracks_a_feasible_dc_maneuver_ten_times_better_than_pd():
    breaks, coeffs = _dc_coefficients(30.0, 2.0)
    assert plan_is_feasible(breaks, coeffs, vehicle=VEHICLE, yaw_rad=YAW)
    trajectory = dc_test_maneuver(phi_deg=30.0, tau_s=2.0, speed_m_s=SPEED)
    pd = simulate_tracking(trajectory, controller="pd")
    flat = simulate_tracking(trajectory, controller="flatness")
    assert not flat.diverged and not pd.diverged
    assert flat.max_error_m * 10.0 <= pd.max_error_m
    assert flat.max_error_m < 1e-3


def test_uav_diagram_with_the_flatness_controller():
    diagram, handles = MakeUavDiagram(
        name="uav", vehicle=VEHICLE, gains=ControllerGains(),
        initial_plan=Plan(0, straight_trajectory(speed_m_s=SPEED, duration_s=1.0)),
        controller="flatness")
    assert isinstance(handles.controller, FlatnessController)
    assert diagram.GetOutputPort("reference").size() == 15


def test_bad_controller_name_is_a_one_line_value_error():
    builder = DiagramBuilder()
    plan = Plan(0, straight_trajectory(speed_m_s=SPEED, duration_s=1.0))
    with pytest.raises(ValueError, match=r"controller='lqr'.*'pd', 'flatness'") as info:
        AddUavToBuilder(builder, name="uav", vehicle=VEHICLE, gains=ControllerGains(),
                        initial_plan=plan, controller="lqr")
    assert "\n" not in str(info.value)
    with pytest.raises(ValueError, match="controller="):
        simulate_tracking(plan.trajectory, controller="PD")


def test_both_controllers_use_the_vehicle_mixer():
    mixer = RotorMixer.from_vehicle(VEHICLE)
    flat = FlatnessController(vehicle=VEHICLE, yaw_reference_rad=YAW)
    pd = PdController(vehicle=VEHICLE, gains=ControllerGains(), yaw_reference_rad=YAW)
    assert flat.mixer == mixer and pd.constants.mixer == mixer
