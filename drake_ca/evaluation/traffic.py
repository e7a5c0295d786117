"""Traffic (issue 26): n UAVs of one scenario flown in Drake on the world builder, and measured.

:func:`make_scenario` builds a scenario of :mod:`drake_ca.core.traffic` by name (``circle``,
``streams``, ``random``); :func:`fly_traffic` flies it in one diagram of
:func:`drake_ca.systems.world.MakeWorldDiagram`, every UAV sensing every other, each driven by
its avoidance pipeline (``driver="decision"``: the committed model, perfect sensing, decide-once,
the decision against the threat of :mod:`drake_ca.systems.decision`) or by n-body ORCA
(``driver="orca"``: :class:`drake_ca.systems.orca_reference.OrcaReference` against every peer
within its neighbour distance, on the ``pd`` controller as the two-UAV baseline). All UAVs fly
the world frame with their noses built for their headings (as :func:`drake_ca.sim.simulation.simulate`).

Measured (:class:`TrafficResult`, docs/traffic.md): every pair's minimum 3-D separation
(:func:`drake_ca.core.sampled_separation.hermite_min_separation` on the logged states), the
collisions (pairs closer than d_col, or every pair when Drake stopped a diverged flight), the
conflict pairs (straight lines closer than d_col), the UAVs that maneuvered (left their nominal
line by more than :data:`MANEUVER_THRESHOLD_M`), the largest altitude excursion, the mean extra
path over the nominal ``V t_end``, and, for the decisions, the threat each UAV decided against,
its role, and the conflict pairs that neither UAV of the pair decided against (*unaddressed*:
decide-once has no re-decision). With ``protocol=ProtocolConfig(levels=True)`` every pipeline flies
the altitude levels and decides again when its cluster grows (:mod:`drake_ca.systems.level_decision`);
with a hedge protocol and a ``monitor`` each flies the pair protocol against its threat
(docs/protocol.md), which separates from a peer that does not cooperate;
the highest climb and the deepest descent below the cruise altitude are measured apart (the band
is 20 m above and 8 m below for the levels).

One world per kind. :func:`world_of` keeps, per thread, one world-frame diagram and its simulator
for each kind of flight (UAV names, equipage, driver, configuration, controller, ORCA, monitors),
built on first use: each flight resets its context to the default one and writes the draw's
starts, lines, noses, ranges, observation models and policy into it
(:meth:`drake_ca.systems.world.WorldHandles.SetWorld`), so a flight is the one a new world flies,
bit for bit, and a campaign's memory does not grow with its flights (pydrake keeps Python leaf
systems alive: a diagram per flight grew a worker by about 8.8 MB a flight). A replay builds its
own diagram, with the airframes drawn.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field, replace

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus

from drake_ca.core.config import EncounterConfig
from drake_ca.core.errors import InputError
from drake_ca.core.orca_rule import OrcaConfig
from drake_ca.core.sampled_separation import hermite_min_separation
from drake_ca.core.sensing import (
    MonitorConfig,
    ObservationModel,
    ProtocolConfig,
    SensorConfig,
)
from drake_ca.core.traffic import (
    SCENARIOS,
    Scenario,
    circle,
    conflict_pairs,
    random_traffic,
    streams,
)
from drake_ca.evaluation.orca import ORCA_ACCURACY
from drake_ca.sim.flight import DEFAULT_ACCURACY, WITNESS_ACCURACY, fly
from drake_ca.sim.replay import finish_replay, replay_meshcat
from drake_ca.systems.uav import DEFAULT_CONTROLLER
from drake_ca.systems.world import DEFAULT_LOG_PERIOD_S, MakeWorldDiagram, UavSpec

MANEUVER_THRESHOLD_M = 0.1
"""A UAV maneuvered when it left its nominal line (3-D) by more than this."""
DEFAULT_RADIUS_M = 60.0
"""``circle``'s default radius: every neighbour pair of up to 16 UAVs starts outside 13.7 m."""
DEFAULT_SPACING_M = 20.0
DEFAULT_DENSITY_PER_KM2 = 50.0
DEFAULT_FLIGHT_TIME_S = 10.0
ORCA_CONTROLLER = "pd"
"""ORCA's reference is piecewise constant jerk: it is flown on ``pd`` (docs/evaluation.md)."""


