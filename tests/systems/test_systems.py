"""Unit tests of the Drake UAV systems (plant, controller law, plan source, geometry, diagram)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.geometry import SceneGraph
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.trajectories import PiecewisePolynomial

from drake_ca.core.config import VehicleConfig
from drake_ca.systems import (
    AddUavToBuilder,
    ControlLawConstants,
    ControllerGains,
    MakeQuadrotorPlant,
    MakeRotorSaturation,
    MakeUavDiagram,
    PdController,
    Plan,
    PlanTrajectorySource,
    hover_thrust_n,
    pd_control_law,
    reference_from_trajectory,
    trim_state,
    yaw_reference_for_heading,
)

VEHICLE = VehicleConfig()
GAINS = ControllerGains()
SPEED = VEHICLE.cruise_speed_m_s
YAW = yaw_reference_for_heading(0.0)


def straight(duration_s: float = 5.0) -> PiecewisePolynomial:
    return PiecewisePolynomial.FirstOrderHold(
        [0.0, duration_s], np.array([[0.0, SPEED * duration_s], [0.0, 0.0]])
    )


def hover_state(yaw_rad: float = YAW) -> np.ndarray:
    x = np.zeros(12)
    x[2], x[5] = 10.0, yaw_rad
    return x


def test_plant_parameters():
    plant = MakeQuadrotorPlant(VEHICLE)
    assert plant.m() == pytest.approx(1.0)
    assert plant.length() == pytest.approx(0.355)
    assert plant.force_constant() == pytest.approx(1.0)
    assert plant.moment_constant() == pytest.approx(VEHICLE.yaw_moment_coefficient_m)
    np.testing.assert_allclose(plant.inertia(), VEHICLE.inertia_kg_m2)
    assert plant.GetInputPort("propeller_force").size() == 4


def test_plant_rejects_other_gravity():
    with pytest.raises(ValueError, match="gravity_m_s2"):
        MakeQuadrotorPlant(VehicleConfig(gravity_m_s2=9.8))


def test_saturation_clamps_each_rotor_to_two_weights():
    saturation = MakeRotorSaturation(VEHICLE)
    context = saturation.CreateDefaultContext()
    saturation.get_input_port(0).FixValue(context, [-3.0, 5.0, 100.0, 19.0])
    u_max = 2.0 * VEHICLE.mass_kg * VEHICLE.gravity_m_s2
    np.testing.assert_allclose(
        saturation.get_output_port(0).Eval(context), [0.0, 5.0, u_max, 19.0]
    )


def test_hover_is_an_equilibrium_of_the_plant():
    plant = MakeQuadrotorPlant(VEHICLE)
    context = plant.CreateDefaultContext()
    context.SetContinuousState(hover_state())
    plant.get_input_port(0).FixValue(context, np.full(4, hover_thrust_n(VEHICLE)))
    derivatives = plant.EvalTimeDerivatives(context).CopyToVector()
    np.testing.assert_allclose(derivatives, np.zeros(12), atol=1e-12)


def test_controller_at_hover_gives_weight_over_four():
    controller = PdController(vehicle=VEHICLE, gains=GAINS, yaw_reference_rad=YAW)
    context = controller.CreateDefaultContext()
    controller.GetInputPort("state").FixValue(context, hover_state())
    controller.GetInputPort("reference").FixValue(context, np.r_[0.0, 0.0, 10.0, np.zeros(6)])
    np.testing.assert_allclose(
        controller.GetOutputPort("propeller_force").Eval(context),
        np.full(4, VEHICLE.mass_kg * VEHICLE.gravity_m_s2 / 4), rtol=1e-12,
    )


def test_controller_rejects_nan_state():
    controller = PdController(vehicle=VEHICLE, gains=GAINS, yaw_reference_rad=YAW)
    context = controller.CreateDefaultContext()
    state = hover_state()
    state[0] = np.nan
    controller.GetInputPort("state").FixValue(context, state)
    controller.GetInputPort("reference").FixValue(context, np.zeros(9))
    with pytest.raises(ValueError, match="not finite"):
        controller.GetOutputPort("propeller_force").Eval(context)


def test_law_pushes_back_towards_reference():
    c = ControlLawConstants.create(vehicle=VEHICLE, gains=GAINS, yaw_reference_rad=0.0)
    x = hover_state(0.0)
    below = pd_control_law(x, np.r_[0.0, 0.0, 11.0, np.zeros(6)], c)
    assert np.all(below > hover_thrust_n(VEHICLE))
    # Reference ahead in +x: pitch down (positive pitch), i.e. rotor 2 (-x) above rotor 0.
    ahead = pd_control_law(x, np.r_[1.0, 0.0, 10.0, np.zeros(6)], c)
    assert ahead[2] > ahead[0]


def test_law_keeps_rotors_in_limits():
    c = ControlLawConstants.create(vehicle=VEHICLE, gains=GAINS, yaw_reference_rad=0.0)
    rng = np.random.default_rng(0)
    for _ in range(200):
        u = pd_control_law(rng.normal(size=12) * 3, rng.normal(size=9) * 30, c)
        assert np.all(u >= -1e-9) and np.all(u <= VEHICLE.max_rotor_thrust_n + 1e-9)


def test_gains_validation():
    with pytest.raises(ValueError, match="position_kp_1_s2"):
        ControllerGains(position_kp_1_s2=-1.0)
    with pytest.raises(ValueError, match="max_tilt_deg"):
        ControllerGains(max_tilt_deg=95.0)
    with pytest.raises(ValueError, match="min_collective_fraction"):
        ControllerGains(min_collective_fraction=0.95)  # above the pd default max of 0.9


def test_pd_gains_derive_from_the_shared_base():
    from drake_ca.core.gains import TrackingGains

    assert isinstance(GAINS, TrackingGains)
    assert GAINS.max_collective_fraction == 0.9  # 10 % of 4 u_max left for the moments
    assert TrackingGains().max_collective_fraction == 1.0


def test_yaw_reference_puts_nose_on_heading():
    assert yaw_reference_for_heading(0.0) == pytest.approx(-math.pi / 4)
    assert yaw_reference_for_heading(math.pi) == pytest.approx(3 * math.pi / 4)


def test_reference_extrapolates_straight_after_end():
    ref = reference_from_trajectory(straight(2.0), 3.0, 7.0)
    np.testing.assert_allclose(ref, [3 * SPEED, 0, 7.0, SPEED, 0, 0, 0, 0, 0], atol=1e-9)


def test_reference_of_three_row_trajectory():
    traj = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        [0.0, 1.0, 2.0], np.array([[0.0, 1.0, 4.0], [0.0, 0.0, 0.0], [1.0, 2.0, 3.0]]),
        np.zeros(3), np.zeros(3))
    ref = reference_from_trajectory(traj, 0.5, 99.0)
    np.testing.assert_allclose(ref[0:3], traj.value(0.5)[:, 0])
    np.testing.assert_allclose(ref[6:9], traj.EvalDerivative(0.5, 2)[:, 0])


def test_source_rejects_non_finite_trajectory():
    bad = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.array([[0.0, np.nan], [0.0, 0.0]]))
    with pytest.raises(ValueError, match="not finite"):
        PlanTrajectorySource(initial_plan=Plan(0, bad), altitude_m=10.0)
    with pytest.raises(ValueError, match="shape"):
        PlanTrajectorySource(
            initial_plan=Plan(0, PiecewisePolynomial.ZeroOrderHold([0.0, 1.0], np.zeros((1, 2)))),
            altitude_m=10.0)


def test_source_context_setter_swaps_plan():
    source = PlanTrajectorySource(initial_plan=Plan(0, straight()), altitude_m=10.0)
    context = source.CreateDefaultContext()
    context.SetTime(1.0)
    sideways = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.array([[0.0, 0.0], [0.0, 5.0]]))
    source.SetPlan(context, Plan(1, sideways))
    np.testing.assert_allclose(source.GetOutputPort("reference").Eval(context)[0:6],
                               [0, 5, 10, 0, 5, 0])


class _PlanAtTime(LeafSystem):
    """A stand-in decision system: outputs plan version 1 from ``switch_s`` on."""

    def __init__(self, first: Plan, second: Plan, switch_s: float) -> None:
        super().__init__()
        self._plans, self._switch = (first, second), switch_s
        self.DeclareAbstractOutputPort("plan", lambda: AbstractValue.Make(first), self._calc)

    def _calc(self, context, output) -> None:
        output.set_value(self._plans[int(context.get_time() >= self._switch)])


def test_plan_port_swaps_plan_in_simulation():
    first = Plan(0, straight(10.0))
    shifted = PiecewisePolynomial.FirstOrderHold(
        [0.0, 10.0], np.array([[0.0, SPEED * 10.0], [0.2, 0.2]]))
    builder = DiagramBuilder()
    uav = AddUavToBuilder(builder, name="a", vehicle=VEHICLE, gains=GAINS, initial_plan=first)
    decider = builder.AddNamedSystem("decider", _PlanAtTime(first, Plan(1, shifted), 0.5))
    builder.Connect(decider.get_output_port(0), uav.plan_port)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    uav.SetStateOnReference(simulator.get_mutable_context())
    simulator.AdvanceTo(0.4)
    source_context = uav.source.GetMyContextFromRoot(simulator.get_context())
    assert uav.source.get_plan(source_context).version == 0
    simulator.AdvanceTo(5.0)
    assert uav.source.get_plan(source_context).version == 1
    state = uav.state_port.Eval(uav.plant.GetMyContextFromRoot(simulator.get_context()))
    assert state[1] == pytest.approx(0.2, abs=0.01)


def test_unconnected_plan_port_keeps_nominal():
    diagram, uav = MakeUavDiagram(name="solo", vehicle=VEHICLE, gains=GAINS,
                                  initial_plan=Plan(0, straight(2.0)))
    names = {diagram.get_output_port(i).get_name() for i in range(diagram.num_output_ports())}
    assert names == {"state", "reference", "propeller_force"}
    assert diagram.GetInputPort("plan").get_name() == "plan"
    simulator = Simulator(diagram)
    uav.SetStateOnReference(simulator.get_mutable_context())
    simulator.AdvanceTo(1.0)
    state = diagram.GetOutputPort("state").Eval(simulator.get_context())
    np.testing.assert_allclose(state[0:3], [SPEED, 0.0, 10.0], atol=1e-6)


def test_trim_state_balances_acceleration():
    ref = np.r_[0.0, 0.0, 10.0, SPEED, 0.0, 0.0, 0.0, 9.81, 0.0]
    x = trim_state(ref, yaw_reference_rad=YAW, gravity_m_s2=9.81)
    from pydrake.math import RollPitchYaw
    z_b = RollPitchYaw(x[3:6]).ToRotationMatrix().matrix()[:, 2]
    np.testing.assert_allclose(z_b, np.array([0.0, 1.0, 1.0]) / math.sqrt(2), atol=1e-12)


def test_geometry_registers_with_scene_graph():
    builder = DiagramBuilder()
    scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
    red = AddUavToBuilder(builder, name="red", vehicle=VEHICLE, gains=GAINS,
                          initial_plan=Plan(0, straight()), scene_graph=scene_graph)
    AddUavToBuilder(builder, name="blue", vehicle=VEHICLE, gains=GAINS,
                    initial_plan=Plan(0, straight()), scene_graph=scene_graph)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    red.SetStateOnReference(context)
    inspector = scene_graph.model_inspector()
    assert inspector.num_geometries() == 2 * 8
    poses = red.geometry.get_output_port(0).Eval(red.geometry.GetMyContextFromRoot(context))
    assert len(poses.ids()) == 1


def _min_snap() -> PiecewisePolynomial:
    from drake_ca.sim.tracking import dc_test_maneuver

    return dc_test_maneuver(phi_deg=30.0, tau_s=1.6, speed_m_s=SPEED)


@pytest.mark.parametrize("make", [_min_snap, lambda: straight(2.0), lambda: (
    PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        [0.0, 1.0, 2.0], np.array([[0.0, 1.0, 4.0], [0.0, 0.0, 0.0], [1.0, 2.0, 3.0]]),
        np.zeros(3), np.zeros(3)))])
@pytest.mark.parametrize("order", [2, 4])
def test_compiled_evaluator_is_bitwise_the_loop_and_drake(make, order):
    from drake_ca.systems.trajectory import TrajectoryEvaluator

    traj = make()
    ev = TrajectoryEvaluator(traj, order)
    rng = np.random.default_rng(3)
    times = np.r_[rng.uniform(traj.start_time() - 1.0, traj.end_time() + 2.0, 2000),
                  traj.get_segment_times()]
    n = traj.rows()
    for t in times.tolist():
        ref = ev.reference(t, 10.0)
        assert ref == ev.reference_loop(t, 10.0)  # same floats, bit for bit
        if traj.start_time() <= t <= traj.end_time():
            drake = np.r_[traj.value(t)[:, 0], traj.EvalDerivative(t, 1)[:, 0],
                          traj.EvalDerivative(t, 2)[:, 0]]
            assert np.array_equal(np.r_[ref[0:n], ref[3:3 + n], ref[6:6 + n]], drake)


class _Counting:
    """Counts the Python Calc calls of one system method (patched on the instance's class)."""

    def __init__(self, monkeypatch, cls, name):
        self.n = 0
        original = getattr(cls, name)

        def counted(system, *args):
            self.n += 1
            return original(system, *args)

        monkeypatch.setattr(cls, name, counted)


def test_reference_is_recomputed_only_for_a_new_time_or_plan(monkeypatch):
    calls = _Counting(monkeypatch, PlanTrajectorySource, "_calc_reference")
    diagram, uav = MakeUavDiagram(name="solo", vehicle=VEHICLE, gains=GAINS,
                                  initial_plan=Plan(0, straight(2.0)))
    context = diagram.CreateDefaultContext()
    source_context = uav.source.GetMyContextFromRoot(context)
    plant_context = uav.plant.GetMyMutableContextFromRoot(context)
    port = uav.reference_port
    port.Eval(source_context)
    assert calls.n == 1
    plant_context.SetContinuousState(np.ones(12))  # a state change does not touch it
    port.Eval(source_context)
    uav.propeller_force_port.Eval(uav.controller.GetMyContextFromRoot(context))
    assert calls.n == 1
    context.SetTime(0.5)
    np.testing.assert_allclose(port.Eval(source_context)[0], 0.5 * SPEED)
    assert calls.n == 2
    sideways = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.array([[0.0, 0.0], [0.0, 5.0]]))
    uav.source.SetPlan(source_context, Plan(1, sideways))
    np.testing.assert_allclose(port.Eval(source_context)[1], 2.5)
    assert calls.n == 3


