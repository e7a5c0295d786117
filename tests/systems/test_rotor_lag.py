"""The rotor lag of the Drake UAV (issue 25, item 2): saturation -> FirstOrderLowPassFilter -> plant.

The lag's step response is the closed form ``u1 + (u0 - u1) exp(-t / tau)`` of its saturated
command; with tau = 0 there is no filter system; the lagged plant's state is the plant's 12 then
the 4 rotor thrusts with ``u_dot = (u_cmd - u) / tau``; a lagged UAV starts in trim and hovers.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_ca.core.config import VehicleConfig
from drake_ca.systems.controller import ControllerGains
from drake_ca.systems.plant import (
    LAGGED_STATE_SIZE,
    AddRotorsAndPlantToBuilder,
    MakeQuadrotorPlant,
    MakeRotorPlant,
    hover_thrust_n,
    trim_rotor_thrusts,
)
from drake_ca.systems.trajectory import straight_plan
from drake_ca.systems.uav import MakeUavDiagram

TAU = 0.05
LAGGED = VehicleConfig(motor_time_constant_s=TAU)


@pytest.mark.parametrize("fraction", [0.3, 1.6])  # inside the limits, and above u_max
def test_step_response_is_the_closed_form_of_the_saturated_command(fraction):
    u_max = LAGGED.max_rotor_thrust_n
    builder = DiagramBuilder()
    plant, saturation, lag = AddRotorsAndPlantToBuilder(builder, name="uav", vehicle=LAGGED)
    command = builder.AddSystem(ConstantVectorSource(np.full(4, fraction * u_max)))
    builder.Connect(command.get_output_port(0), saturation.get_input_port(0))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    u0 = hover_thrust_n(LAGGED)
    lag.set_initial_output_value(lag.GetMyMutableContextFromRoot(context), np.full(4, u0))
    plant.GetMyMutableContextFromRoot(context).SetContinuousState(np.r_[np.zeros(2), 10.0, np.zeros(9)])
    simulator.get_mutable_integrator().set_target_accuracy(1e-10)
    simulator.get_mutable_integrator().set_maximum_step_size(1e-3)
    u1 = min(fraction * u_max, u_max)  # the saturation's output drives the lag
    for t in (0.01, TAU, 3 * TAU, 0.4):
        simulator.AdvanceTo(t)
        flown = lag.get_output_port(0).Eval(lag.GetMyContextFromRoot(context))
        expected = u1 + (u0 - u1) * math.exp(-t / TAU)
        np.testing.assert_allclose(flown, expected, rtol=0, atol=1e-7 * u_max)
        assert np.all(flown <= u_max) and np.all(flown >= 0.0)


def test_zero_time_constant_adds_no_filter_system():
    names = {}
    for vehicle in (VehicleConfig(), LAGGED):
        diagram, handles = MakeUavDiagram(name="uav", vehicle=vehicle, gains=ControllerGains(),
                                          initial_plan=straight_plan([0.0, 0.0], [5.0, 0.0]))
        names[vehicle.motor_time_constant_s] = {s.get_name() for s in diagram.GetSystems()}
        assert (handles.rotor_lag is None) == (vehicle.motor_time_constant_s == 0.0)
    assert "uav_rotor_lag" not in names[0.0]
    assert names[TAU] - names[0.0] == {"uav_rotor_lag"}


def test_lagged_plant_state_is_the_plant_then_the_rotors():
    lagged, plain = MakeRotorPlant(LAGGED), MakeQuadrotorPlant(LAGGED)
    assert MakeRotorPlant(VehicleConfig()).get_name() != "lagged_quadrotor"  # the plant itself
    rng = np.random.default_rng(0)
    x, u, cmd = rng.normal(size=12) * 0.3, rng.uniform(1.0, 10.0, 4), rng.uniform(0.0, 19.0, 4)
    ctx = lagged.CreateDefaultContext()
    assert ctx.get_continuous_state_vector().size() == LAGGED_STATE_SIZE
    ctx.SetContinuousState(np.r_[x, u])
    lagged.get_input_port(0).FixValue(ctx, cmd)
    xdot = lagged.EvalTimeDerivatives(ctx).CopyToVector()
    pctx = plain.CreateDefaultContext()
    pctx.SetContinuousState(x)
    plain.get_input_port(0).FixValue(pctx, u)
    np.testing.assert_array_equal(xdot[:12], plain.EvalTimeDerivatives(pctx).CopyToVector())
    np.testing.assert_allclose(xdot[12:], (cmd - u) / TAU, rtol=1e-15)


def test_trim_rotor_thrusts_balance_the_acceleration_and_stay_in_the_limits():
    np.testing.assert_array_equal(trim_rotor_thrusts(LAGGED, [0.0, 0.0, 0.0]), np.full(4, hover_thrust_n(LAGGED)))
    np.testing.assert_allclose(trim_rotor_thrusts(LAGGED, [3.0, 0.0, 4.0 - 9.81]), np.full(4, 5.0 / 4.0))
    assert np.all(trim_rotor_thrusts(LAGGED, [0.0, 0.0, 100.0]) == LAGGED.max_rotor_thrust_n)
    assert np.all(trim_rotor_thrusts(LAGGED, [0.0, 0.0, -9.81]) == 0.0)


def test_lagged_uav_starts_its_rotors_in_trim_and_flies_straight():
    diagram, handles = MakeUavDiagram(name="uav", vehicle=LAGGED, gains=ControllerGains(),
                                      initial_plan=straight_plan([0.0, 0.0], [16.67, 0.0]))
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    context.get_mutable_continuous_state_vector().SetFromVector(np.zeros(LAGGED_STATE_SIZE))
    handles.SetStateOnReference(context)
    lag_context = handles.rotor_lag.GetMyContextFromRoot(context)
    np.testing.assert_allclose(handles.rotor_lag.get_output_port(0).Eval(lag_context),
                               np.full(4, hover_thrust_n(LAGGED)), rtol=1e-15)
    simulator.AdvanceTo(2.0)
    state = handles.plant.GetMyContextFromRoot(context).get_continuous_state_vector().CopyToVector()
    np.testing.assert_allclose(state[0:3], [2.0 * 16.67, 0.0, 10.0], atol=1e-6)
