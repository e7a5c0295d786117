"""One UAV: trajectory source -> controller (pd or flatness) -> rotor saturation [-> lag] -> plant.

:func:`AddUavToBuilder` adds the systems (named ``{name}_plan``, ``{name}_controller``,
``{name}_rotor_limits``, ``{name}_plant``, with a rotor lag (``vehicle.motor_time_constant_s``
> 0) ``{name}_rotor_lag`` and, with a SceneGraph, ``{name}_geometry``) to a builder and returns
:class:`UavHandles`. The controller reads its reference from the source's ``current_plan``
(:class:`~drake_ca.systems.trajectory.CurrentPlan`: the floats of the source's ``reference`` output,
without the vector round trip at every stage). With a lag the feedforward is led by tau, unless
``lag_preview=False``: the flatness controller gets the plan's acceleration, jerk and snap tau ahead
beside its reference (those of the source's ``feedforward`` output, :mod:`drake_ca.core.flatness_lead`),
the pd controller a reference whose acceleration is tau ahead (``preview_s``); the controller flies its gains scaled for the lag
(:meth:`~drake_ca.core.gains.TrackingGains.for_rotor_lag`), unless ``lag_gains=False``, and
:meth:`UavHandles.SetStateOnReference` starts the rotors at their trim thrusts. :func:`MakeUavDiagram` wraps them in a diagram of
their own with exported ports ``"state"`` (12), ``"reference"`` (9 for ``pd``, 15 for
``flatness``: + jerk, snap), ``"propeller_force"``
(4, commanded thrusts before saturation) and, with ``plan_input``, the abstract ``"plan"``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.examples import QuadrotorPlant
from pydrake.systems.framework import Diagram, DiagramBuilder, InputPort, OutputPort
from pydrake.systems.primitives import FirstOrderLowPassFilter, Saturation

from drake_ca.core.airframe import yaw_reference_for_heading
from drake_ca.core.config import VehicleConfig
from drake_ca.core.flatness_law import FlatnessGains
from drake_ca.core.rotations import desired_roll_pitch_yaw
from drake_ca.systems.controller import ControllerGains, PdController
from drake_ca.systems.flatness_controller import FlatnessController
from drake_ca.systems.geometry import AirframeGeometry, AirframeStyle
from drake_ca.systems.plant import STATE_SIZE, AddRotorsAndPlantToBuilder, trim_rotor_thrusts
from drake_ca.systems.trajectory import Plan, PlanTrajectorySource

DEFAULT_ALTITUDE_M = 10.0
"""Flight altitude for 2-row (x, y) plans."""
CONTROLLERS = ("pd", "flatness")
"""Controller names: the paper's cascaded PD and the differential-flatness tracking law."""
DEFAULT_CONTROLLER = "flatness"


def check_controller(controller: str) -> str:
    """Return ``controller`` if it is a known name, else raise a one-line ValueError."""
    if controller not in CONTROLLERS:
        raise ValueError(f"controller={controller!r} is not allowed; allowed values are "
                         f"{', '.join(repr(c) for c in CONTROLLERS)}")
    return controller


