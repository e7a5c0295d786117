"""Two UAVs, each with its own decision system, in one diagram (no shared decision).

:func:`MakeEncounterDiagram` places UAV ``uav_a`` and ``uav_b`` (each a sub-diagram from
:func:`drake_ca.systems.MakeUavDiagram` with exported ports) on the standard encounter
(:func:`drake_ca.encounter.standard_encounter` at the detection range, moved back along their
lines by ``lead_time_s``, so both first fly their nominal lines), at the same altitude, with the
nose along the heading. ``{name}_decision`` sees its own state and only the peer's ``state``
output and drives its own ``plan`` input.

Logging (``log_trigger``): ``"periodic"`` logs each UAV's state at ``1 / log_period_s``;
a periodic publish forces an integrator step boundary at every sample (about a fifth of the
steps of a 20 s encounter at 20 Hz). ``"per_step"`` logs the state *and* the reference after
every integrator step instead (C++ loggers, no Python call, no forced step);
:func:`drake_ca.simulation.simulate` uses it with the step capped at ``log_period_s``.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass, field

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
from pydrake.trajectories import PiecewisePolynomial

from drake_ca.core.config import EncounterConfig, VehicleConfig
from drake_ca.core.encounter import Encounter, check_angle, standard_encounter
from drake_ca.core.errors import check_range
from drake_ca.systems.controller import ControllerGains
from drake_ca.systems.decision import DecisionSystem, ObservationModel, local_straight_plan
from drake_ca.systems.geometry import AirframeGeometry, AirframeStyle
from drake_ca.systems.plant import STATE_SIZE, yaw_reference_for_heading
from drake_ca.systems.trajectory import Plan
from drake_ca.systems.uav import DEFAULT_ALTITUDE_M, DEFAULT_CONTROLLER, MakeUavDiagram, UavHandles

DEFAULT_LOG_PERIOD_S = 0.05
"""Periodic logging period (20 Hz); ``simulate`` logs per step and caps the step at it."""
LOG_TRIGGERS = ("periodic", "per_step")
"""Values of ``log_trigger`` (see the module docstring)."""
DEFAULT_LEAD_TIME_S = 1.0
"""Nominal flight before the UAVs reach the detection-range placement."""
STYLES = {
    "a": AirframeStyle(body_rgba=(0.1, 0.3, 0.9, 1.0)),
    "b": AirframeStyle(body_rgba=(0.9, 0.15, 0.1, 1.0)),
}


@dataclass(frozen=True)
class EncounterHandles:
    """Systems of the encounter diagram (``uav`` / ``decision`` / ``logger`` keyed "a", "b")."""

    uav: dict
    uav_diagram: dict
    decision: dict
    logger: dict
    encounter: Encounter
    """Straight-flight states at simulation time 0 (the standard encounter moved back)."""
    lead_time_s: float
    detection_range_m: float
    altitude_m: float
    config: EncounterConfig
    scene_graph: SceneGraph | None
    visualizer: MeshcatVisualizer | None
    reference_logger: dict = field(default_factory=dict)
    """Per-step reference (9) loggers keyed "a", "b" (``log_trigger="per_step"`` only)."""

    def SetInitialState(self, root_context) -> None:
        """Put both plants on their nominal reference, in trim, at the context's time."""
        for key in ("a", "b"):
            self.uav[key].SetStateOnReference(root_context)


def nominal_plan(p0: np.ndarray, v: np.ndarray) -> Plan:
    """Straight flight from ``p0`` at ``v`` from t = 0 (the source extrapolates it beyond 1 s)."""
    ends = np.stack([p0, p0 + v], axis=1)
    return Plan(0, PiecewisePolynomial.FirstOrderHold([0.0, 1.0], ends))