def make_scenario(name: str, n: int, *, config: EncounterConfig, seed: int = 0,
                  radius_m: float = DEFAULT_RADIUS_M, spacing_m: float = DEFAULT_SPACING_M,
                  angle_deg: float = 90.0, density_per_km2: float = DEFAULT_DENSITY_PER_KM2,
                  flight_time_s: float = DEFAULT_FLIGHT_TIME_S) -> Scenario:
    """The scenario ``name`` of n UAVs at ``config``'s speed and d_col (each family's own
    settings; the others are ignored).

    Raises:
        InputError: an unknown name, or the family's bad input (:mod:`drake_ca.core.traffic`).
    """
    kw = dict(speed_m_s=config.speed_m_s, collision_distance_m=config.collision_distance_m)
    if name == "circle":
        return circle(n, radius_m, **kw)
    if name == "streams":
        return streams(n, spacing_m=spacing_m, angle_deg=angle_deg, **kw)
    if name == "random":
        return random_traffic(n, density_per_km2=density_per_km2, flight_time_s=flight_time_s, seed=seed, **kw)
    raise InputError(f"--scenario={name!r} is not a scenario; use one of {', '.join(SCENARIOS)}")


@dataclass(frozen=True)
class TrafficResult:
    """What :func:`fly_traffic` measured (module docstring). Pairs are UAV names."""

    scenario: str
    parameters: dict
    driver: str
    controller: str
    detection_range_m: float
    n: int
    collision_distance_m: float
    pair_separation_m: dict = field(repr=False)
    """``{(a, b): minimum 3-D separation (m)}`` of every pair."""
    conflict_pairs: tuple
    maneuvered: tuple
    max_altitude_excursion_m: float
    max_climb_m: float
    """The highest any UAV flew above the cruise altitude (m; 0 if none climbed)."""
    max_descent_m: float
    """The deepest any UAV flew below the cruise altitude (m, >= 0)."""
    extra_path_m: float
    max_tracking_error_m: float
    """The largest |p - p_ref| (3-D) of any UAV: how well the plans were flown."""
    diverged: bool
    threats: dict
    """Per decision UAV: the name of the peer it decided against (None: no decision)."""
    roles: dict
    """Per decision UAV: its record's role (+1 climbs, -1 descends, 0 level; None: no decision)."""
    decision_times_s: dict
    redecisions: dict
    """Per decision UAV: how many times it decided again (the levels protocol; 0 without)."""
    protocol: str
    """``"levels"`` (ordered altitude levels, re-deciding) or ``"decide-once"`` (the default;
    ``"none"`` for ORCA)."""
    sim_time_s: float
    wall_time_s: float
    flight: object = field(repr=False, default=None)
    """The :class:`drake_ca.sim.flight.Flight` (states, plans)."""

    @property
    def collisions(self) -> list:
        """The pairs closer than d_col (every pair when the flight diverged)."""
        return [p for p, d in self.pair_separation_m.items() if self.diverged or d < self.collision_distance_m]

    @property
    def min_separation_m(self) -> float:
        return float(min(self.pair_separation_m.values()))

    def pair_kind(self, a: str, b: str) -> str:
        """How a pair was decided: ``"mutual"`` (each against the other: the two-UAV decision),
        ``"one-sided"`` (one against the other, which decided against a third UAV or not at all),
        ``"unaddressed"`` (neither against the other), or ``"none"`` (no decision UAVs)."""
        if not self.threats:
            return "none"
        ab, ba = self.threats.get(a) == b, self.threats.get(b) == a
        return "mutual" if ab and ba else "one-sided" if ab or ba else "unaddressed"

    @property
    def unaddressed(self) -> list:
        """Conflict pairs that neither of its UAVs decided against (decision UAVs only)."""
        return [p for p in self.conflict_pairs if self.pair_kind(*p) == "unaddressed"]

    @property
    def realtime_factor(self) -> float:
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else math.inf

    def summary(self) -> dict:
        """The JSON object of ``drake-ca traffic --json``."""
        collisions = self.collisions
        roles = [r for r in self.roles.values() if r is not None]
        kinds = ("mutual", "one-sided", "unaddressed")
        decided = {} if not self.threats else {
            "conflict_pairs_by_decision": {k: sum(self.pair_kind(*p) == k for p in self.conflict_pairs) for k in kinds},
            "collisions_by_decision": {k: sum(self.pair_kind(*p) == k for p in collisions) for k in kinds}}
        return {
            "scenario": self.scenario, "parameters": dict(self.parameters), "uavs": self.n,
            "driver": self.driver, "controller": self.controller, "detection_range_m": self.detection_range_m,
            "collision_distance_m": self.collision_distance_m,
            "collisions": [list(p) for p in collisions], "collision_count": len(collisions),
            "min_separation_m": self.min_separation_m,
            "conflict_pairs": len(self.conflict_pairs), "maneuvers": len(self.maneuvered),
            "max_altitude_excursion_m": self.max_altitude_excursion_m, "max_climb_m": self.max_climb_m,
            "max_descent_m": self.max_descent_m, "extra_path_m": self.extra_path_m, "protocol": self.protocol,
            "max_tracking_error_m": self.max_tracking_error_m,
            "diverged": self.diverged,
            "threats": dict(self.threats), "decision_times_s": dict(self.decision_times_s),
            "roles": {"climb": roles.count(1), "descend": roles.count(-1), "level": roles.count(0)},
            "redecisions": sum(self.redecisions.values()), **decided,
            "sim_time_s": self.sim_time_s, "wall_time_s": self.wall_time_s,
            "realtime_factor": self.realtime_factor,
        }