def test_controller_output_depends_on_its_inputs_only(monkeypatch):
    calls = _Counting(monkeypatch, PdController, "_calc_propeller_force")
    controller = PdController(vehicle=VEHICLE, gains=GAINS, yaw_reference_rad=YAW)
    context = controller.CreateDefaultContext()
    controller.GetInputPort("state").FixValue(context, hover_state())
    controller.GetInputPort("reference").FixValue(context, np.r_[0.0, 0.0, 10.0, np.zeros(6)])
    u = controller.get_output_port(0).Eval(context).copy()
    context.SetTime(3.0)
    np.testing.assert_array_equal(controller.get_output_port(0).Eval(context), u)
    assert calls.n == 1
    controller.GetInputPort("state").FixValue(context, hover_state() + 0.01)
    controller.get_output_port(0).Eval(context)
    assert calls.n == 2


@pytest.mark.parametrize("controller", ["pd", "flatness"])
@pytest.mark.parametrize("lag_s", [0.0, 0.05])
def test_planned_controller_is_the_law_on_the_sources_vector_outputs(controller, lag_s):
    # A UAV's controller reads its reference from the source's current plan ("planned"); the same
    # law fed the source's vector outputs gives the same rotor commands, bit for bit (with a rotor
    # lag: pd's previewed reference, flatness's lead on its own input).
    from dataclasses import replace

    from drake_ca.core.flatness_law import FlatnessGains
    from drake_ca.systems.flatness_controller import FlatnessController

    vehicle = replace(VEHICLE, motor_time_constant_s=lag_s)
    diagram, uav = MakeUavDiagram(name="solo", vehicle=vehicle, gains=GAINS, initial_plan=Plan(0, _min_snap()),
                                  controller=controller, plan_input=False)
    if controller == "pd":
        twin = PdController(vehicle=vehicle, gains=GAINS.for_rotor_lag(lag_s), yaw_reference_rad=uav.yaw_reference_rad)
    else:
        twin = FlatnessController(vehicle=vehicle, gains=FlatnessGains().for_rotor_lag(lag_s),
                                  yaw_reference_rad=uav.yaw_reference_rad, lead=lag_s > 0.0)
    assert uav.controller.HasInputPort("plan") and not uav.controller.HasInputPort("reference")
    context, twin_context = diagram.CreateDefaultContext(), twin.CreateDefaultContext()
    source_context = uav.source.GetMyContextFromRoot(context)
    rng = np.random.default_rng(4)
    for t in rng.uniform(-0.5, 6.0, 60).tolist():
        context.SetTime(t)
        reference = uav.reference_port.Eval(source_context)
        state = hover_state() + np.r_[reference[0:3] - [0.0, 0.0, 10.0], np.zeros(9)] + rng.normal(0.0, 0.05, 12)
        uav.plant.GetMyMutableContextFromRoot(context).SetContinuousState(state)
        twin.GetInputPort("state").FixValue(twin_context, state)
        twin.GetInputPort("reference").FixValue(twin_context, reference)
        if twin.HasInputPort("feedforward"):
            twin.GetInputPort("feedforward").FixValue(twin_context, uav.source.GetOutputPort("feedforward").Eval(
                source_context))
        u = uav.propeller_force_port.Eval(uav.controller.GetMyContextFromRoot(context))
        assert np.array_equal(u, twin.get_output_port(0).Eval(twin_context))
