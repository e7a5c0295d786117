"""Fly one encounter on a built encounter diagram and measure it (:func:`fly`).

This is the one fly-and-measure function: :func:`drake_ca.sim.simulation.simulate`, the
campaign worker (:mod:`drake_ca.sim.campaign`) and the ORCA baseline
(:mod:`drake_ca.evaluation.orca`) all call it on a diagram from
:func:`drake_ca.systems.world.MakeEncounterDiagram` whose context holds the
encounter (:meth:`EncounterHandles.SetEncounter`).

Measurements (docs/simulation.md):

* ``min_separation_m`` / ``t_closest_s``: the per-step state logs of both UAVs, rotated into
  the world, through :func:`drake_ca.core.sampled_separation.hermite_min_separation` (cubic
  Hermite between samples, exact minimum of each interpolant). The step is capped at
  ``max_step_s``, so samples are at most that far apart.
* ``max_tracking_error_m``: max of |p - p_ref| (3-D) per UAV over the same samples, the
  arithmetic of a monitor reading the reference port after every step.
* ``max_altitude_excursion_m``: max of |z - cruise altitude| per UAV over the logged states
  (the vertical strategy's band check; ``altitude_band_m`` is the ``vc`` config's band, None
  for the lateral families).
* ``diverged``: a UAV flipped into the plant's roll-pitch-yaw gimbal lock and Drake stopped
  the run. That is an outcome, not an error: the flight is a collision with infinite tracking
  errors, measured on what was flown until then.

Sensing (``sensing``): decision systems with ``trigger="external"`` report only when the
flight runs their forced events' handlers (:func:`drake_ca.systems.events.run_checks`, Drake's
update without its state copies). :func:`fly` ticks every ``period_s`` from just before
``start_s`` (no report can exist before the true range crossing) until every decision system
has decided or ``stop_s`` has passed, and drops a pipeline still undecided at ``decide_stop_s``
(a later decision has tau <= 0), then flies the rest in
one ``AdvanceTo`` with no forced step boundary. A decision system whose monitor runs
(``ObservationModel.monitor``, vertical family) keeps taking reports after its decision, while
its ``needs_reports`` holds (until the predicted closest approach has passed or its escapes
are used up; docs/safety.md "Monitor"). ``monitor_actions`` counts each UAV's escapes.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np
from pydrake.systems.analysis import Simulator

from drake_ca.core.config import pair_collision_distance_m
from drake_ca.core.errors import check_range
from drake_ca.core.family import family_of
from drake_ca.core.rotations import frame_to_world_xy
from drake_ca.core.sampled_separation import hermite_min_separation
from drake_ca.core.sensing import check_setting
from drake_ca.systems.events import bind_checks, run_checks
from drake_ca.systems.world import DEFAULT_LOG_PERIOD_S, MakeEncounterDiagram, logged_states

DEFAULT_ACCURACY = 1e-2
"""Default integrator target accuracy (see docs/simulation.md, "Speed")."""
WITNESS_ACCURACY = 1e-3
"""Loosest context accuracy for the witness isolation of a decision (t1 to ~1e-5 s)."""
SENSOR_PERIOD_S = 0.01
"""Sensor report period of external-trigger decision systems (100 Hz)."""


@dataclass(frozen=True, kw_only=True)
class Sensing:
    """When external-trigger decision systems receive reports (module docstring)."""

    period_s: float = SENSOR_PERIOD_S
    start_s: float = 0.0
    """No report before this time (the true range crossing)."""
    stop_s: float = math.inf
    """No report after this time, decided or not."""
    decide_stop_s: float = math.inf
    """No report after this time to a pipeline that has not decided (past the closest approach
    a decision has tau <= 0); a monitor watching goes on to ``stop_s``."""

    def __post_init__(self) -> None:
        check_setting("period_s", self.period_s, quantity="sensor_period_s")
        check_range("start_s", self.start_s, 0.0, math.inf)
        for name in ("stop_s", "decide_stop_s"):
            if not getattr(self, name) >= self.start_s:
                raise ValueError(f"{name}={getattr(self, name)!r} must be >= start_s={self.start_s!r}")


@dataclass(frozen=True)
class Flight:
    """What :func:`fly` measured: the one result type of a flight (module docstring for the
    definitions; :func:`drake_ca.sim.simulation.simulate` returns one too)."""

    min_separation_m: float
    t_closest_s: float
    max_tracking_error_m: dict
    """Per UAV (by name); infinite when the flight diverged."""
    diverged: bool
    decisions: dict
    """The DecisionRecord of each decision-driven UAV (None: did not decide)."""
    sim_time_s: float
    wall_time_s: float
    headings_rad: dict
    """Each UAV's frame heading (0: it flew in the world frame)."""
    collision_distance_m: float
    """d_col of the pair :attr:`min_separation_m` is of (the closest to its own d_col; with one
    vehicle, the vehicle's d_col)."""
    controller: str
    """The tracking controller that flew."""
    times_s: np.ndarray = field(repr=False)
    states: dict = field(repr=False)
    """Logged plant states per UAV in the world frame, ``(N, 12)`` at ``times_s``."""
    plans: dict = field(repr=False)
    """Final plan (PiecewisePolynomial, in the UAV's own frame) per UAV."""
    max_altitude_excursion_m: dict = field(default_factory=dict)
    """Per UAV, the largest |z - cruise altitude| of the logged states (m)."""
    altitude_band_m: float | None = None
    """The ``vc`` config's ``altitude_band_m`` (None for the lateral families)."""
    monitor_actions: dict = field(default_factory=dict)
    """Per decision-driven UAV, the number of its monitor escapes (0 with decide-once)."""
    decision_records: dict = field(default_factory=dict, repr=False)
    """Per decision-driven UAV, every record in order (the decision, then the escapes)."""
    angle_deg: float | None = None
    """The approach angle of a standard encounter (None when the caller did not say)."""
    detection_range_m: float | None = None
    """The detection range the encounter was set with (None when the caller did not say)."""

    @property
    def collided(self) -> bool:
        """Diverged, or closer than ``collision_distance_m``."""
        return bool(self.diverged or self.min_separation_m < self.collision_distance_m)

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else math.inf

    def summary(self) -> dict:
        """The JSON-ready summary printed by ``drake-ca simulate --json`` (decisions as plain
        dicts; ``vc`` runs add ``max_altitude_excursion_m`` and ``altitude_band_m``)."""
        return {
            "angle_deg": self.angle_deg,
            "detection_range_m": self.detection_range_m,
            "min_separation_m": self.min_separation_m,
            "collided": self.collided,
            "diverged": self.diverged,
            "t_closest_s": self.t_closest_s,
            "max_tracking_error_m": dict(self.max_tracking_error_m),
            "decisions": {k: record_dict(r) for k, r in self.decisions.items()},
            "sim_time_s": self.sim_time_s,
            "wall_time_s": self.wall_time_s,
            "controller": self.controller,
        } | ({} if self.altitude_band_m is None else {
            "max_altitude_excursion_m": dict(self.max_altitude_excursion_m),
            "altitude_band_m": self.altitude_band_m,
        })


