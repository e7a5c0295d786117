"""The two-UAV encounter diagram: one factory, one driver per UAV, built once and reused.

:func:`MakeEncounterDiagram` adds UAV ``uav_a`` and ``uav_b`` (each a sub-diagram from
:func:`drake_ca.systems.uav.MakeUavDiagram`) and, per UAV, a :class:`FrameToWorld` (its state
in the world) and a *driver* that chooses its plan from what it sees (:data:`DRIVERS`):

* ``"decision"``: the project's :class:`drake_ca.systems.decision.DecisionSystem` (the policy
  decides once, the plan becomes a minimum-snap maneuver);
* ``"orca"``: :class:`drake_ca.systems.orca_reference.OrcaReference` (the ORCA baseline);
* ``"straight"``: no driver; the UAV flies its nominal line (a peer that does not cooperate).

A driver sees its own and its peer's world state (the frames' outputs; a fixed-heading
diagram has no frames, its UAVs fly the world frame) and drives its own
UAV's ``plan`` input. Nothing per encounter is fixed at construction: placement, detection
range, observation models and the policy are written into a context by
:meth:`EncounterHandles.SetEncounter`, so one diagram flies many encounters (reset the context,
set the encounter, fly: :func:`drake_ca.sim.flight.fly`).

Frames. With ``fixed_headings_rad=None`` (the default) each UAV flies in its own frame, the
world rotated about z by its heading, with the yaw reference of heading 0 fixed when its
controller is built: the nose is along the heading in every encounter, and gravity along z
makes the physics in that frame the physics in the world. With ``fixed_headings_rad`` =
``{"a": h_a, "b": h_b}`` both UAVs fly in the world frame with their noses built for those
headings (a diagram for one encounter geometry, e.g. :func:`drake_ca.sim.simulation.simulate`
and its replay, whose numbers are then those of the world-frame model, bit for bit).

Logging: per-step loggers record each UAV's state and reference after every integrator step
(C++ loggers: no Python call, no forced step boundary), which is what
:func:`drake_ca.sim.flight.fly` measures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams, SceneGraph
from pydrake.systems.framework import (
    BasicVector,
    Diagram,
    DiagramBuilder,
    LeafSystem,
    NumericParameterIndex,
    TriggerType,
)
from pydrake.systems.primitives import LogVectorOutput, VectorLogSink

from drake_ca.core.airframe import yaw_reference_for_heading
from drake_ca.core.config import EncounterConfig, VehicleConfig
from drake_ca.core.encounter import Encounter
from drake_ca.core.errors import check_range
from drake_ca.core.orca_rule import OrcaConfig
from drake_ca.core.vertical_decision import check_altitude_band
from drake_ca.systems.controller import ControllerGains
from drake_ca.systems.decision import TRIGGERS, DecisionSystem
from drake_ca.systems.geometry import AirframeGeometry, AirframeStyle
from drake_ca.systems.orca_reference import OrcaReference
from drake_ca.systems.plant import STATE_SIZE
from drake_ca.systems.trajectory import straight_plan
from drake_ca.systems.uav import (
    DEFAULT_ALTITUDE_M,
    DEFAULT_CONTROLLER,
    MakeUavDiagram,
    check_controller,
)

DEFAULT_LOG_PERIOD_S = 0.05
"""Largest integrator step (and so the largest gap between logged samples) when flying."""
DEFAULT_LEAD_TIME_S = 1.0
"""Nominal flight before the UAVs reach the detection-range placement."""
DRIVERS = ("decision", "orca", "straight")
"""What chooses a UAV's plan (module docstring)."""
KEYS = ("a", "b")
HEADING_TOLERANCE_RAD = 1e-9
"""How far an encounter's heading may be from a fixed-heading diagram's (rounding only)."""
STYLES = {
    "a": AirframeStyle(body_rgba=(0.1, 0.3, 0.9, 1.0)),
    "b": AirframeStyle(body_rgba=(0.9, 0.15, 0.1, 1.0)),
}


