"""Worker side of a Monte Carlo campaign: fly many sampled encounters on cached diagrams.

:func:`run_task` is what a Dask task calls: it flies every encounter of one chunk (plain
data from :mod:`drake_ca.evaluation.campaign`) and returns one row dict per encounter.

* **One diagram per process and kind.** :func:`campaign_diagram` keeps a per-process cache
  keyed by (what drives A, what drives B, policy file, controller, sensor period): the diagram
  (:func:`drake_ca.systems.encounter_diagram.MakeCampaignEncounterDiagram`), its Simulator and
  its context are built once. Each encounter resets the context to the default one, writes the
  encounter's placement, range, observation models and policy into it
  (:meth:`CampaignHandles.SetEncounter`), resets the integrator and re-initialises the
  simulator, so a result does not depend on what the process flew before (tested bit for bit).
* **Sensing only while it matters.** Decision systems use ``trigger="external"``: the runner
  advances the simulator tick by tick (``sensor_period_s``, 100 Hz) and runs the sensor reports
  as forced events only until every decision system has decided, or the nominal closest
  approach is ``SENSING_AFTER_CPA_S`` past (a later decision has tau <= 0 and is inactive). After
  that one ``AdvanceTo`` flies the rest with no forced step boundary.
* **Short horizon.** The run ends ``SETTLE_S`` after the last planned t5 (both UAVs are then
  back on their original lines, past the closest approach, so the separation only grows) or
  after the nominal closest approach when nobody maneuvers; ORCA UAVs fly ``ORCA_SETTLE_S``
  past it. The start is ``lead_time_s`` before the separation equals the detection range, or
  ``t_H + 0.5 s + lead`` before the nominal closest approach if that is later (no decision can
  come earlier than t_min - t_H).
* **No avoidance** is not flown: straight flight's minimum separation is the sampled miss
  distance (closed form; Drake flies straight trim exactly).

Minimum separation: the per-step state logs of both UAVs, rotated back to the world frame,
through :func:`drake_ca.sim.simulation._hermite_min_separation` (as :func:`simulate`).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import replace

import numpy as np
from pydrake.systems.analysis import Simulator

from drake_ca.core.config import EncounterConfig
from drake_ca.core.encounter import general_encounter
from drake_ca.core.network import NetworkBatch, load_network
from drake_ca.core.orca_rule import OrcaConfig
from drake_ca.core.policy import FixedManeuver, strategy_code
from drake_ca.sim.simulation import DEFAULT_ACCURACY, _hermite_min_separation
from drake_ca.systems.decision import ObservationModel
from drake_ca.systems.encounter_diagram import (
    DEFAULT_LOG_PERIOD_S,
    MakeCampaignEncounterDiagram,
    logged_states,
    rotate_xy,
)

SENSING_AFTER_CPA_S = 0.2
"""Sensor reports stop this long after the nominal closest approach."""
SETTLE_S = 0.5
"""Simulated time after the last planned t5 (or after the closest approach)."""
ORCA_SETTLE_S = 2.0
"""Simulated time after the nominal closest approach when a UAV flies ORCA."""
DEFAULT_LEAD_S = 1.0
"""Nominal flight before the separation reaches the detection range."""
SENSOR_PERIOD_S = 0.01
"""Sensor report period (100 Hz)."""

_DIAGRAMS: dict = {}
_POLICIES: dict = {}
STATS = {"diagrams_built": 0, "encounters": 0}
"""Per-process counters (the tests check that diagrams are built once per kind)."""


def load_policy(path: str, config: EncounterConfig):
    """``(NetworkBatch, config with the file's input scaling)``, cached per process."""
    key = (str(path), config)
    hit = _POLICIES.get(key)
    if hit is None:
        genome, doc = load_network(path)
        scaling = doc["input_scaling"]
        cfg = replace(config, position_bound_m=float(scaling["position_bound_m"]),
                      velocity_bound_m_s=float(scaling["velocity_bound_m_s"]))
        hit = (NetworkBatch([genome]), cfg)
        _POLICIES[key] = hit
    return hit


def modes_for(policy: str, peer: str) -> tuple[str, str]:
    """What drives UAV A and UAV B for a campaign policy and peer mode."""
    own = "orca" if policy == "orca" else "decision"
    peer_mode = {"cooperative": own, "straight": "straight", "orca": "orca"}[peer]
    return own, peer_mode


def campaign_diagram(*, policy: str, peer: str, model_path: str | None, controller: str,
                     config: EncounterConfig, orca: OrcaConfig, sensor_period_s: float):
    """The cached ``(diagram, handles, simulator, default context, config)`` of one kind."""
    modes = modes_for(policy, peer)
    key = (modes, policy if "decision" in modes else None, model_path, controller, config, orca,
           sensor_period_s)
    hit = _DIAGRAMS.get(key)
    if hit is not None:
        return hit
    cfg, batch = config, None
    if "decision" in modes:
        if policy == "model":
            batch, cfg = load_policy(model_path, config)
        else:  # "offline": a fixed maneuver, replaced per encounter
            batch = FixedManeuver(0, 0.0)
    diagram, handles = MakeCampaignEncounterDiagram(
        policy=batch, modes=modes, vehicle=cfg.vehicle, encounter_config=cfg,
        decision_period_s=sensor_period_s, orca=orca, controller=controller)
    simulator = Simulator(diagram)
    default = diagram.CreateDefaultContext()
    hit = (diagram, handles, simulator, default, cfg)
    _DIAGRAMS[key] = hit
    STATS["diagrams_built"] += 1
    return hit


def _observation(spec: dict, key: str) -> ObservationModel:
    """The UAV's sensor: the sampled model, with its range the detection range."""
    obs = dict(spec.get(f"observation_{key}") or {})
    obs["max_range_m"] = float(spec["detection_range_m"])
    return ObservationModel(**obs)


def _record(record) -> dict:
    if record is None:
        return {"decided": False, "time_s": math.nan, "active": False, "strategy": None,
                "magnitude": math.nan, "role": 0, "is_reference": None, "t5_s": math.nan}
    return {"decided": True, "time_s": float(record.time_s), "active": bool(record.active),
            "strategy": record.strategy, "magnitude": float(record.magnitude),
            "role": int(record.role), "is_reference": bool(record.is_reference),
            "t5_s": float(record.breaks_s[-1]) if record.breaks_s else math.nan}


def coherent(rec_a: dict, rec_b: dict) -> bool | None:
    """Complementary roles and the same strategy (None unless both UAVs decide by policy)."""
    if not (rec_a["decided"] and rec_b["decided"]):
        return False
    if rec_a["is_reference"] == rec_b["is_reference"] or rec_a["strategy"] != rec_b["strategy"]:
        return False
    if rec_a["active"] != rec_b["active"]:
        return False
    if rec_a["strategy"] == "sc":
        return {rec_a["role"], rec_b["role"]} == {1, -1}
    return rec_a["role"] == rec_b["role"] == 0


def fly_encounter(spec: dict, common: dict) -> dict:
    """Fly one sampled encounter (``spec``: the sampler's row) and measure it."""
    config: EncounterConfig = common["config"]
    policy, peer = common["policy"], spec["peer"]
    wall0 = time.perf_counter()
    horizon = config.horizon_s
    r_det = float(spec["detection_range_m"])
    miss = float(spec["miss_distance_m"])
    enc = general_encounter(spec["angle_deg"], r_det, speed_a_m_s=spec["speed_a_m_s"],
                            speed_b_m_s=spec["speed_b_m_s"], miss_distance_m=miss,
                            miss_side=spec["miss_side"])
    w = np.linalg.norm(enc.v_b - enc.v_a)
    t_c = math.sqrt(max(max(r_det, miss) ** 2 - miss**2, 0.0)) / w  # from the range crossing
    lead = float(common.get("lead_time_s", DEFAULT_LEAD_S))
    t_cpa = min(t_c, horizon + 0.5) + lead  # simulation time of the nominal closest approach
    start = enc.at(t_c - t_cpa)
    row = {"min_separation_m": miss, "t_closest_s": t_cpa, "collided": miss < config.collision_distance_m,
           "max_tracking_error_a_m": 0.0, "max_tracking_error_b_m": 0.0, "sim_time_s": 0.0}
    recs = {"a": _record(None), "b": _record(None)}
    if policy != "none":
        diagram, h, simulator, default, cfg = campaign_diagram(
            policy=policy, peer=peer, model_path=common.get("model_path"),
            controller=common["controller"], config=config, orca=common["orca"],
            sensor_period_s=common.get("sensor_period_s", SENSOR_PERIOD_S))
        context = simulator.get_mutable_context()
        context.SetTimeStateAndParametersFrom(default)
        fixed = None
        if policy == "offline":
            fixed = FixedManeuver(strategy_code(spec["offline_strategy"]), spec["offline_magnitude"])
        headings = h.SetEncounter(context, encounter=start, detection_range_m=r_det,
                                  observations={k: _observation(spec, k) for k in ("a", "b")},
                                  policy=fixed)
        integrator = simulator.get_mutable_integrator()
        integrator.Reset()
        integrator.set_target_accuracy(common.get("accuracy", DEFAULT_ACCURACY))
        integrator.set_maximum_step_size(DEFAULT_LOG_PERIOD_S)
        context.SetAccuracy(common.get("accuracy", DEFAULT_ACCURACY))
        simulator.Initialize()
        deciders = [h.driver[k] for k in ("a", "b") if h.modes[k] == "decision"]
        period = common.get("sensor_period_s", SENSOR_PERIOD_S)
        t_stop = t_cpa + SENSING_AFTER_CPA_S
        # no report can exist before the true range crossing (the sensor's range is r)
        t_cross = max(0.0, t_cpa - t_c)
        k = max(0, math.floor(t_cross / period) - 2)
        diverged = False
        try:
            if k:
                simulator.AdvanceTo(k * period)
            while deciders:
                if context.get_time() < k * period:
                    simulator.AdvanceTo(k * period)
                diagram.ExecuteForcedEvents(context, publish=False)
                deciders = [d for d in deciders if d.get_record(d.GetMyContextFromRoot(context)) is None]
                if k * period >= t_stop:
                    break
                k += 1
        except RuntimeError:
            diverged = True  # a UAV flipped into the plant's gimbal lock: the encounter is lost
        for key in ("a", "b"):
            if h.modes[key] == "decision":
                d = h.driver[key]
                recs[key] = _record(d.get_record(d.GetMyContextFromRoot(context)))
        ends = [recs[k]["t5_s"] for k in ("a", "b") if recs[k]["active"]]
        t_end = max([t_cpa] + ends) + SETTLE_S
        if "orca" in h.modes.values():
            t_end = max(t_end, t_cpa + ORCA_SETTLE_S)
        if not diverged and context.get_time() < t_end:
            try:
                simulator.AdvanceTo(t_end)
            except RuntimeError:
                diverged = True
        states, errors = {}, {}
        times = None
        for key in ("a", "b"):
            t, x = logged_states(h.logger[key], context)
            _, ref = logged_states(h.reference_logger[key], context)
            d = x[:, 0:3] - ref[:, 0:3]
            errors[key] = float(np.max(np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2 + d[:, 2] ** 2)))
            world = x.copy()
            world[:, 0:2] = rotate_xy(x[:, 0:2], headings[key])
            world[:, 6:8] = rotate_xy(x[:, 6:8], headings[key])
            times, states[key] = t, world
        d_min, t_closest = _hermite_min_separation(
            times, states["a"][:, 0:3], states["a"][:, 6:9], states["b"][:, 0:3], states["b"][:, 6:9])
        # A diverged run (the plant's roll-pitch-yaw state reached gimbal lock) counts as a
        # collision, with an infinite tracking error: the schema stays the same.
        row.update(min_separation_m=float(d_min), t_closest_s=float(t_closest),
                   collided=bool(diverged or d_min < config.collision_distance_m),
                   max_tracking_error_a_m=math.inf if diverged else errors["a"],
                   max_tracking_error_b_m=math.inf if diverged else errors["b"],
                   sim_time_s=float(context.get_time()))
        STATS["encounters"] += 1
    for key in ("a", "b"):
        for name, value in recs[key].items():
            row[f"{name}_{key}"] = value
    both_policy = policy in ("model", "offline") and peer == "cooperative"
    row["coherent"] = coherent(recs["a"], recs["b"]) if both_policy else None
    row["maneuvered"] = bool(recs["a"]["active"] or recs["b"]["active"]) if policy not in (
        "orca", "none") else None
    row["wall_time_s"] = time.perf_counter() - wall0
    return row


def run_task(task: dict) -> list[dict]:
    """Fly every encounter of one chunk; one row per encounter (sampled fields + outcome)."""
    common = task["common"]
    rows = []
    for spec in task["specs"]:
        out = dict(spec)
        for key in ("a", "b"):
            obs = out.pop(f"observation_{key}", None)
            out[f"obs_seed_{key}"] = None if obs is None else int(obs["seed"])
        out.update(fly_encounter(spec, common))
        out["worker_pid"] = os.getpid()
        rows.append(out)
    return rows


__all__ = ["STATS", "campaign_diagram", "coherent", "fly_encounter", "load_policy", "modes_for",
           "run_task"]