def record_dict(record) -> dict | None:
    """A DecisionRecord as a JSON-ready dict (lists for its tuples); None stays None."""
    if record is None:
        return None
    out = asdict(record)
    out["inputs"], out["breaks_s"] = list(record.inputs), list(record.breaks_s)
    return out


def _world(x: np.ndarray, heading_rad: float) -> np.ndarray:
    if not heading_rad:
        return x
    out = x.copy()
    out[:, 0:2] = frame_to_world_xy(x[:, 0:2], heading_rad)
    out[:, 6:8] = frame_to_world_xy(x[:, 6:8], heading_rad)
    return out


def _sense(simulator, handles, sensing: Sensing) -> None:
    """Run the reports of undecided decision systems, tick by tick (module docstring).

    A tick runs every pipeline's checks (:func:`drake_ca.systems.events.run_checks`): the
    world's only forced events (ORCA updates periodically; the loggers' and the visualizer's
    forced events are publishes), so this is ``ExecuteForcedEvents(context, publish=False)``
    of the diagram, bit for bit, without its copies of the whole state.
    """
    context = simulator.get_mutable_context()
    deciders = list(handles.pipelines().values())
    checks = bind_checks([s for d in deciders for s in d.checks], context)
    period = sensing.period_s
    k = max(0, math.floor(sensing.start_s / period) - 2)
    if k:
        simulator.AdvanceTo(k * period)
    while deciders:
        if context.get_time() < k * period:
            simulator.AdvanceTo(k * period)
        run_checks(checks)
        late = k * period >= sensing.decide_stop_s
        deciders = [d for d in deciders if d.needs_reports(context) and not (late and d.undecided(context))]
        if k * period >= sensing.stop_s:
            break
        # Every period until all decided; then at the monitors' (slower) report period.
        k += min((d.report_stride(context, period) for d in deciders), default=1)


