"""A world of UAVs in one diagram: one factory, one driver per UAV, built once and reused.

:func:`MakeWorldDiagram` takes a list of :class:`UavSpec` (a name, a driver, the peers it
senses) and adds, per UAV, its sub-diagram (:func:`drake_ca.systems.uav.MakeUavDiagram`: plan
source, controller, rotor limits, plant) named ``uav_{name}``, a :class:`FrameToWorld` (its state
in the world) and a *driver* that chooses its plan from what it sees (:data:`DRIVERS`):

* ``"decision"``: the UAV's avoidance pipeline (:mod:`drake_ca.systems.pipeline`: sensor,
  estimator, decision and, with ``monitors``, a monitor), sensing its listed peers;
* ``"orca"``: :class:`drake_ca.systems.orca_reference.OrcaReference` (the ORCA baseline, against
  every listed peer within its neighbour distance: the two-agent rule for one peer, RVO2's
  linear program for more);
* ``"straight"``: no driver; the UAV flies its nominal line (a peer that does not cooperate).

Vehicles. Every UAV is the world's ``vehicle`` and flies the world's ``encounter_config`` unless
its :class:`UavSpec` gives its own (``vehicle``, ``encounter_config``, ``policy``): then its plant,
controller, airframe, placeholder plan and decision pipeline (or ORCA radius) are its own
(:meth:`UavSpec.resolved`), so different UAVs meet in one world. Without an override the diagram
is the one the world's settings alone build.

The two-UAV encounter is the case n = 2 (:func:`MakeEncounterDiagram`: UAVs ``"a"`` and ``"b"``,
each sensing the other). Drivers see world states (the frames' outputs; a fixed-heading diagram
has no frames, its UAVs fly the world frame) and drive their own UAV's ``plan`` input. Nothing
per encounter is fixed at construction: placements, detection range, observation models and the
policy are written into a context by :meth:`WorldHandles.SetWorld` (or
:meth:`WorldHandles.SetEncounter`), so one diagram flies many encounters (reset the context, set
the encounter, fly: :func:`drake_ca.sim.flight.fly`).

Frames. With ``world_frame=False`` (the default) each UAV flies in its own frame, the
world rotated about z by its heading, with the yaw reference of heading 0 fixed when its
controller is built: the nose is along the heading in every encounter, and gravity along z
makes the physics in that frame the physics in the world. With ``world_frame=True`` every UAV
flies in the world frame (no frame system, so no Python call per witness evaluation), and
:meth:`WorldHandles.SetWorld` writes each UAV's yaw reference, its nose along its nominal plan's
heading, into the context (:meth:`drake_ca.systems.uav.UavHandles.SetYawReference`): one
world-frame diagram too flies any placement, and flies it bit for bit as one built for it (e.g.
:func:`drake_ca.sim.simulation.simulate`, whose numbers are those of the world-frame model).

Logging: per-step loggers record each UAV's state and reference after every integrator step
(C++ loggers: no Python call, no forced step boundary), which is what
:func:`drake_ca.sim.flight.fly` measures.
"""

from __future__ import annotations

import colorsys
import math
from dataclasses import dataclass, replace

import numpy as np
from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams, SceneGraph
from pydrake.systems.framework import Diagram, DiagramBuilder, TriggerType
from pydrake.systems.primitives import LogVectorOutput, VectorLogSink

from drake_ca.core.airframe import yaw_reference_for_heading
from drake_ca.core.config import EncounterConfig, VehicleConfig
from drake_ca.core.encounter import Encounter
from drake_ca.core.errors import check_range
from drake_ca.core.family import family_of
from drake_ca.core.orca_rule import OrcaConfig
from drake_ca.systems.controller import ControllerGains
from drake_ca.systems.events import check_trigger
from drake_ca.systems.geometry import AirframeGeometry, AirframeStyle
from drake_ca.systems.orca_reference import OrcaReference
from drake_ca.systems.pipeline import AddUavPipelineToBuilder
from drake_ca.systems.trajectory import straight_plan
from drake_ca.systems.uav import (
    DEFAULT_ALTITUDE_M,
    DEFAULT_CONTROLLER,
    MakeUavDiagram,
    check_controller,
    heading_of_plan,
)
from drake_ca.systems.world_frame import FrameToWorld

DEFAULT_LOG_PERIOD_S = 0.05
"""Largest integrator step (and so the largest gap between logged samples) when flying."""
DEFAULT_LEAD_TIME_S = 1.0
"""Nominal flight before the UAVs reach the detection-range placement."""
DRIVERS = ("decision", "orca", "straight")
"""What chooses a UAV's plan (module docstring)."""
KEYS = ("a", "b")
STYLES = {
    "a": AirframeStyle(body_rgba=(0.1, 0.3, 0.9, 1.0)),
    "b": AirframeStyle(body_rgba=(0.9, 0.15, 0.1, 1.0)),
}


