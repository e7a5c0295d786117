"""One UAV's avoidance pipeline: sensor -> estimator -> decision [-> monitor] -> its plan input.

:func:`AddUavPipelineToBuilder` adds :class:`drake_ca.systems.peer_sensor.PeerSensor`,
:class:`drake_ca.systems.track_estimator.TrackEstimator`,
:class:`drake_ca.systems.decision.DecisionSystem` and, for a family that has one and when asked,
:class:`drake_ca.systems.monitor.Monitor` (named ``{name}_sensor``, ``{name}_estimator``,
``{name}_decision``, ``{name}_monitor``), wires them through their named ports and returns
:class:`PipelineHandles`: the ports to connect (the own and peer states in, the plan out) and
the per-encounter operations (:meth:`PipelineHandles.SetEncounter`, the records, whether it still
needs reports). Without a monitor it is the paper's decide-once. :func:`MakeUavPipelineDiagram`
wraps one pipeline in a diagram of its own.
"""

from __future__ import annotations

from dataclasses import dataclass

from pydrake.systems.framework import DiagramBuilder

from drake_ca.core.config import EncounterConfig
from drake_ca.core.estimation import make_estimator
from drake_ca.core.family import family_of
from drake_ca.core.sensing import ObservationModel
from drake_ca.systems.decision import DecisionSystem
from drake_ca.systems.decision_state import DecisionRecord
from drake_ca.systems.events import resolve_trigger
from drake_ca.systems.monitor import Monitor
from drake_ca.systems.peer_sensor import PeerSensor
from drake_ca.systems.track_estimator import TrackEstimator
from drake_ca.systems.trajectory import Plan


@dataclass(frozen=True)
class PipelineHandles:
    """The systems and ports of one UAV's pipeline (ports of the builder they were added to)."""

    name: str
    sensor: PeerSensor
    estimator: TrackEstimator
    decision: DecisionSystem
    monitor: Monitor | None
    own_state_ports: tuple
    """Inputs: the own world-frame state (of the sensor, the decision and the monitor)."""
    peer_state_ports: tuple
    """Inputs: each sensed peer's world-frame state."""
    plan_port: object
    """Output: the plan the UAV flies (the monitor's, else the decision's)."""
    checks: tuple = ()
    """Its systems with external checks, in order (``trigger="external"``; else none):
    :func:`drake_ca.systems.events.run_checks` runs a tick of them."""

    def _ctx(self, system, root_context):
        return system.GetMyContextFromRoot(root_context)

    def SetEncounter(self, root_context, *, nominal_plan: Plan, detection_range_m: float,
                     observation: ObservationModel | None = None, policy=None,
                     frame_heading_rad: float = 0.0, broadcasts=None) -> None:
        """Write one encounter's settings into every system of the pipeline and reset them
        (``broadcasts``: each sensed peer's ``(identity, first message time)`` or None).

        Raises:
            ValueError: a monitor asked of a pipeline built without one (a vertical family's).
        """
        obs = observation or ObservationModel()
        if obs.monitor is not None and self.monitor is None and family_of(self.decision.config).monitors:
            raise ValueError(f"{self.name}: a monitor needs a pipeline built with monitors=True")
        self.sensor.SetSensor(self._ctx(self.sensor, root_context), obs.sensor, broadcasts)
        estimator = make_estimator(obs.estimator, position_std_m=obs.sensor.position_noise_std_m,
                                   velocity_std_m_s=obs.sensor.velocity_noise_std_m_s)
        self.estimator.SetEstimator(self._ctx(self.estimator, root_context), estimator)
        ctx = self._ctx(self.decision, root_context)
        self.decision.SetEncounter(ctx, nominal_plan=nominal_plan, detection_range_m=detection_range_m,
                                   policy=policy, frame_heading_rad=frame_heading_rad, protocol=obs.protocol)
        if self.monitor is not None:
            self.monitor.SetEncounter(self._ctx(self.monitor, root_context), monitor=obs.monitor,
                                      decision=self.decision.get_setup(ctx), latency_s=obs.sensor.latency_s)

    def record(self, root_context) -> DecisionRecord | None:
        """The UAV's decision (a role the monitor confirmed replaces the first; None: none)."""
        first = self.decision.get_record(self._ctx(self.decision, root_context))
        if self.monitor is not None and first is not None:
            return self.monitor.get_confirmed(self._ctx(self.monitor, root_context)) or first
        return first

    def records(self, root_context) -> tuple:
        """Every record in order: the decision, its re-decisions (the levels protocol), then the
        monitor's escapes and holds (() before)."""
        first = self.record(root_context)
        if first is None:
            return ()
        again = self.decision.get_redecisions(self._ctx(self.decision, root_context))
        extra = () if self.monitor is None else self.monitor.get_records(self._ctx(self.monitor, root_context))
        return (first,) + again + extra

    def needs_reports(self, root_context) -> bool:
        """Undecided, or its monitor still watching."""
        if self.decision.needs_reports(self._ctx(self.decision, root_context)):
            return True
        return self.monitor is not None and self.monitor.needs_reports(self._ctx(self.monitor, root_context))

    def undecided(self, root_context) -> bool:
        """Its decision system has not decided."""
        return self.decision.get_record(self._ctx(self.decision, root_context)) is None

    def report_stride(self, root_context, period_s: float) -> int:
        """Sensor periods to the next report the pipeline uses (1 until it decides)."""
        if self.decision.needs_reports(self._ctx(self.decision, root_context)) or self.monitor is None:
            return 1
        return self.monitor.report_stride(self._ctx(self.monitor, root_context), period_s)