def fly(simulator, handles, *, headings_rad: dict, t_end_s: float | Callable[[dict], float],
        accuracy: float = DEFAULT_ACCURACY, context_accuracy: float | None = None,
        max_step_s: float | None = DEFAULT_LOG_PERIOD_S, sensing: Sensing | None = None,
        record: bool = False, angle_deg: float | None = None,
        detection_range_m: float | None = None) -> Flight:
    """Fly the encounter in ``simulator``'s context and measure it.

    Args:
        simulator: A Simulator of the encounter diagram whose context holds the encounter
            (:meth:`EncounterHandles.SetEncounter`, which returned ``headings_rad``).
        handles: The diagram's :class:`EncounterHandles`.
        headings_rad: Each UAV's frame heading, as ``SetEncounter`` returned it.
        t_end_s: End time, or a function of the decisions (dict of records) giving it.
        accuracy: The integrator's target accuracy (error-controlled RK3).
        context_accuracy: The context's accuracy (witness isolation); None leaves it.
        max_step_s: Largest integrator step, so the largest gap between logged samples;
            None leaves the integrator's.
        sensing: Reports of external-trigger decision systems (None: they have none).
        record: Record the diagram's visualizer (a replay) while flying.
        angle_deg: Recorded in the Flight (the standard encounter's approach angle).
        detection_range_m: Recorded in the Flight (the range the encounter was set with).
    """
    check_range("accuracy", accuracy, 0.0, 1.0, low_open=True, high_open=True)
    context = simulator.get_mutable_context()
    integrator = simulator.get_mutable_integrator()
    integrator.Reset()
    integrator.set_target_accuracy(accuracy)
    if max_step_s is not None:
        integrator.set_maximum_step_size(max_step_s)
    if context_accuracy is not None:
        context.SetAccuracy(context_accuracy)
    if record:
        handles.visualizer.StartRecording(set_transforms_while_recording=False)
    start = time.perf_counter()
    simulator.Initialize()
    diverged = False
    try:
        if sensing is not None:
            _sense(simulator, handles, sensing)
    except RuntimeError:
        diverged = True
    pipelines = handles.pipelines()

    def records() -> dict:
        return {k: p.record(context) for k, p in pipelines.items()}

    t_end = t_end_s(records()) if callable(t_end_s) else float(t_end_s)
    if not diverged and context.get_time() < t_end:
        try:
            simulator.AdvanceTo(t_end)
        except RuntimeError:
            diverged = True  # gimbal lock: the encounter is lost (module docstring)
    wall = time.perf_counter() - start
    if record:
        handles.visualizer.StopRecording()
    decisions = records()
    every = {k: p.records(context) for k, p in pipelines.items()}
    times, states, errors, plans, excursion = None, {}, {}, {}, {}
    for key in handles.names:
        t, x = logged_states(handles.logger[key], context)
        _, ref = logged_states(handles.reference_logger[key], context)
        d = x[:, 0:3] - ref[:, 0:3]
        e = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2 + d[:, 2] ** 2)
        errors[key] = math.inf if diverged else float(np.max(e)) if len(e) else 0.0
        if not diverged and t[-1] < context.get_time():
            final = handles.uav[key].plant.GetMyContextFromRoot(context)
            t = np.append(t, context.get_time())
            x = np.vstack([x, final.get_continuous_state_vector().CopyToVector()])
        times, states[key] = t, _world(x, headings_rad[key])
        excursion[key] = float(np.max(np.abs(x[:, 2] - handles.altitude_m))) if len(x) else 0.0
        source = handles.uav[key].source
        plans[key] = source.get_plan(source.GetMyContextFromRoot(context)).trajectory
    # The pair closest to its own d_col (for two UAVs, the pair; with one vehicle, the closest
    # pair: the key's second entry breaks rounding ties of d - d_col as d alone would).
    best, d_min, t_closest, d_col = (math.inf, math.inf), math.inf, math.nan, math.nan
    for i, a in enumerate(handles.names):
        for b in handles.names[i + 1:]:
            d, t_c = hermite_min_separation(times, states[a][:, 0:3], states[a][:, 6:9],
                                            states[b][:, 0:3], states[b][:, 6:9])
            c = pair_collision_distance_m(handles.configs[a].vehicle, handles.configs[b].vehicle)
            if (d - c, d) < best:
                best, d_min, t_closest, d_col = (d - c, d), d, t_c, c
    config = handles.config
    band = family_of(config).altitude_band_m(config)
    return Flight(min_separation_m=float(d_min), t_closest_s=float(t_closest),
                  max_tracking_error_m=errors, diverged=diverged, decisions=decisions,
                  sim_time_s=float(context.get_time()), wall_time_s=wall,
                  headings_rad=dict(headings_rad), collision_distance_m=d_col,
                  controller=handles.controller, times_s=times, states=states, plans=plans,
                  max_altitude_excursion_m=excursion, altitude_band_m=band,
                  monitor_actions={k: sum(r.strategy == "escape" for r in every[k]) for k in pipelines},
                  decision_records=every, angle_deg=angle_deg, detection_range_m=detection_range_m)