class FrameToWorld(LeafSystem):
    """A UAV's 12-state in its own frame (the world rotated by ``heading``) -> world frame.

    Rotation about z by the numeric parameter ``heading`` (rad): x-y position and velocity
    rotate (:func:`drake_ca.core.rotations.frame_to_world_xy`, written out in plain floats for
    the hot path), z and the roll, pitch and Euler-rate components are unchanged, and the yaw
    gains the heading (Drake's R = Rz(yaw) Ry(pitch) Rx(roll), so Rz(h) R has yaw + h). A zero
    heading copies the state unchanged.
    """

    def __init__(self) -> None:
        super().__init__()
        self._heading_index = self.DeclareNumericParameter(BasicVector([0.0]))
        self._in = self.DeclareVectorInputPort("local_state", STATE_SIZE)
        self.DeclareVectorOutputPort(
            "state", STATE_SIZE, self._calc,
            prerequisites_of_calc={self.input_port_ticket(self._in.get_index()),
                                   self.numeric_parameter_ticket(NumericParameterIndex(self._heading_index))})

    def SetHeading(self, context, heading_rad: float) -> None:
        """Set the frame's heading in this system's ``context``."""
        context.get_mutable_numeric_parameter(self._heading_index).SetAtIndex(0, float(heading_rad))

    def _calc(self, context, output) -> None:
        x = self._in.Eval(context).copy()
        h = context.get_numeric_parameter(self._heading_index).GetAtIndex(0)
        if h:
            c, s = math.cos(h), math.sin(h)
            for i in (0, 6):
                x[i], x[i + 1] = c * x[i] - s * x[i + 1], s * x[i] + c * x[i + 1]
            x[5] += h
        output.SetFromVector(x)


def encounter_headings(encounter: Encounter) -> dict:
    """World heading (rad, from +x, counter-clockwise) of each UAV's velocity."""
    return {key: math.atan2(float(v[1]), float(v[0]))
            for key, v in (("a", encounter.v_a), ("b", encounter.v_b))}


@dataclass(frozen=True)
class EncounterHandles:
    """Systems of the encounter diagram (dicts keyed "a", "b")."""

    drivers: dict
    """What drives each UAV (:data:`DRIVERS`)."""
    uav: dict
    uav_diagram: dict
    frame: dict
    """Each UAV's :class:`FrameToWorld` (None in a fixed-heading, world-frame diagram)."""
    driver: dict
    """The DecisionSystem or OrcaReference of each UAV (absent for ``"straight"``)."""
    logger: dict
    reference_logger: dict
    config: EncounterConfig
    altitude_m: float
    controller: str
    """The tracking controller both UAVs fly (the one that flew, recorded in results)."""
    fixed_headings_rad: dict | None
    scene_graph: SceneGraph | None
    visualizer: MeshcatVisualizer | None

    def decision_systems(self) -> list:
        """The DecisionSystems of the diagram, A first."""
        return [self.driver[k] for k in KEYS if self.drivers[k] == "decision"]

    def SetEncounter(self, root_context, *, encounter: Encounter, detection_range_m: float,
                     observations: dict | None = None, policy=None) -> dict:
        """Put one encounter into ``root_context`` and return each UAV's frame heading.

        Sets time 0, both plants on their nominal lines in trim, no decisions, empty logs.
        ``encounter`` is the world placement at time 0; ``detection_range_m`` is the decision
        systems' range and ORCA's neighbour distance; ``observations`` maps "a"/"b" to an
        :class:`drake_ca.systems.decision.ObservationModel` (default perfect); ``policy``
        replaces the decision systems' policy (None keeps it).

        Raises:
            ValueError: a fixed-heading diagram given an encounter with other headings.
        """
        check_range("detection_range_m", detection_range_m, 0.0, math.inf, low_open=True)
        root_context.SetTime(0.0)
        world_headings = encounter_headings(encounter)
        observations = observations or {}
        headings = {}
        for key, p0, v in (("a", encounter.p_a, encounter.v_a), ("b", encounter.p_b, encounter.v_b)):
            h = world_headings[key]
            if self.fixed_headings_rad is not None:
                fixed = self.fixed_headings_rad[key]
                if abs(math.remainder(h - fixed, 2 * math.pi)) > HEADING_TOLERANCE_RAD:
                    raise ValueError(f"heading_{key}={math.degrees(h)!r} deg; this diagram was "
                                     f"built for {math.degrees(fixed)!r} deg")
                h = 0.0  # the world frame itself
            headings[key] = h
            if self.frame[key] is not None:
                self.frame[key].SetHeading(self.frame[key].GetMyMutableContextFromRoot(root_context), h)
            world = straight_plan(p0, v)
            source = self.uav[key].source
            source.SetPlan(source.GetMyMutableContextFromRoot(root_context),
                           straight_plan(p0, v, heading_rad=h))
            driver = self.driver.get(key)
            if self.drivers[key] == "decision":
                driver.SetEncounter(driver.GetMyMutableContextFromRoot(root_context),
                                    nominal_plan=world, detection_range_m=detection_range_m,
                                    observation=observations.get(key), policy=policy,
                                    frame_heading_rad=h)
            elif self.drivers[key] == "orca":
                driver.SetEncounter(driver.GetMyMutableContextFromRoot(root_context),
                                    nominal_plan=world, neighbor_distance_m=detection_range_m,
                                    frame_heading_rad=h)
            self.uav[key].SetStateOnReference(root_context)
            for log in (self.logger[key], self.reference_logger[key]):
                log.FindMutableLog(root_context).Clear()
        return headings