def encounter_headings(encounter: Encounter) -> dict:
    """World heading (rad, from +x, counter-clockwise) of each UAV's velocity."""
    return {key: math.atan2(float(v[1]), float(v[0]))
            for key, v in (("a", encounter.v_a), ("b", encounter.v_b))}


@dataclass(frozen=True)
class UavSpec:
    """One UAV of a world: its name, what drives its plan (:data:`DRIVERS`) and the peers it senses
    (names of other UAVs; the decision acts on the one of them it finds the threat,
    :mod:`drake_ca.systems.decision`; ORCA on all of them)."""

    name: str
    driver: str = "decision"
    peers: tuple = ()
    controller: str = ""
    """Its tracking controller (``"pd"`` or ``"flatness"``); empty: the world's."""
    vehicle: VehicleConfig | None = None
    """Its vehicle (plant, controller, airframe); None: its ``encounter_config``'s, else the world's."""
    encounter_config: EncounterConfig | None = None
    """Its decision pipeline's configuration (the model file's of its vehicle); None: the world's
    with its ``vehicle``, if given."""
    policy: object = None
    """Its decision pipeline's policy; None: the world's."""

    def resolved(self, vehicle: VehicleConfig, config: EncounterConfig) -> tuple:
        """``(vehicle, encounter config)`` this UAV flies in a world of ``vehicle`` and ``config``.

        Raises:
            ValueError: a ``vehicle`` other than its ``encounter_config``'s.
        """
        own = self.encounter_config
        if own is not None and self.vehicle is not None and self.vehicle != own.vehicle:
            raise ValueError(f"{self.name}: vehicle differs from encounter_config.vehicle; give it in one of them")
        if own is not None:
            return own.vehicle, own
        if self.vehicle is not None:
            return self.vehicle, replace(config, vehicle=self.vehicle)
        return vehicle, config