@dataclass(frozen=True)
class UavHandles:
    """The systems and ports of one UAV (ports belong to the builder the UAV was added to)."""

    name: str
    plant: QuadrotorPlant
    saturation: Saturation
    controller: PdController | FlatnessController
    source: PlanTrajectorySource
    geometry: AirframeGeometry | None
    state_port: OutputPort
    reference_port: OutputPort
    propeller_force_port: OutputPort
    plan_port: InputPort | None
    yaw_reference_rad: float
    """The yaw the controller was built with (a default context's; :meth:`YawReference` has a context's)."""
    rotor_lag: FirstOrderLowPassFilter | None = None
    """The rotor lag between the saturation and the plant (None: instant rotors)."""
    vehicle: VehicleConfig | None = None
    """The vehicle the UAV was built for (its trim rotor thrusts start the lag)."""

    def YawReference(self, root_context) -> float:
        """The plant yaw (rad) the controller holds in ``root_context``."""
        return self.controller.constants_of(self.controller.GetMyContextFromRoot(root_context)).yaw_reference_rad

    def SetYawReference(self, root_context, yaw_reference_rad: float) -> None:
        """Hold the plant yaw ``yaw_reference_rad`` (rad) in ``root_context`` (the nose of a
        world-frame UAV flown again at another heading; :meth:`SetStateOnReference` trims to it)."""
        self.controller.SetYawReference(self.controller.GetMyMutableContextFromRoot(root_context), yaw_reference_rad)

    def SetStateOnReference(self, root_context) -> np.ndarray:
        """Put the plant exactly on the reference at the context's time, in trim; return it.

        (The same start for both controllers; zero rates are exact for the flatness
        controller too whenever the reference's jerk is zero, as at a min-snap plan's start.)

        Position and velocity come from the reference; the attitude makes the thrust balance
        gravity plus the reference acceleration, with the nose at the yaw reference; the
        angular rates are zero. A rotor lag starts at the rotors' trim thrusts (a quarter of
        ``m |a + g e_z|`` each, :func:`~drake_ca.systems.plant.trim_rotor_thrusts`).
        """
        source_context = self.source.GetMyContextFromRoot(root_context)
        ref = self.source.get_output_port(0).Eval(source_context)
        state = trim_state(ref[0:9], yaw_reference_rad=self.YawReference(root_context),
                           gravity_m_s2=self.plant.g())
        self.plant.GetMyMutableContextFromRoot(root_context).SetContinuousState(state)
        if self.rotor_lag is not None:
            self.rotor_lag.set_initial_output_value(
                self.rotor_lag.GetMyMutableContextFromRoot(root_context),
                trim_rotor_thrusts(self.vehicle, ref[6:9]))
        return state


def trim_state(reference: np.ndarray, *, yaw_reference_rad: float, gravity_m_s2: float):
    """Return the 12-state on ``reference`` (9: p, v, a) in trim with zero angular rates."""
    state = np.zeros(STATE_SIZE)
    state[0:3], state[6:9] = reference[0:3], reference[3:6]
    force = reference[6:9] + np.array([0.0, 0.0, gravity_m_s2])
    state[3:6] = desired_roll_pitch_yaw(force, yaw_reference_rad)
    return state


def heading_of_plan(plan: Plan) -> float:
    """Direction of the plan's start velocity in the x-y plane (0 if it starts at rest)."""
    v = plan.trajectory.EvalDerivative(plan.trajectory.start_time(), 1)[:, 0]
    return math.atan2(v[1], v[0]) if math.hypot(v[0], v[1]) > 0.0 else 0.0