_WORLDS: dict = {}
"""Per thread, each kind of world built once: ``(thread, names, equipage, driver, config,
controller, orca, monitors)`` -> ``(diagram, handles, simulator, default context)`` (module docstring)."""


def _build(names: tuple, *, driver: str, policy, config, controller: str, orca, meshcat, equipage=None,
           monitors: bool = False, perfect: bool = True):
    equipage = equipage or {}
    # a UAV of another equipage flies its own way: an ORCA UAV on ORCA's controller
    own = {k: equipage.get(k, driver) for k in names}
    uavs = [UavSpec(k, own[k], tuple(p for p in names if p != k),
                    controller=ORCA_CONTROLLER if own[k] == "orca" and driver != "orca" else "")
            for k in names]
    return MakeWorldDiagram(uavs, policy=policy if driver == "decision" else None, vehicle=config.vehicle,
                            encounter_config=config, controller=controller,
                            # the monitor takes every report after the decision, and a sampled sensor
                            # is checked at its reports; the witness takes none
                            decision_trigger="periodic" if monitors or not perfect else "witness",
                            orca=orca, world_frame=True, meshcat=meshcat, monitors=monitors, perfect=perfect)


def world_of(names: tuple, *, driver: str, policy, config, controller: str, orca, equipage: dict,
             monitors: bool, perfect: bool = True):
    """This thread's world for UAVs ``names`` of this kind (built on first use, then reused:
    its context is reset and set per flight, so a flight does not depend on what flew before)."""
    # a world flies one flight at a time: one per thread
    key = (threading.get_ident(), tuple(names), tuple(sorted(equipage.items())), driver, config, controller, orca,
           bool(monitors), bool(perfect))
    hit = _WORLDS.get(key)
    if hit is None:
        diagram, handles = _build(tuple(names), driver=driver, policy=policy, config=config, controller=controller,
                                  orca=orca, meshcat=None, equipage=equipage, monitors=monitors, perfect=perfect)
        hit = _WORLDS[key] = (diagram, handles, Simulator(diagram), diagram.CreateDefaultContext())
    return hit


def _progress_monitor(bar, t_end: float):
    """A Simulator monitor that moves ``bar`` to the simulated time (s, to 0.01 s)."""
    def monitor(context):
        done = round(min(context.get_time(), t_end), 2)
        if done > bar.n:
            bar.update(done - bar.n)
        return EventStatus.Succeeded()
    return monitor


def _fly_once(scenario, *, driver, policy, config, controller, orca, detection_range_m, accuracy, meshcat, bar,
              protocol=None, equipage=None, monitor=None, sensor=None, estimator="none"):
    perfect = sensor is None or sensor.perfect
    kind = dict(driver=driver, policy=policy, config=config, controller=controller, orca=orca, equipage=equipage,
                monitors=monitor is not None, perfect=perfect)
    if meshcat is None:
        _, handles, simulator, default = world_of(scenario.names, **kind)
        simulator.get_mutable_context().SetTimeStateAndParametersFrom(default)
    else:  # a replay: a diagram of its own, with the airframes drawn
        diagram, handles = _build(scenario.names, meshcat=meshcat, **kind)
        simulator = Simulator(diagram)
    if bar is not None:
        simulator.set_monitor(_progress_monitor(bar, scenario.t_end_s))
    else:
        simulator.clear_monitor()
    observations = None
    if (protocol is not None or not perfect) and driver == "decision":
        # each UAV's sensor draws its own noise: its seed offset by the UAV's index
        observations = {k: ObservationModel(sensor=SensorConfig() if perfect else replace(sensor, seed=sensor.seed + i),
                                            estimator=estimator, monitor=monitor, protocol=protocol or ProtocolConfig())
                        for i, k in enumerate(scenario.names) if handles.drivers[k] == "decision"}
    headings = handles.SetWorld(simulator.get_mutable_context(), placements=scenario.placements(),
                                detection_range_m=detection_range_m, observations=observations,
                                policy=policy if driver == "decision" else None)
    flight = fly(simulator, handles, headings_rad=headings, t_end_s=scenario.t_end_s, accuracy=accuracy,
                 context_accuracy=min(accuracy, WITNESS_ACCURACY), max_step_s=DEFAULT_LOG_PERIOD_S,
                 record=meshcat is not None, detection_range_m=detection_range_m)
    return flight, handles, simulator