@dataclass(frozen=True)
class WorldHandles:
    """Systems of the world diagram (dicts keyed by UAV name, in :attr:`names` order)."""

    names: tuple
    peers: dict
    """Each UAV's sensed peers, by name."""
    drivers: dict
    """What drives each UAV (:data:`DRIVERS`)."""
    uav: dict
    uav_diagram: dict
    frame: dict
    """Each UAV's :class:`FrameToWorld` (None in a fixed-heading, world-frame diagram)."""
    driver: dict
    """Each UAV's :class:`drake_ca.systems.pipeline.PipelineHandles` (``"decision"``) or
    :class:`drake_ca.systems.orca_reference.OrcaReference` (``"orca"``); absent for ``"straight"``."""
    logger: dict
    reference_logger: dict
    config: EncounterConfig
    """The world's configuration (every UAV's whose :class:`UavSpec` overrides none)."""
    altitude_m: float
    controller: str
    """The world's tracking controller: every UAV's whose :class:`UavSpec` names none (the one
    that flew, recorded in results; :attr:`controllers` has each UAV's)."""
    controllers: dict
    world_frame: bool
    """Every UAV flies the world frame (:attr:`frame` is None; :meth:`SetWorld` sets its nose)."""
    scene_graph: SceneGraph | None
    visualizer: MeshcatVisualizer | None
    configs: dict
    """Each UAV's encounter configuration (:meth:`UavSpec.resolved`), by name; a pair's d_col is
    of both its vehicles (:func:`drake_ca.core.config.pair_collision_distance_m`)."""
    vehicles: dict
    """Each UAV's vehicle (its plant), by name."""

    def pipelines(self) -> dict:
        """The decision pipelines of the world, by UAV name."""
        return {k: self.driver[k] for k in self.names if self.drivers[k] == "decision"}

    def SetWorld(self, root_context, *, placements: dict, detection_range_m: float | dict,
                 observations: dict | None = None, policy=None) -> dict:
        """Put one world into ``root_context`` and return each UAV's frame heading.

        Sets time 0, every plant on its nominal line ``p0 + v t`` in trim, no decisions, empty
        logs. ``placements`` maps every UAV's name to ``(p0, v)`` (world x-y at time 0);
        ``detection_range_m`` is the decision pipelines' range and ORCA's neighbour distance (a
        dict: each UAV's own, by name);
        ``observations`` maps names to a :class:`drake_ca.core.sensing.ObservationModel` (default
        perfect, decide-once); ``policy`` replaces the decision pipelines' policy (None keeps
        each one's; a dict replaces those of the UAVs it names).

        In a world-frame diagram each UAV's yaw reference is set for the heading of its nominal
        plan (:func:`drake_ca.systems.uav.heading_of_plan`) and its frame heading is 0.

        Raises:
            ValueError: a missing placement or detection range, or a range not in (0, inf).
        """
        own = isinstance(detection_range_m, dict)
        ranges = detection_range_m if own else dict.fromkeys(self.names, detection_range_m)
        for key in self.names:
            check_range(f"detection_range_m_{key}" if own else "detection_range_m", ranges.get(key, math.nan),
                        0.0, math.inf, low_open=True)
        missing = [k for k in self.names if k not in placements]
        if missing:
            raise ValueError(f"placements: no placement for UAV {missing[0]!r}")
        root_context.SetTime(0.0)
        observations = observations or {}
        headings = {}
        for key in self.names:
            p0, v = (np.asarray(x, dtype=float) for x in placements[key])
            h = math.atan2(float(v[1]), float(v[0]))
            world = straight_plan(p0, v)
            if self.world_frame:  # the world frame itself, the nose along the plan
                self.uav[key].SetYawReference(root_context, yaw_reference_for_heading(heading_of_plan(world)))
                h = 0.0
            headings[key] = h
            if self.frame[key] is not None:
                self.frame[key].SetHeading(self.frame[key].GetMyMutableContextFromRoot(root_context), h)
            source = self.uav[key].source
            source.SetPlan(source.GetMyMutableContextFromRoot(root_context), straight_plan(p0, v, heading_rad=h))
            driver = self.driver.get(key)
            if self.drivers[key] == "decision":
                own_policy = policy.get(key) if isinstance(policy, dict) else policy
                driver.SetEncounter(root_context, nominal_plan=world, detection_range_m=ranges[key],
                                    observation=observations.get(key), policy=own_policy, frame_heading_rad=h,
                                    broadcasts=[_broadcast(self, p, observations) for p in self.peers[key]])
            elif self.drivers[key] == "orca":
                driver.SetEncounter(driver.GetMyMutableContextFromRoot(root_context),
                                    nominal_plan=world, neighbor_distance_m=ranges[key],
                                    frame_heading_rad=h)
            self.uav[key].SetStateOnReference(root_context)
            for log in (self.logger[key], self.reference_logger[key]):
                log.FindMutableLog(root_context).Clear()
        return headings

    def SetEncounter(self, root_context, *, encounter: Encounter, detection_range_m: float | dict,
                     observations: dict | None = None, policy=None) -> dict:
        """:meth:`SetWorld` for the two UAVs ``"a"`` and ``"b"`` of ``encounter`` (time-0 placement)."""
        return self.SetWorld(root_context, placements={"a": (encounter.p_a, encounter.v_a),
                                                       "b": (encounter.p_b, encounter.v_b)},
                             detection_range_m=detection_range_m, observations=observations, policy=policy)


def _broadcast(handles: WorldHandles, name: str, observations: dict):
    """UAV ``name``'s Remote ID broadcast ``(identity, first message time)``, or None: only a
    UAV that runs the pipeline with ``broadcast_id`` broadcasts (a straight or ORCA peer is
    treated as unequipped)."""
    obs = observations.get(name)
    if handles.drivers[name] != "decision" or obs is None or obs.protocol.coordination != "broadcast_id":
        return None
    return (obs.protocol.identity, obs.protocol.id_phase_s)