def build_and_fly(build: dict, *, encounter, detection_range_m: float, t_end_s,
                  observations: dict | None = None, accuracy: float = DEFAULT_ACCURACY,
                  context_accuracy: float | None = None, max_step_s: float | None = None,
                  meshcat=None, angle_deg: float | None = None):
    """Build an encounter diagram for one flight, set the encounter, fly it and measure it.

    The diagram is :func:`drake_ca.systems.world.MakeEncounterDiagram` of ``build`` (its keyword
    arguments); :func:`fly` flies it. ``max_step_s``: the largest step is at most this (the
    integrator's own maximum if that is smaller; None: the integrator's). With ``meshcat`` the
    flight is recorded for a replay. Returns ``(Flight, handles)``.
    """
    diagram, handles = MakeEncounterDiagram(**build, meshcat=meshcat)
    simulator = Simulator(diagram)
    headings = handles.SetEncounter(simulator.get_mutable_context(), encounter=encounter,
                                    detection_range_m=detection_range_m, observations=observations)
    if max_step_s is not None:
        max_step_s = min(simulator.get_integrator().get_maximum_step_size(), max_step_s)
    flight = fly(simulator, handles, headings_rad=headings, t_end_s=t_end_s, accuracy=accuracy,
                 context_accuracy=context_accuracy, max_step_s=max_step_s, record=meshcat is not None,
                 angle_deg=angle_deg, detection_range_m=detection_range_m)
    return flight, handles


__all__ = ["DEFAULT_ACCURACY", "SENSOR_PERIOD_S", "WITNESS_ACCURACY", "Flight", "Sensing", "build_and_fly", "fly",
           "record_dict"]
