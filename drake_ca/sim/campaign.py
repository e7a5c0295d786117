"""Worker side of a Monte Carlo campaign: fly many sampled encounters on cached diagrams.

:func:`run_task` is what a Dask task calls: it flies every encounter of one chunk (the typed
:class:`~drake_ca.sim.campaign_rows.CampaignTask` the campaign driver hands it; the ``"model"``
policy comes in it, read by the driver, so a worker reads no file) and returns one row dict per
encounter.

* **One diagram per process and kind.** :func:`campaign_diagram` keeps a per-process cache
  keyed by (what drives A, what drives B, policy file, controller, sensor period): the diagram
  (:func:`drake_ca.systems.world.MakeEncounterDiagram`, each UAV in its own frame),
  its Simulator and its context are built once. Each encounter resets the context to the
  default one, writes the encounter's placement, range, observation models and policy into it
  (:meth:`EncounterHandles.SetEncounter`), and :func:`drake_ca.sim.flight.fly` resets the
  integrator and re-initialises the simulator, so a result does not depend on what the process
  flew before (tested bit for bit).
* **Sensing only while it matters.** Decision systems use ``trigger="external"``:
  :func:`drake_ca.sim.flight.fly` runs the sensor reports (``sensor_period_s``, 100 Hz) as forced
  events only until every decision system has decided, or the nominal closest approach is
  ``SENSING_AFTER_CPA_S`` past (a later decision has tau <= 0 and is inactive). With the
  monitor (``EncounterSpec.monitor``) a decided system keeps taking reports while its
  ``needs_reports`` holds, at most until
  ``CampaignSettings.monitor_watch_s`` past the nominal closest approach (or until every monitor is done); the run's end covers the
  escape plans.
* **World mirror and heading.** With ``EncounterSpec.world_mirror`` the sampled encounter is
  first reflected about the world x-axis (``Encounter.mirrored``), then turned about the origin
  by ``EncounterSpec.world_heading_deg`` (:func:`turned`); false and 0 leave it as drawn, bit
  for bit. Each UAV flies in its own frame, so any heading is flown the same way.
* **Short horizon.** The run ends ``SETTLE_S`` after the last planned t5 (both UAVs are then
  back on their original lines, past the closest approach, so the separation only grows) or
  after the nominal closest approach when nobody maneuvers; ORCA UAVs fly ``ORCA_SETTLE_S``
  past it. The start is ``lead_time_s`` before the separation equals the detection range, or
  ``t_H + 0.5 s + lead`` before the nominal closest approach if that is later (no decision can
  come earlier than t_min - t_H).
* **No avoidance** is not flown: straight flight's minimum separation is the sampled miss
  distance (closed form; Drake flies straight trim exactly).

Measurements are :func:`drake_ca.sim.flight.fly`'s (as for :func:`drake_ca.sim.simulation.simulate`).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import replace

from pydrake.systems.analysis import Simulator

from drake_ca.core.config import EncounterConfig
from drake_ca.core.encounter import Encounter, general_encounter
from drake_ca.core.family import family_of
from drake_ca.core.orca_rule import OrcaConfig
from drake_ca.core.policy import FixedManeuver, strategy_code
from drake_ca.core.portable import dot, norm
from drake_ca.sim.campaign_rows import (
    CampaignSettings,
    CampaignTask,
    EncounterOutcome,
    EncounterSpec,
    ModelPolicy,
    UavDecision,
    result_row,
)
from drake_ca.sim.flight import Sensing, fly
from drake_ca.sim.simulation import load_policy_file
from drake_ca.systems.world import MakeEncounterDiagram

SENSING_AFTER_CPA_S = 0.2
"""Sensor reports stop this long after the nominal closest approach (without a monitor; with one,
``CampaignSettings.monitor_watch_s``)."""
SETTLE_S = 0.5
"""Simulated time after the last planned t5 (or after the closest approach)."""
ORCA_SETTLE_S = 2.0
"""Simulated time after the nominal closest approach when a UAV flies ORCA."""

_DIAGRAMS: dict = {}
_POLICIES: dict = {}
STATS = {"diagrams_built": 0, "encounters": 0}
"""Per-process counters (the tests check that diagrams are built once per kind)."""


def load_policy(path: str, config: EncounterConfig):
    """``(NetworkBatch, config with the file's input scaling)``, cached per process."""
    key = (str(path), config)
    hit = _POLICIES.get(key)
    if hit is None:
        hit = _POLICIES[key] = load_policy_file(path, config)
    return hit


def modes_for(policy: str, peer: str) -> tuple[str, str]:
    """What drives UAV A and UAV B for a campaign policy and peer mode."""
    own = "orca" if policy == "orca" else "decision"
    peer_mode = {"cooperative": own, "straight": "straight", "orca": "orca"}[peer]
    return own, peer_mode


def campaign_diagram(*, policy: str, peer: str, model_path: str | None, controller: str,
                     config: EncounterConfig, orca: OrcaConfig, sensor_period_s: float, monitors: bool = False,
                     model: ModelPolicy | None = None, peer_controller: str = "", vehicles: tuple = ()):
    """The cached ``(diagram, handles, simulator, default context, config)`` of one kind
    (``monitors``: the decision pipelines have a monitor; ``model``: the ``"model"`` policy as
    the driver read it, else it is read from ``model_path``; ``peer_controller``: a straight or
    ORCA peer's controller, empty: ``controller``; ``vehicles``: ``((name, ModelPolicy), (name,
    ModelPolicy))`` of UAVs A and B, each a preset flying its own model, the world's
    configuration A's; empty: both the campaign model's)."""
    modes = modes_for(policy, peer)
    peer_controller = "" if peer == "cooperative" else peer_controller
    key = (modes, policy if "decision" in modes else None, model_path, controller, config, orca,
           sensor_period_s, bool(monitors), peer_controller,
           tuple((name, m.config.peer_diameter_m, getattr(m.config, "speed_order_ratio", 0.0))
                 for name, m in vehicles))
    hit = _DIAGRAMS.get(key)
    if hit is not None:
        return hit
    cfg, batch, overrides = config, None, ({}, {})
    if vehicles:  # each UAV its preset's plant, controller and pipeline (world.UavSpec overrides)
        (_, ma), (_, mb) = vehicles
        batch, cfg = ma.policy, ma.config
        overrides = tuple({"encounter_config": m.config, **({"policy": m.policy} if mode == "decision" else {})}
                          for m, mode in ((ma, modes[0]), (mb, modes[1])))
    elif "decision" in modes:
        if policy == "model":
            batch, cfg = (model.policy, model.config) if model is not None else load_policy(model_path, config)
        else:  # "offline": a fixed maneuver, replaced per encounter
            batch = FixedManeuver(0, 0.0)
    diagram, handles = MakeEncounterDiagram(
        drivers=modes, policy=batch, vehicle=cfg.vehicle, encounter_config=cfg,
        decision_period_s=sensor_period_s, decision_trigger="external", orca=orca,
        controller=controller, controllers=("", peer_controller), monitors=monitors, overrides=overrides)
    simulator = Simulator(diagram)
    default = diagram.CreateDefaultContext()
    hit = (diagram, handles, simulator, default, cfg)
    _DIAGRAMS[key] = hit
    STATS["diagrams_built"] += 1
    return hit


def _all_records(handles, context) -> dict:
    """Every record of each decision pipeline: the decision, then any monitor escape."""
    return {key: p.records(context) for key, p in handles.pipelines().items()}


def turned(enc: Encounter, heading_deg: float) -> Encounter:
    """``enc`` turned about the origin by a world heading in degrees (:meth:`Encounter.turned`;
    unchanged, the same object, at 0)."""
    return enc.turned(math.radians(heading_deg)) if heading_deg else enc


def straight_tail(flight) -> tuple[float, float]:
    """(minimum distance, its time) over t >= the flight's end of the two UAVs continuing on
    straight lines from their final states (every plan has ended at cruise, or the reference
    extrapolates its line): a closest approach after the simulated window is still counted."""
    p = flight.states["b"][-1, 0:3] - flight.states["a"][-1, 0:3]
    v = flight.states["b"][-1, 6:9] - flight.states["a"][-1, 6:9]
    vv = float(dot(v, v))
    t = max(-float(dot(p, v)) / vv, 0.0) if vv > 0.0 else 0.0
    return float(norm(p + v * t)), float(flight.times_s[-1]) + t


def _planning_for(model: ModelPolicy, peer_diameter_m: float, speed_order_ratio: float = 0.0) -> ModelPolicy:
    """``model`` planning against a peer of that diameter (0: a twin) and ordering roles by speed
    at that ratio (0: its own role rule alone); the model as read when both are 0."""
    changes = {name: float(value) for name, value in (("peer_diameter_m", peer_diameter_m),
                                                      ("speed_order_ratio", speed_order_ratio)) if value}
    return ModelPolicy(policy=model.policy, config=replace(model.config, **changes)) if changes else model


def fly_encounter(spec: EncounterSpec, settings: CampaignSettings) -> EncounterOutcome:
    """Fly one sampled encounter and measure it."""
    vehicles = ()
    if spec.vehicle_a:  # two presets, each its own model, planning against the peer it assumes
        vehicles = tuple((name, _planning_for(settings.vehicle_model(name), peer_d, spec.speed_order_ratio))
                         for name, peer_d in ((spec.vehicle_a, spec.peer_diameter_a_m),
                                              (spec.vehicle_b, spec.peer_diameter_b_m)))
    config = vehicles[0][1].config if vehicles else settings.config
    d_col = config.collision_distance_m if math.isnan(spec.collision_distance_m) else spec.collision_distance_m
    policy, peer = settings.policy, spec.peer
    wall0 = time.perf_counter()
    r_det = float(spec.detection_range_m)
    miss = float(spec.miss_distance_m)
    enc = general_encounter(spec.angle_deg, r_det, speed_a_m_s=spec.speed_a_m_s,
                            speed_b_m_s=spec.speed_b_m_s, miss_distance_m=miss, miss_side=spec.miss_side)
    # y x 1.0 is exact: an unmirrored encounter is flown bit for bit as before
    enc = turned(enc.mirrored(spec.world_mirror), spec.world_heading_deg)
    band = family_of(config).altitude_band_m(config)
    band = math.nan if band is None else band
    w = float(norm(enc.v_b - enc.v_a))
    t_c = math.sqrt(max(max(r_det, miss) ** 2 - miss**2, 0.0)) / w  # from the range crossing
    cap = config.horizon_s + 0.5 if settings.max_time_to_closest_s is None else settings.max_time_to_closest_s
    t_cpa = min(t_c, cap) + settings.lead_time_s  # nominal closest approach
    start = enc.at(t_c - t_cpa)
    # no avoidance is not flown: straight flight's minimum separation is the miss distance
    measured = dict(min_separation_m=miss, t_closest_s=t_cpa,
                    collided=miss < d_col, max_tracking_error_a_m=0.0,
                    max_tracking_error_b_m=0.0, sim_time_s=0.0, controller=settings.controller,
                    altitude_band_m=band, max_altitude_excursion_m=0.0)
    decisions = {"a": UavDecision(), "b": UavDecision()}
    if policy != "none":
        diagram, h, simulator, default, cfg = campaign_diagram(
            policy=policy, peer=peer, model_path=settings.model_path,
            controller=settings.controller, config=config, orca=settings.orca,
            sensor_period_s=settings.sensor_period_s, monitors=spec.monitor, model=settings.model,
            peer_controller=spec.peer_controller, vehicles=vehicles)
        context = simulator.get_mutable_context()
        context.SetTimeStateAndParametersFrom(default)
        fixed = None
        if policy == "offline":
            fixed = FixedManeuver(strategy_code(spec.offline_strategy), spec.offline_magnitude)
        # each UAV's sensor: the sampled model, with its range the detection range
        observations = {}
        for k in ("a", "b"):
            obs = getattr(spec, f"observation_{k}")
            sensing_range = spec.sensor_range_m or r_det  # the monitor watches beyond the decision range
            observations[k] = replace(obs, sensor=replace(obs.sensor, max_range_m=sensing_range))
        headings = h.SetEncounter(context, encounter=start, detection_range_m=r_det,
                                  observations=observations, policy=fixed)
        # no report can exist before the true range crossing (the sensor's range is r); with
        # the monitor the reports go on after the decisions, to past the closest approach
        sensing = Sensing(period_s=settings.sensor_period_s, start_s=max(0.0, t_cpa - t_c),
                          stop_s=t_cpa + (settings.monitor_watch_s if spec.monitor else SENSING_AFTER_CPA_S),
                          decide_stop_s=t_cpa + SENSING_AFTER_CPA_S)

        def t_end(records: dict) -> float:
            if spec.monitor:  # the escapes too
                records = {f"{k}{i}": r for k, rs in _all_records(h, context).items() for i, r in enumerate(rs)}
            ends = [float(r.breaks_s[-1]) for r in records.values()
                    if r is not None and r.active and r.breaks_s]
            end = max([t_cpa] + ends) + SETTLE_S
            return max(end, t_cpa + ORCA_SETTLE_S) if "orca" in h.drivers.values() else end

        # a monitor keeps its pipeline sensing (``PipelineHandles.needs_reports``)
        flight = fly(simulator, h, headings_rad=headings, t_end_s=t_end,
                     accuracy=settings.accuracy, context_accuracy=settings.accuracy, sensing=sensing)
        actions = flight.monitor_actions
        decisions.update({k: UavDecision.of(r, monitor_actions=int(actions.get(k, 0)))
                          for k, r in flight.decisions.items()})
        d_min, t_min = flight.min_separation_m, flight.t_closest_s
        if not flight.diverged:  # after the end both fly their straight lines: the rest is exact
            d_tail, t_tail = straight_tail(flight)
            if d_tail < d_min:
                d_min, t_min = d_tail, t_tail
        # a diverged run (gimbal lock) is a collision with infinite tracking errors
        measured = dict(min_separation_m=d_min, t_closest_s=t_min,
                        collided=bool(flight.diverged or d_min < d_col),
                        max_tracking_error_a_m=flight.max_tracking_error_m["a"],
                        max_tracking_error_b_m=flight.max_tracking_error_m["b"],
                        sim_time_s=flight.sim_time_s, controller=h.controller, altitude_band_m=band,
                        max_altitude_excursion_m=max(flight.max_altitude_excursion_m.values(), default=0.0))
        STATS["encounters"] += 1
    a, b = decisions["a"], decisions["b"]
    both_policy = policy in ("model", "offline") and peer == "cooperative"
    return EncounterOutcome(
        a=a, b=b, coherent=a.coherent_with(b) if both_policy else None,
        maneuvered=bool(a.active or b.active) if policy not in ("orca", "none") else None,
        **measured, wall_time_s=time.perf_counter() - wall0, worker_pid=os.getpid())


def run_task(task: CampaignTask) -> list[dict]:
    """Fly every encounter of one chunk; one result row per encounter (spec + outcome)."""
    return [result_row(spec, fly_encounter(spec, task.settings)) for spec in task.specs]


__all__ = ["STATS", "campaign_diagram", "fly_encounter", "load_policy",
           "modes_for", "run_task", "straight_tail", "turned"]