def MakeWorldDiagram(
    uavs, *, policy=None,
    vehicle: VehicleConfig = VehicleConfig(),  # noqa: B008 (frozen)
    encounter_config: EncounterConfig | None = None,
    gains: ControllerGains = ControllerGains(),  # noqa: B008 (frozen)
    controller: str = DEFAULT_CONTROLLER, altitude_m: float = DEFAULT_ALTITUDE_M,
    decision_period_s: float = 0.01, decision_trigger: str = "external",
    orca: OrcaConfig | None = None, world_frame: bool = False, meshcat=None,
    monitors: bool = False, perfect: bool = True,
) -> tuple[Diagram, WorldHandles]:
    """Build the diagram of a world of UAVs (see the module docstring).

    Args:
        uavs: :class:`UavSpec` of every UAV (at least 2, unique names; each senses >= 1 peer
            unless it flies ``"straight"``).
        policy: Batch policy or single-policy callable of the decision pipelines (replaceable
            per encounter); required when a decision UAV's :class:`UavSpec` gives none.
        vehicle: Vehicle parameters of every UAV whose :class:`UavSpec` gives none.
        encounter_config: Timing, thresholds and network input bounds (default from ``vehicle``),
            of every UAV whose :class:`UavSpec` gives none (:meth:`UavSpec.resolved`).
        gains: Gains of the ``pd`` controller.
        controller: ``"pd"`` or ``"flatness"``: the tracking controller of every UAV.
        altitude_m: Cruise altitude of every UAV.
        decision_period_s: Sensor report period of the decision pipelines.
        decision_trigger: When the pipelines check (:mod:`drake_ca.systems.events`).
        orca: :class:`drake_ca.core.orca_rule.OrcaConfig` of ``"orca"`` UAVs.
        world_frame: Every UAV in the world frame, its nose set per placement (module
            docstring); False: each UAV in its own frame.
        meshcat: A Meshcat instance: add airframe geometry and a visualizer (replays).
        monitors: Give the decision pipelines a monitor (a family that has one).
        perfect: ``decision_trigger="auto"`` resolves to the witness for perfect sensing.

    Raises:
        ValueError: fewer than 2 UAVs, a repeated name, an unknown driver, trigger, peer or
            controller, no callable policy, a UAV's vehicle other than its encounter
            config's, or a ``vc`` band not in (0, altitude_m).
    """
    uavs = [u if isinstance(u, UavSpec) else UavSpec(*u) for u in uavs]
    names = tuple(u.name for u in uavs)
    if len(uavs) < 2:
        raise ValueError(f"uavs: {len(uavs)} given; a world needs at least 2 UAVs")
    if len(set(names)) != len(names):
        raise ValueError(f"uavs: the names {names!r} repeat one")
    for u in uavs:
        if u.driver not in DRIVERS:
            raise ValueError(f"driver_{u.name}={u.driver!r} is not allowed; use one of {DRIVERS}")
        for p in u.peers:
            if p not in names or p == u.name:
                raise ValueError(f"{u.name}.peers: {p!r} is not another UAV of {names!r}")
        if u.driver != "straight" and not u.peers:
            raise ValueError(f"{u.name}.peers: a {u.driver!r} UAV senses at least one peer")
        if u.controller:
            check_controller(u.controller)
    check_trigger(decision_trigger, name="decision_trigger")
    check_controller(controller)
    drivers = {u.name: u.driver for u in uavs}
    policies = {u.name: u.policy if u.policy is not None else policy for u in uavs}
    for u in uavs:
        if u.driver == "decision" and (policies[u.name] is None or not callable(policies[u.name])):
            raise ValueError(f"policy={policies[u.name]!r} is not callable")
    config = encounter_config or EncounterConfig(vehicle=vehicle)
    family_of(config).check_altitude(config, altitude_m)
    vehicles, configs = {}, {}
    for u in uavs:
        vehicles[u.name], configs[u.name] = u.resolved(vehicle, config)
        if configs[u.name] is not config:
            family_of(configs[u.name]).check_altitude(configs[u.name], altitude_m)
    orca = orca or OrcaConfig()
    builder = DiagramBuilder()
    scene_graph = builder.AddSystem(SceneGraph()) if meshcat is not None else None
    uav, uav_diagram, frame, driver, logger, ref_logger, world = {}, {}, {}, {}, {}, {}, {}
    per_step = {TriggerType.kForced, TriggerType.kPerStep}
    for i, u in enumerate(uavs):
        key, mode, own = u.name, u.driver, configs[u.name]
        start = straight_plan(np.zeros(2), np.array([own.speed_m_s, 0.0]))  # a placeholder
        diagram, handles = MakeUavDiagram(
            name=f"uav_{key}", plan_input=mode != "straight", vehicle=vehicles[key], gains=gains,
            initial_plan=start, altitude_m=altitude_m, controller=u.controller or controller,
            yaw_reference_rad=yaw_reference_for_heading(0.0))
        uav_diagram[key] = builder.AddSystem(diagram)
        uav[key] = handles
        if not world_frame:
            frame[key] = builder.AddNamedSystem(f"uav_{key}_frame", FrameToWorld())
            builder.Connect(uav_diagram[key].GetOutputPort("state"), frame[key].get_input_port(0))
            world[key] = frame[key].get_output_port(0)
        else:  # the world frame itself: no rotation, so no Python call per witness evaluation
            frame[key] = None
            world[key] = uav_diagram[key].GetOutputPort("state")
        if mode == "decision":
            driver[key] = AddUavPipelineToBuilder(
                builder, name=f"uav_{key}", config=own, policy=policies[key], altitude_m=altitude_m,
                nominal_plan=start, num_peers=len(u.peers), period_s=decision_period_s,
                trigger=decision_trigger, monitor=monitors, perfect=perfect)
        elif mode == "orca":
            driver[key] = builder.AddNamedSystem(f"uav_{key}_orca", OrcaReference(
                nominal=start, neighbor_distance_m=own.r_max_m, orca=orca,
                radius_m=orca.radius_scale * own.collision_distance_m, num_peers=len(u.peers)))
        logger[key] = LogVectorOutput(uav_diagram[key].GetOutputPort("state"), builder, per_step)
        logger[key].set_name(f"uav_{key}_log")
        ref_logger[key] = LogVectorOutput(uav_diagram[key].GetOutputPort("reference"), builder, per_step)
        ref_logger[key].set_name(f"uav_{key}_reference_log")
        if scene_graph is not None:
            AirframeGeometry.AddToBuilder(builder, scene_graph=scene_graph, state_port=world[key],
                                          name=f"uav_{key}", vehicle=vehicles[key], style=uav_style(key, i))
    for u in uavs:
        key = u.name
        if drivers[key] == "decision":
            d = driver[key]
            for port in d.own_state_ports:
                builder.Connect(world[key], port)
            for peer, port in zip(u.peers, d.peer_state_ports, strict=True):
                builder.Connect(world[peer], port)
            builder.Connect(d.plan_port, uav_diagram[key].GetInputPort("plan"))
        elif drivers[key] == "orca":
            d = driver[key]
            builder.Connect(world[key], d.GetInputPort("own_state"))
            for i, peer in enumerate(u.peers):
                builder.Connect(world[peer], d.GetInputPort("peer_state" if i == 0 else f"peer_state_{i}"))
            builder.Connect(d.GetOutputPort("plan"), uav_diagram[key].GetInputPort("plan"))
    visualizer = None
    if scene_graph is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat, MeshcatVisualizerParams(publish_period=1 / 30))
    diagram = builder.Build()
    diagram.set_name("world")
    return diagram, WorldHandles(
        names=names, peers={u.name: tuple(u.peers) for u in uavs}, drivers=drivers, uav=uav,
        uav_diagram=uav_diagram, frame=frame, driver=driver, logger=logger, reference_logger=ref_logger,
        config=config, altitude_m=float(altitude_m), controller=controller,
        controllers={u.name: u.controller or controller for u in uavs}, world_frame=bool(world_frame),
        scene_graph=scene_graph, visualizer=visualizer, configs=configs, vehicles=vehicles)