def MakeEncounterDiagram(
    *, angle_deg: float, range_m: float, policy,
    vehicle: VehicleConfig = VehicleConfig(),  # noqa: B008 (frozen)
    encounter_config: EncounterConfig | None = None,
    gains: ControllerGains = ControllerGains(),  # noqa: B008 (frozen)
    meshcat=None, log_period_s: float = DEFAULT_LOG_PERIOD_S,
    detection_range_m: float | None = None, observation: ObservationModel | None = None,
    lead_time_s: float = DEFAULT_LEAD_TIME_S, altitude_m: float = DEFAULT_ALTITUDE_M,
    decision_period_s: float = 0.01, decision_trigger: str = "auto", swap: bool = False,
    log_trigger: str = "periodic", controller: str = DEFAULT_CONTROLLER,
) -> tuple[Diagram, EncounterHandles]:
    """Build the two-UAV encounter (see the module docstring).

    Args:
        angle_deg: Approach angle in (0, 180] (180 is head-on).
        range_m: Separation at the standard placement; also the detection range unless
            ``detection_range_m`` is given.
        policy: Batch policy or single-policy callable, used by both decision systems.
        swap: Put ``uav_a`` in the standard encounter's B slot and ``uav_b`` in A's (order test).
        observation: Noise and latency of each UAV's view of its peer (default perfect).
        log_trigger: ``"periodic"`` (state at ``1 / log_period_s``) or ``"per_step"`` (state
            and reference after every integrator step), see the module docstring.
        controller: ``"pd"`` (the paper's cascaded PD) or ``"flatness"`` (docs/systems.md).
    """
    check_angle(angle_deg)
    check_range("range_m", range_m, 0.0, math.inf, low_open=True)
    check_range("lead_time_s", lead_time_s, 0.0, math.inf)
    check_range("log_period_s", log_period_s, 0.0, math.inf, low_open=True)
    if log_trigger not in LOG_TRIGGERS:
        raise ValueError(f"log_trigger={log_trigger!r}; use one of {LOG_TRIGGERS}")
    config = encounter_config or EncounterConfig(vehicle=vehicle)
    r_det = float(range_m if detection_range_m is None else detection_range_m)
    check_range("detection_range_m", r_det, 0.0, math.inf, low_open=True)
    std = standard_encounter(angle_deg, range_m, speed_m_s=vehicle.cruise_speed_m_s)
    enc = std.at(-lead_time_s)
    if swap:
        enc = enc.swapped()
    starts = {"a": (enc.p_a, enc.v_a), "b": (enc.p_b, enc.v_b)}
    builder = DiagramBuilder()
    scene_graph = builder.AddSystem(SceneGraph()) if meshcat is not None else None
    uav, uav_diagram, decision, logger, reference_logger = {}, {}, {}, {}, {}
    plans = {k: nominal_plan(np.asarray(p, float), np.asarray(v, float))
             for k, (p, v) in starts.items()}
    for key in ("a", "b"):
        diagram, handles = MakeUavDiagram(name=f"uav_{key}", vehicle=vehicle, gains=gains,
                                          initial_plan=plans[key], altitude_m=altitude_m,
                                          controller=controller)
        uav_diagram[key] = builder.AddSystem(diagram)
        uav[key] = handles
        decision[key] = builder.AddNamedSystem(f"uav_{key}_decision", DecisionSystem(
            nominal_plan=plans[key], detection_range_m=r_det, policy=policy, config=config,
            observation=observation, period_s=decision_period_s, trigger=decision_trigger))
        if scene_graph is not None:
            AirframeGeometry.AddToBuilder(
                builder, scene_graph=scene_graph,
                state_port=uav_diagram[key].GetOutputPort("state"), name=f"uav_{key}",
                vehicle=vehicle, style=STYLES[key])
    for key, peer in (("a", "b"), ("b", "a")):
        d = decision[key]
        builder.Connect(uav_diagram[key].GetOutputPort("state"), d.GetInputPort("own_state"))
        builder.Connect(uav_diagram[peer].GetOutputPort("state"), d.GetInputPort("peer_state"))
        builder.Connect(d.GetOutputPort("plan"), uav_diagram[key].GetInputPort("plan"))
        if log_trigger == "periodic":
            log = LogVectorOutput(uav_diagram[key].GetOutputPort("state"), builder, log_period_s)
        else:
            per_step = {TriggerType.kForced, TriggerType.kPerStep}
            log = LogVectorOutput(uav_diagram[key].GetOutputPort("state"), builder, per_step)
            ref_log = LogVectorOutput(uav_diagram[key].GetOutputPort("reference"), builder,
                                      per_step)
            ref_log.set_name(f"uav_{key}_reference_log")
            reference_logger[key] = ref_log
        log.set_name(f"uav_{key}_log")
        logger[key] = log
    visualizer = None
    if scene_graph is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat, MeshcatVisualizerParams(publish_period=1 / 30))
    diagram = builder.Build()
    diagram.set_name("encounter")
    handles = EncounterHandles(
        uav=uav, uav_diagram=uav_diagram, decision=decision, logger=logger, encounter=enc,
        lead_time_s=float(lead_time_s), detection_range_m=r_det, altitude_m=float(altitude_m),
        config=config, scene_graph=scene_graph, visualizer=visualizer,
        reference_logger=reference_logger)
    return diagram, handles