def MakeEncounterDiagram(
    *, drivers=("decision", "decision"), policy=None,
    vehicle: VehicleConfig = VehicleConfig(),  # noqa: B008 (frozen)
    encounter_config: EncounterConfig | None = None,
    gains: ControllerGains = ControllerGains(),  # noqa: B008 (frozen)
    controller: str = DEFAULT_CONTROLLER, altitude_m: float = DEFAULT_ALTITUDE_M,
    decision_period_s: float = 0.01, decision_trigger: str = "external",
    orca: OrcaConfig | None = None, fixed_headings_rad: dict | None = None, meshcat=None,
) -> tuple[Diagram, EncounterHandles]:
    """Build the two-UAV encounter diagram (see the module docstring).

    Args:
        drivers: ``(driver_a, driver_b)``, each in :data:`DRIVERS`.
        policy: Batch policy or single-policy callable of the decision systems (replaceable
            per encounter); required when a driver is ``"decision"``.
        vehicle: Vehicle parameters of both UAVs.
        encounter_config: Timing, thresholds and network input bounds (default from
            ``vehicle``).
        gains: Gains of the ``pd`` controller.
        controller: ``"pd"`` or ``"flatness"``: the tracking controller of both UAVs.
        altitude_m: Cruise altitude of both UAVs.
        decision_period_s: Sensor report period of the decision systems.
        decision_trigger: When decision systems check: ``"external"`` (each report a forced
            event, run by :func:`drake_ca.sim.flight.fly`), ``"witness"`` (perfect sensing, exact
            trigger instant), ``"periodic"``, or ``"auto"`` (witness).
        orca: :class:`drake_ca.core.orca_rule.OrcaConfig` of ``"orca"`` UAVs.
        fixed_headings_rad: None (each UAV in its own frame), or the world headings the
            noses are built for (world frame; module docstring).
        meshcat: A Meshcat instance: add airframe geometry and a visualizer (replays).

    Raises:
        ValueError: an unknown driver, trigger or controller, no callable policy, or a ``vc``
            config whose ``altitude_band_m`` is not in (0, altitude_m).
    """
    drivers = dict(zip(KEYS, drivers, strict=True))
    for key, mode in drivers.items():
        if mode not in DRIVERS:
            raise ValueError(f"driver_{key}={mode!r} is not allowed; use one of {DRIVERS}")
    if decision_trigger not in TRIGGERS:
        raise ValueError(f"decision_trigger={decision_trigger!r}; use one of {TRIGGERS}")
    check_controller(controller)
    if "decision" in drivers.values() and (policy is None or not callable(policy)):
        raise ValueError(f"policy={policy!r} is not callable")
    if fixed_headings_rad is not None:
        fixed_headings_rad = {k: float(fixed_headings_rad[k]) for k in KEYS}
    config = encounter_config or EncounterConfig(vehicle=vehicle)
    check_altitude_band(config, altitude_m)
    orca = orca or OrcaConfig()
    builder = DiagramBuilder()
    scene_graph = builder.AddSystem(SceneGraph()) if meshcat is not None else None
    start = straight_plan(np.zeros(2), np.array([config.speed_m_s, 0.0]))
    uav, uav_diagram, frame, driver, logger, ref_logger, world = {}, {}, {}, {}, {}, {}, {}
    per_step = {TriggerType.kForced, TriggerType.kPerStep}
    for key, mode in drivers.items():
        heading = 0.0 if fixed_headings_rad is None else fixed_headings_rad[key]
        diagram, handles = MakeUavDiagram(
            name=f"uav_{key}", plan_input=mode != "straight", vehicle=vehicle, gains=gains,
            initial_plan=start, altitude_m=altitude_m, controller=controller,
            yaw_reference_rad=yaw_reference_for_heading(heading))
        uav_diagram[key] = builder.AddSystem(diagram)
        uav[key] = handles
        if fixed_headings_rad is None:
            frame[key] = builder.AddNamedSystem(f"uav_{key}_frame", FrameToWorld())
            builder.Connect(uav_diagram[key].GetOutputPort("state"), frame[key].get_input_port(0))
            world[key] = frame[key].get_output_port(0)
        else:  # the world frame itself: no rotation, so no Python call per witness evaluation
            frame[key] = None
            world[key] = uav_diagram[key].GetOutputPort("state")
        if mode == "decision":
            driver[key] = builder.AddNamedSystem(f"uav_{key}_decision", DecisionSystem(
                nominal_plan=start, detection_range_m=config.r_max_m, policy=policy,
                config=config, period_s=decision_period_s, trigger=decision_trigger,
                altitude_m=altitude_m))
        elif mode == "orca":
            driver[key] = builder.AddNamedSystem(f"uav_{key}_orca", OrcaReference(
                nominal=start, neighbor_distance_m=config.r_max_m, orca=orca,
                radius_m=orca.radius_scale * config.collision_distance_m))
        logger[key] = LogVectorOutput(uav_diagram[key].GetOutputPort("state"), builder, per_step)
        logger[key].set_name(f"uav_{key}_log")
        ref_logger[key] = LogVectorOutput(uav_diagram[key].GetOutputPort("reference"), builder,
                                          per_step)
        ref_logger[key].set_name(f"uav_{key}_reference_log")
        if scene_graph is not None:
            AirframeGeometry.AddToBuilder(builder, scene_graph=scene_graph,
                                          state_port=world[key],
                                          name=f"uav_{key}", vehicle=vehicle, style=STYLES[key])
    for key, peer in (("a", "b"), ("b", "a")):
        if key in driver:
            d = driver[key]
            builder.Connect(world[key], d.GetInputPort("own_state"))
            builder.Connect(world[peer], d.GetInputPort("peer_state"))
            builder.Connect(d.GetOutputPort("plan"), uav_diagram[key].GetInputPort("plan"))
    visualizer = None
    if scene_graph is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat, MeshcatVisualizerParams(publish_period=1 / 30))
    diagram = builder.Build()
    diagram.set_name("encounter")
    return diagram, EncounterHandles(
        drivers=drivers, uav=uav, uav_diagram=uav_diagram, frame=frame, driver=driver,
        logger=logger, reference_logger=ref_logger, config=config, altitude_m=float(altitude_m),
        controller=controller, fixed_headings_rad=fixed_headings_rad, scene_graph=scene_graph,
        visualizer=visualizer)


def logged_states(logger: VectorLogSink, root_context) -> tuple[np.ndarray, np.ndarray]:
    """``(times (N,), states (N, n))`` of one logger."""
    log = logger.FindLog(root_context)
    return np.asarray(log.sample_times()), np.asarray(log.data()).T


__all__ = ["DEFAULT_LEAD_TIME_S", "DEFAULT_LOG_PERIOD_S", "DRIVERS", "EncounterHandles",
           "FrameToWorld", "MakeEncounterDiagram", "encounter_headings", "logged_states"]