def AddUavToBuilder(
    builder: DiagramBuilder,
    *,
    name: str,
    vehicle: VehicleConfig,
    gains: ControllerGains,
    initial_plan: Plan,
    scene_graph=None,
    altitude_m: float = DEFAULT_ALTITUDE_M,
    yaw_reference_rad: float | None = None,
    style: AirframeStyle | None = None,
    plan_input: bool = True,
    controller: str = DEFAULT_CONTROLLER,
    flatness_gains: FlatnessGains | None = None,
    lag_preview: bool = True,
    lag_gains: bool = True,
) -> UavHandles:
    """Add one UAV to ``builder``.

    Args:
        builder: Diagram builder.
        name: Prefix of the system names, unique per UAV.
        vehicle: Vehicle parameters.
        gains: Gains of the ``pd`` controller.
        initial_plan: Plan at the start (normally the nominal straight flight).
        scene_graph: If given, the airframe geometry is registered and wired to it.
        altitude_m: z of the reference for 2-row plans.
        yaw_reference_rad: Constant plant yaw; default: nose along the initial plan's start
            heading (``heading - 45 deg``).
        style: Airframe sizes and colours (default :class:`AirframeStyle`).
        plan_input: Give the trajectory source its abstract ``"plan"`` input.
        controller: ``"pd"`` (cascaded PD, the paper's) or ``"flatness"``
            (:class:`FlatnessController`; the source then also outputs jerk and snap).
        flatness_gains: Gains of the ``flatness`` controller (default :class:`FlatnessGains`).
        lag_preview: With a rotor lag, feed the controller the plan's acceleration (jerk, snap)
            tau ahead (module docstring); False: the plain reference. No effect without a lag.
        lag_gains: With a rotor lag, fly the gains scaled for it
            (:meth:`~drake_ca.core.gains.TrackingGains.for_rotor_lag`: every lagged loop stable
            up to 3 tau); False: the given gains as they are. No effect without a lag.

    Returns:
        The handles of the added systems and ports.
    """
    check_controller(controller)
    if yaw_reference_rad is None:
        yaw_reference_rad = yaw_reference_for_heading(heading_of_plan(initial_plan))
    plant, saturation, lag = AddRotorsAndPlantToBuilder(builder, name=name, vehicle=vehicle)
    led = lag is not None and lag_preview
    preview = {}
    if led:  # the flatness law leads its feedforward only; the pd law leads its whole reference
        key = "feedforward_preview_s" if controller == "flatness" else "preview_s"
        preview = {key: vehicle.motor_time_constant_s}
    source = builder.AddNamedSystem(
        f"{name}_plan",
        PlanTrajectorySource(initial_plan=initial_plan, altitude_m=altitude_m,
                             plan_input=plan_input,
                             derivative_order=4 if controller == "flatness" else 2, **preview),
    )
    tau = vehicle.motor_time_constant_s if lag_gains else 0.0
    if controller == "flatness":
        law = FlatnessController(vehicle=vehicle, gains=(flatness_gains or FlatnessGains()).for_rotor_lag(tau),
                                 yaw_reference_rad=yaw_reference_rad, lead=led, planned=True)
    else:
        law = PdController(vehicle=vehicle, gains=gains.for_rotor_lag(tau), yaw_reference_rad=yaw_reference_rad,
                           planned=True)
    controller = builder.AddNamedSystem(f"{name}_controller", law)
    builder.Connect(plant.get_output_port(0), controller.GetInputPort("state"))
    # the source's current plan: the controller reads the reference (and lead) floats from it
    builder.Connect(source.GetOutputPort("current_plan"), controller.GetInputPort("plan"))
    builder.Connect(controller.GetOutputPort("propeller_force"), saturation.get_input_port(0))
    geometry = None
    if scene_graph is not None:
        geometry = AirframeGeometry.AddToBuilder(
            builder, scene_graph=scene_graph, state_port=plant.get_output_port(0), name=name,
            vehicle=vehicle, style=style or AirframeStyle(),
        )
    return UavHandles(
        name=name, plant=plant, saturation=saturation, controller=controller, source=source,
        geometry=geometry, state_port=plant.get_output_port(0),
        reference_port=source.GetOutputPort("reference"),
        propeller_force_port=controller.GetOutputPort("propeller_force"),
        plan_port=source.GetInputPort("plan") if plan_input else None,
        yaw_reference_rad=float(yaw_reference_rad), rotor_lag=lag, vehicle=vehicle,
    )


def MakeUavDiagram(*, name: str = "uav", **kwargs) -> tuple[Diagram, UavHandles]:
    """Build a diagram of one UAV with exported ports (see the module docstring).

    Args:
        name: Prefix of the system names and the diagram's name.
        **kwargs: Keyword arguments of :func:`AddUavToBuilder` except ``builder``, ``name``
            and ``scene_graph``.

    Returns:
        ``(diagram, handles)``; the handles' ports are those inside the diagram.
    """
    builder = DiagramBuilder()
    handles = AddUavToBuilder(builder, name=name, **kwargs)
    builder.ExportOutput(handles.state_port, "state")
    builder.ExportOutput(handles.reference_port, "reference")
    builder.ExportOutput(handles.propeller_force_port, "propeller_force")
    if handles.plan_port is not None:
        builder.ExportInput(handles.plan_port, "plan")
    diagram = builder.Build()
    diagram.set_name(name)
    return diagram, handles