def fly_traffic(scenario: Scenario, *, driver: str = "decision", policy=None, config: EncounterConfig,
                detection_range_m: float, controller: str | None = None, orca: OrcaConfig | None = None,
                accuracy: float | None = None, html=None, progress: bool = False,
                protocol: ProtocolConfig | None = None, equipage: dict | None = None,
                monitor: MonitorConfig | None = None, sensor: SensorConfig | None = None,
                estimator: str = "none") -> TrafficResult:
    """Fly ``scenario`` in Drake and measure it (module docstring).

    Args:
        driver: ``"decision"`` (each UAV's pipeline with ``policy``) or ``"orca"`` (n-body ORCA).
        policy: The decision pipelines' batch policy (the model's, with ``config`` its file's).
        config: The encounter configuration (the model's family and settings; speed, d_col).
        detection_range_m: The pipelines' detection range, ORCA's neighbour distance.
        controller: The tracking controller (default: the model's, ``pd`` for ORCA).
        accuracy: Integrator accuracy (default 1e-2 for decisions, ORCA's 1e-3).
        html: Write a replay of all UAVs here (a second, recorded flight: the numbers are the
            first's, as :func:`drake_ca.sim.simulation.simulate`).
        progress: A tqdm bar over the simulated time on stderr.
        protocol: Every decision pipeline's protocol (None: the default, two roles decided once;
            ``ProtocolConfig(levels=True)``: the altitude levels and re-deciding, docs/traffic.md).
        equipage: UAVs that do not fly ``driver`` (mixed equipage): ``{name: "straight" | "orca"}``,
            a straight UAV flying its line, an ORCA UAV flying n-body ORCA on ``pd``.
        monitor: Every decision pipeline's monitor (None: none). A hedge protocol
            (``protocol.hedge_push_g > 0``, docs/protocol.md) needs one: each UAV flies the pair
            protocol against its threat, and its monitor resolves the hedge from that peer's climb
            (the sensor reports every period, the decision trigger ``periodic``).
        sensor: Every decision pipeline's sensor (None: perfect). A sampled one (noise, latency,
            dropout) is checked at its reports (the decision trigger ``periodic``); UAV i's noise
            is drawn from ``sensor.seed + i``. The levels' tests of vertical states allow for its
            noise (:class:`drake_ca.core.sensing.ObservationModel`, :func:`~drake_ca.core.sensing.levels_for_sensor`).
        estimator: Every decision pipeline's track estimator (:data:`drake_ca.core.estimation.ESTIMATORS`).
    """
    if driver not in ("decision", "orca"):
        raise InputError(f"driver={driver!r}; use 'decision' or 'orca'")
    if protocol is not None and protocol.hedges and monitor is None:
        raise InputError(f"hedge_push_g={protocol.hedge_push_g:g} needs a monitor (it resolves the hedge)")
    bad = {k: v for k, v in (equipage or {}).items() if k not in scenario.names or v not in ("straight", "orca")}
    if bad:
        k = next(iter(bad))
        raise InputError(f"equipage[{k!r}]={bad[k]!r}; use a UAV of the scenario ({scenario.names[0]} ...) "
                         "and 'straight' or 'orca'")
    controller = controller or (ORCA_CONTROLLER if driver == "orca" else DEFAULT_CONTROLLER)
    accuracy = accuracy or (ORCA_ACCURACY if driver == "orca" else DEFAULT_ACCURACY)
    orca = orca or OrcaConfig()
    if sensor is not None and not isinstance(sensor, SensorConfig):
        raise InputError(f"sensor={sensor!r} must be a SensorConfig or None")
    kw = dict(driver=driver, policy=policy, config=config, controller=controller, orca=orca,
              detection_range_m=float(detection_range_m), accuracy=accuracy, protocol=protocol,
              equipage=dict(equipage or {}), monitor=monitor, sensor=sensor, estimator=estimator)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=round(scenario.t_end_s, 2), desc=f"{scenario.name} n={scenario.n} {driver}",
                   unit="sim s", leave=False, bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} s "
                   "[{elapsed}<{remaining}]")
    try:
        flight, handles, simulator = _fly_once(scenario, meshcat=None, bar=bar, **kw)
    finally:
        if bar is not None:
            bar.close()
    result = measure(scenario, flight, handles, simulator.get_context(), driver=driver,
                     protocol=protocol_name(driver, protocol))
    if html is not None:
        with replay_meshcat() as meshcat:
            _, h, _ = _fly_once(scenario, meshcat=meshcat, bar=None, **kw)
            closest = min(result.pair_separation_m, key=result.pair_separation_m.get)
            finish_replay(meshcat, h, flight, html, pair=closest)
            del h
    return result