def AddUavPipelineToBuilder(builder: DiagramBuilder, *, name: str, config: EncounterConfig, policy,
                            altitude_m: float, nominal_plan: Plan, num_peers: int = 1,
                            period_s: float = 0.01, trigger: str = "external",
                            monitor: bool = False, perfect: bool = True) -> PipelineHandles:
    """Add one UAV's pipeline to ``builder`` (module docstring).

    Args:
        name: Prefix of the system names.
        config: The encounter config (its maneuver family decides the report dimensions and
            whether a monitor can be built).
        policy: The decision's batch policy (replaceable per encounter).
        altitude_m: Cruise altitude (the vertical family's plans are absolute in z).
        nominal_plan: A placeholder nominal plan (each encounter sets its own).
        num_peers: How many peers the UAV senses (the decision acts on the threat among them).
        period_s: Sensor period.
        trigger: When the systems check (:mod:`drake_ca.systems.events`).
        monitor: Add a monitor (only for a family that has one; ignored otherwise).
        perfect: ``trigger="auto"`` resolves to the witness for perfect sensing.
    """
    family = family_of(config)
    with_monitor = bool(monitor) and family.monitors
    trigger = resolve_trigger(trigger, monitor=with_monitor, perfect=perfect)
    kw = dict(period_s=period_s, trigger=trigger)
    sensor = builder.AddNamedSystem(f"{name}_sensor", PeerSensor(num_peers=num_peers,
                                                                 dimensions=family.dimensions, **kw))
    estimator = builder.AddNamedSystem(f"{name}_estimator", TrackEstimator(num_peers=num_peers,
                                                                          dimensions=family.dimensions, **kw))
    decision = builder.AddNamedSystem(f"{name}_decision", DecisionSystem(
        nominal_plan=nominal_plan, detection_range_m=config.r_max_m, policy=policy, config=config,
        altitude_m=altitude_m, **kw))
    builder.Connect(sensor.GetOutputPort("reports"), estimator.GetInputPort("reports"))
    builder.Connect(estimator.GetOutputPort("tracks"), decision.GetInputPort("tracks"))
    builder.Connect(sensor.GetOutputPort("identities"), decision.GetInputPort("identities"))
    plan_port, mon = decision.GetOutputPort("plan"), None
    own_inputs = [sensor.GetInputPort("own_state"), decision.GetInputPort("own_state")]
    if with_monitor:
        mon = builder.AddNamedSystem(f"{name}_monitor", Monitor(config=config, altitude_m=altitude_m,
                                                                evaluators=decision.evaluators, **kw))
        builder.Connect(estimator.GetOutputPort("tracks"), mon.GetInputPort("tracks"))
        builder.Connect(decision.GetOutputPort("decision"), mon.GetInputPort("decision"))
        builder.Connect(decision.GetOutputPort("plan"), mon.GetInputPort("decision_plan"))
        plan_port = mon.GetOutputPort("plan")
        own_inputs.append(mon.GetInputPort("own_state"))
    return PipelineHandles(
        name=name, sensor=sensor, estimator=estimator, decision=decision, monitor=mon,
        own_state_ports=tuple(own_inputs),
        peer_state_ports=tuple(sensor.GetInputPort(f"peer_state_{i}") for i in range(num_peers)),
        plan_port=plan_port,
        checks=tuple(s for s in (sensor, estimator, decision, mon) if s is not None) if trigger == "external" else ())


def MakeUavPipelineDiagram(*, name: str = "uav", **kwargs):
    """One pipeline alone as a diagram with exported inputs ``"own_state"`` and
    ``"peer_state_{i}"`` and output ``"plan"`` (to test it, or to drive it from other code);
    ``(diagram, handles)``, keyword arguments as :func:`AddUavPipelineToBuilder`'s."""
    builder = DiagramBuilder()
    handles = AddUavPipelineToBuilder(builder, name=name, **kwargs)
    builder.ExportInput(handles.own_state_ports[0], "own_state")
    for port in handles.own_state_ports[1:]:
        builder.ConnectInput("own_state", port)
    for i, port in enumerate(handles.peer_state_ports):
        builder.ExportInput(port, f"peer_state_{i}")
    builder.ExportOutput(handles.plan_port, "plan")
    diagram = builder.Build()
    diagram.set_name(f"{name}_pipeline")
    return diagram, handles


__all__ = ["AddUavPipelineToBuilder", "MakeUavPipelineDiagram", "PipelineHandles"]