def logged_states(logger: VectorLogSink, root_context) -> tuple[np.ndarray, np.ndarray]:
    """``(times (N,), states (N, 12))`` of one UAV's logger."""
    log = logger.FindLog(root_context)
    return np.asarray(log.sample_times()), np.asarray(log.data()).T


class FrameToWorld(LeafSystem):
    """A UAV's 12-state in its own frame (the world rotated by ``heading``) -> world frame.

    Rotation about z by the numeric parameter ``heading`` (rad): x-y position and velocity
    rotate, z and the roll, pitch and Euler-rate components are unchanged, and the yaw gains
    the heading (Drake's R = Rz(yaw) Ry(pitch) Rx(roll), so Rz(h) R has yaw + h). Gravity is
    along z, so the physics in the rotated frame is the physics in the world.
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


def rotate_xy(x: np.ndarray, heading_rad: float) -> np.ndarray:
    """Rows ``(..., 2)`` of a frame rotated by ``heading_rad``, expressed in the world."""
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    out = np.empty_like(np.asarray(x, dtype=float))
    out[..., 0] = c * x[..., 0] - s * x[..., 1]
    out[..., 1] = s * x[..., 0] + c * x[..., 1]
    return out


CAMPAIGN_MODES = ("decision", "orca", "straight")
"""What drives a UAV in :func:`MakeCampaignEncounterDiagram`."""


@dataclass(frozen=True)
class CampaignHandles:
    """Systems of the reusable encounter diagram (dicts keyed "a", "b")."""

    modes: dict
    uav: dict
    uav_diagram: dict
    frame: dict
    driver: dict
    """The DecisionSystem or OrcaReference of each UAV (absent for ``"straight"``)."""
    logger: dict
    reference_logger: dict
    config: EncounterConfig
    altitude_m: float
    controller: str

    def SetEncounter(self, root_context, *, encounter: Encounter, detection_range_m: float,
                     observations: dict | None = None, policy=None) -> dict:
        """Put one encounter into ``root_context`` (time 0, plants on their nominal lines in
        trim, no decisions, empty logs) and return the frame heading of each UAV.

        ``encounter`` is the world placement at time 0; each UAV flies in its own frame,
        rotated by its heading, so its nose-along-heading yaw is the diagram's constant one.
        ``detection_range_m`` is the decision systems' range and ORCA's neighbour distance.
        """
        root_context.SetTime(0.0)
        headings = {}
        observations = observations or {}
        for key, p0, v in (("a", encounter.p_a, encounter.v_a), ("b", encounter.p_b, encounter.v_b)):
            p0, v = np.asarray(p0, dtype=float), np.asarray(v, dtype=float)
            h = math.atan2(v[1], v[0])
            headings[key] = h
            self.frame[key].SetHeading(self.frame[key].GetMyMutableContextFromRoot(root_context), h)
            world = nominal_plan(p0, v)
            source = self.uav[key].source
            source.SetPlan(source.GetMyMutableContextFromRoot(root_context),
                           local_straight_plan(p0, v, h))
            driver = self.driver.get(key)
            if self.modes[key] == "decision":
                driver.SetEncounter(driver.GetMyMutableContextFromRoot(root_context),
                                    nominal_plan=world, detection_range_m=detection_range_m,
                                    observation=observations.get(key), policy=policy,
                                    frame_heading_rad=h)
            elif self.modes[key] == "orca":
                driver.SetEncounter(driver.GetMyMutableContextFromRoot(root_context),
                                    nominal_plan=world, neighbor_distance_m=detection_range_m,
                                    frame_heading_rad=h)
            self.uav[key].SetStateOnReference(root_context)
            for log in (self.logger[key], self.reference_logger[key]):
                log.FindMutableLog(root_context).Clear()
        return headings


def _accepts(function, name: str) -> bool:
    """Whether ``function`` takes keyword ``name`` (explicitly or through ``**kwargs``)."""
    params = inspect.signature(function).parameters
    return name in params or any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())


def MakeCampaignEncounterDiagram(
    *, policy=None, modes=("decision", "decision"),
    vehicle: VehicleConfig = VehicleConfig(),  # noqa: B008 (frozen)
    encounter_config: EncounterConfig | None = None,
    gains: ControllerGains = ControllerGains(),  # noqa: B008 (frozen)
    altitude_m: float = DEFAULT_ALTITUDE_M, decision_period_s: float = 0.01,
    orca=None, controller: str | None = None,
) -> tuple[Diagram, CampaignHandles]:
    """A two-UAV diagram built once and reused for many encounters (docs/campaign.md).

    Every per-encounter quantity (placement, detection range, observation models, policy) is
    set in the context by :meth:`CampaignHandles.SetEncounter`, never at construction. Each
    UAV flies in its own frame (the world rotated by its heading, :class:`FrameToWorld`), so
    its yaw reference, fixed when the controller is built, is the nose-along-heading yaw of
    every encounter. Decision systems use ``trigger="external"``: their sensor reports are
    forced events, run by :mod:`drake_ca.sim.campaign` until the decision.

    Args:
        policy: Batch policy of the decision systems (replaceable per encounter).
        modes: ``(mode_a, mode_b)``, each in :data:`CAMPAIGN_MODES`.
        orca: :class:`drake_ca.core.orca_rule.OrcaConfig` for ``"orca"`` UAVs.
        controller: Tracking controller, passed to :func:`MakeUavDiagram` when it takes one.
    """
    from drake_ca.core.orca_rule import OrcaConfig
    from drake_ca.systems.orca_reference import OrcaReference

    modes = dict(zip(("a", "b"), modes, strict=True))
    for key, mode in modes.items():
        if mode not in CAMPAIGN_MODES:
            raise ValueError(f"mode_{key}={mode!r} is not allowed; use one of {CAMPAIGN_MODES}")
    if "decision" in modes.values() and (policy is None or not callable(policy)):
        raise ValueError(f"policy={policy!r} is not callable")
    config = encounter_config or EncounterConfig(vehicle=vehicle)
    orca = orca or OrcaConfig()
    builder = DiagramBuilder()
    start = local_straight_plan(np.zeros(2), np.array([config.speed_m_s, 0.0]), 0.0)
    yaw = yaw_reference_for_heading(0.0)
    uav_kwargs = dict(vehicle=vehicle, gains=gains, initial_plan=start, altitude_m=altitude_m,
                      yaw_reference_rad=yaw)
    if controller is not None and _accepts(MakeUavDiagram, "controller"):
        uav_kwargs["controller"] = controller
    uav, uav_diagram, frame, driver, logger, ref_logger = {}, {}, {}, {}, {}, {}
    per_step = {TriggerType.kForced, TriggerType.kPerStep}
    for key, mode in modes.items():
        diagram, handles = MakeUavDiagram(name=f"uav_{key}", plan_input=mode != "straight",
                                          **uav_kwargs)
        uav_diagram[key] = builder.AddSystem(diagram)
        uav[key] = handles
        frame[key] = builder.AddNamedSystem(f"uav_{key}_frame", FrameToWorld())
        builder.Connect(uav_diagram[key].GetOutputPort("state"), frame[key].get_input_port(0))
        if mode == "decision":
            driver[key] = builder.AddNamedSystem(f"uav_{key}_decision", DecisionSystem(
                nominal_plan=start, detection_range_m=config.r_max_m, policy=policy,
                config=config, period_s=decision_period_s, trigger="external"))
        elif mode == "orca":
            driver[key] = builder.AddNamedSystem(f"uav_{key}_orca", OrcaReference(
                nominal=start, neighbor_distance_m=config.r_max_m, orca=orca,
                radius_m=orca.radius_scale * config.collision_distance_m))
        logger[key] = LogVectorOutput(uav_diagram[key].GetOutputPort("state"), builder, per_step)
        logger[key].set_name(f"uav_{key}_log")
        ref_logger[key] = LogVectorOutput(uav_diagram[key].GetOutputPort("reference"), builder,
                                          per_step)
        ref_logger[key].set_name(f"uav_{key}_reference_log")
    for key, peer in (("a", "b"), ("b", "a")):
        if key in driver:
            d = driver[key]
            builder.Connect(frame[key].get_output_port(0), d.GetInputPort("own_state"))
            builder.Connect(frame[peer].get_output_port(0), d.GetInputPort("peer_state"))
            builder.Connect(d.GetOutputPort("plan"), uav_diagram[key].GetInputPort("plan"))
    diagram = builder.Build()
    diagram.set_name("campaign_encounter")
    return diagram, CampaignHandles(
        modes=modes, uav=uav, uav_diagram=uav_diagram, frame=frame, driver=driver, logger=logger,
        reference_logger=ref_logger, config=config, altitude_m=float(altitude_m),
        controller=str(uav_kwargs.get("controller", "pd")))


__all__ = ["CAMPAIGN_MODES", "CampaignHandles", "EncounterHandles", "FrameToWorld",
           "MakeCampaignEncounterDiagram", "MakeEncounterDiagram", "UavHandles", "logged_states",
           "nominal_plan", "rotate_xy"]
