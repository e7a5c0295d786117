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

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams, SceneGraph
from pydrake.systems.framework import Diagram, DiagramBuilder, TriggerType
from pydrake.systems.primitives import LogVectorOutput, VectorLogSink
from pydrake.trajectories import PiecewisePolynomial

from drake_ca.core.config import EncounterConfig, VehicleConfig
from drake_ca.core.encounter import Encounter, check_angle, standard_encounter
from drake_ca.core.errors import check_range
from drake_ca.systems.controller import ControllerGains
from drake_ca.systems.decision import DecisionSystem, ObservationModel
from drake_ca.systems.geometry import AirframeGeometry, AirframeStyle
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


__all__ = ["EncounterHandles", "MakeEncounterDiagram", "UavHandles", "logged_states",
           "nominal_plan"]