def MakeEncounterDiagram(*, drivers=("decision", "decision"), world_frame: bool = False,
                         controllers=("", ""), overrides=({}, {}), **kwargs) -> tuple[Diagram, WorldHandles]:
    """:func:`MakeWorldDiagram` of the two-UAV encounter: ``"a"`` and ``"b"``, each sensing the
    other, driven by ``drivers``, each flying its entry of ``controllers`` (empty: the world's
    ``controller``) and of ``overrides`` (its own :class:`UavSpec` ``vehicle``,
    ``encounter_config`` and ``policy``, a dict; other keyword arguments as
    :func:`MakeWorldDiagram`'s)."""
    if len(drivers) != 2 or len(controllers) != 2 or len(overrides) != 2:
        raise ValueError(f"drivers={drivers!r}, controllers={controllers!r}, {len(overrides)} overrides; "
                         "an encounter has 2 UAVs")
    uavs = [UavSpec(k, d, (p,), c, **o)
            for k, d, p, c, o in zip(KEYS, drivers, ("b", "a"), controllers, overrides, strict=True)]
    return MakeWorldDiagram(uavs, world_frame=world_frame, **kwargs)


def uav_style(key: str, index: int) -> AirframeStyle:
    """The airframe style of UAV ``key``, the ``index``-th of its world: A's blue and B's red,
    then a colour wheel for the other UAVs (replays draw their paths in the same colour)."""
    if key in STYLES:
        return STYLES[key]
    hue = (0.13 * index) % 1.0
    r, g, b = colorsys.hsv_to_rgb(hue, 0.8, 0.9)
    return AirframeStyle(body_rgba=(r, g, b, 1.0))


def logged_states(logger: VectorLogSink, root_context) -> tuple[np.ndarray, np.ndarray]:
    """``(times (N,), states (N, n))`` of one logger."""
    log = logger.FindLog(root_context)
    return np.asarray(log.sample_times()), np.asarray(log.data()).T


__all__ = ["DEFAULT_LEAD_TIME_S", "DEFAULT_LOG_PERIOD_S", "DRIVERS", "FrameToWorld", "MakeEncounterDiagram",
           "MakeWorldDiagram", "UavSpec", "WorldHandles", "encounter_headings", "logged_states", "uav_style"]