def protocol_name(driver: str, protocol: ProtocolConfig | None) -> str:
    """How a flight's UAVs agree: ``none`` (ORCA), ``levels``, ``hedge`` (the pair protocol against
    each UAV's threat, its monitor resolving), ``hedge_traffic`` (the hedge escaping displaced
    threats, ``displaced_m``) or ``decide-once`` (two roles, decided once)."""
    if driver == "orca":
        return "none"
    if protocol is not None and protocol.levels:
        return "levels"
    if protocol is not None and protocol.hedges:
        return "hedge_traffic" if protocol.displaced_m else "hedge"
    return "decide-once"


def measure(scenario: Scenario, flight, handles, context, *, driver: str, protocol: str = "decide-once") -> TrafficResult:
    """The :class:`TrafficResult` of a flown scenario (module docstring; ``protocol`` is recorded)."""
    names, t = scenario.names, flight.times_s
    pairs = {}
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            sa, sb = flight.states[a], flight.states[b]
            pairs[(a, b)] = float(hermite_min_separation(t, sa[:, 0:3], sa[:, 6:9], sb[:, 0:3], sb[:, 6:9])[0])
    maneuvered, extra = [], []
    for k, (p0, v) in scenario.placements().items():
        pos = flight.states[k][:, 0:3]
        nominal = np.column_stack([p0[None, :] + t[:, None] * v[None, :], np.full(len(t), handles.altitude_m)])
        if float(np.max(np.linalg.norm(pos - nominal, axis=1))) > MANEUVER_THRESHOLD_M:
            maneuvered.append(k)
        length = float(np.sum(np.linalg.norm(np.diff(pos, axis=0), axis=1)))
        extra.append(length - float(np.hypot(*v)) * (t[-1] - t[0]))
    threats, roles, times, again = {}, {}, {}, {}
    for k, pipeline in handles.pipelines().items():
        decision = pipeline.decision.GetMyContextFromRoot(context)
        again[k] = len(pipeline.decision.get_redecisions(decision))
        index = pipeline.decision.get_threat(decision)
        record = pipeline.record(context)
        threats[k] = None if index is None else handles.peers[k][index]
        roles[k] = None if record is None or not record.active else int(record.role)
        times[k] = None if record is None else float(record.time_s)
    d_col = flight.collision_distance_m
    return TrafficResult(
        scenario=scenario.name, parameters=dict(scenario.parameters), driver=driver, controller=flight.controller,
        detection_range_m=float(flight.detection_range_m), n=scenario.n, collision_distance_m=d_col,
        pair_separation_m=pairs,
        conflict_pairs=tuple((names[i], names[j]) for i, j in conflict_pairs(scenario, d_col)),
        maneuvered=tuple(maneuvered), max_altitude_excursion_m=float(max(flight.max_altitude_excursion_m.values())),
        max_climb_m=max(0.0, max(float(np.max(x[:, 2])) for x in flight.states.values()) - handles.altitude_m),
        max_descent_m=max(0.0, handles.altitude_m - min(float(np.min(x[:, 2])) for x in flight.states.values())),
        redecisions=again, protocol=protocol,
        extra_path_m=float(np.mean(extra)), max_tracking_error_m=float(max(flight.max_tracking_error_m.values())),
        diverged=flight.diverged, threats=threats, roles=roles,
        decision_times_s=times, sim_time_s=flight.sim_time_s, wall_time_s=flight.wall_time_s, flight=flight)


__all__ = ["DEFAULT_DENSITY_PER_KM2", "DEFAULT_FLIGHT_TIME_S", "DEFAULT_RADIUS_M", "DEFAULT_SPACING_M",
           "MANEUVER_THRESHOLD_M", "ORCA_CONTROLLER", "TrafficResult", "fly_traffic", "make_scenario", "measure",
           "protocol_name"]
