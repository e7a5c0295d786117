"""The traffic campaign (issue 26): random traffic flights in Drake, on Dask, one row per flight.

Each flight is :func:`drake_ca.core.traffic.random_traffic` of ``uavs`` UAVs at the case's density,
flown by :func:`drake_ca.evaluation.traffic.fly_traffic`: every equipped UAV flies the case's driver
(the committed model's pipelines with the altitude levels, or n-body ORCA on ``pd``), the first
``round(straight_share x uavs)`` UAVs fly straight (their places are random draws, so which UAVs
is immaterial); every equipped UAV of a model case senses its peers through the case's sensor and
estimator (perfect by default; a sampled one draws flight i's noise from its scenario seed,
UAV k's from that seed + k). It runs through the pair campaign's runner
(:func:`drake_ca.evaluation.campaign.runner.run_chunks`: chunks on Dask, Parquet parts written
atomically, ``resume`` from the parts) and writes into ``out``::

    campaign.json                                  {"kind": "traffic", config, provenance, runs}
    results/<driver>/<case>-<key>/part-<first>-<last>.parquet

**What a row counts.** Pairs are classed once, from the straight lines: a *conflict pair* comes
closer than d_col within the flight; it is *counted* when the pair starts farther apart than the
detection range (a pair placed inside it at time 0 had no chance to decide; those are counted
apart, ``inside_range_*``) and at least one of its UAVs is equipped (two straight UAVs cannot
avoid: ``unequipped_*``). A collision is a pair closer than d_col in Drake. Non-conflict pairs
that collide are *induced* (by maneuvers). Near misses: the minimum separation of every counted
conflict pair, as JSON in ``conflict_separations_m``.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from drake_ca.core.atomic import write_json_atomic
from drake_ca.core.config import EncounterConfig
from drake_ca.core.errors import check_range
from drake_ca.core.sensing import MonitorConfig, ProtocolConfig
from drake_ca.core.traffic import random_traffic
from drake_ca.evaluation.campaign.runner import (
    code_version,
    part_dir,
    plan_chunks,
    run_chunks,
    write_part,
)
from drake_ca.evaluation.campaign.traffic_config import HEDGED, TrafficCampaignConfig, TrafficCase
from drake_ca.evaluation.required_range import PROTOCOLS
from drake_ca.evaluation.traffic import fly_traffic

TRAFFIC_COLUMNS = {
    "case": "string", "family": "string", "driver": "string", "protocol": "string", "sample": "int64", "scenario_seed": "int64",
    "density_per_km2": "float64", "box_side_m": "float64", "uavs": "int64", "straight_uavs": "int64",
    "flight_time_s": "float64", "speed_m_s": "float64", "detection_range_m": "float64", "collision_distance_m": "float64",
    "conflict_pairs": "int64", "conflict_collisions": "int64", "induced_collisions": "int64",
    "unequipped_conflict_pairs": "int64", "unequipped_collisions": "int64",
    "inside_range_conflict_pairs": "int64", "inside_range_collisions": "int64",
    "min_conflict_separation_m": "float64", "conflict_separations_m": "string", "worst_pair": "string",
    "maneuvers": "int64", "extra_path_m": "float64", "max_climb_m": "float64", "max_descent_m": "float64",
    "diverged": "bool", "sim_time_s": "float64", "wall_time_s": "float64", "seed": "string",
    "position_noise_std_m": "float64", "velocity_noise_std_m_s": "float64", "latency_s": "float64", "estimator": "string",
}
"""One row per flight (module docstring); ``seed`` reproduces it: ``<campaign seed>:<density>:<i>``."""


def check_traffic_row(row: dict) -> None:
    """A row has every column, and nothing else (a schema drift fails loudly)."""
    if set(row) != set(TRAFFIC_COLUMNS):
        missing, extra = sorted(set(TRAFFIC_COLUMNS) - set(row)), sorted(set(row) - set(TRAFFIC_COLUMNS))
        raise ValueError(f"traffic row: missing {missing}, unexpected {extra}")


@dataclass(frozen=True)
class TrafficTask:
    """One chunk: the flights' cases and seeds, with what every flight shares (pickled to a worker)."""

    policy: object
    config: EncounterConfig
    detection_range_m: float
    uavs: int
    flight_time_s: float
    straight_uavs: int
    case: TrafficCase
    samples: tuple
    """``((sample index, scenario seed), ...)``."""
    campaign_seed: int


def flight_row(task: TrafficTask, index: int, scenario_seed: int) -> dict:
    """Fly one random traffic flight and count it (module docstring)."""
    case, enc = task.case, task.config
    scenario = random_traffic(task.uavs, density_per_km2=case.density_per_km2, flight_time_s=task.flight_time_s,
                              seed=scenario_seed, speed_m_s=enc.speed_m_s, collision_distance_m=enc.collision_distance_m)
    straight = set(scenario.names[:task.straight_uavs])
    driver = "decision" if case.driver == "model" else "orca"
    protocol, monitor = case_pipeline(case.protocol)
    t0 = time.perf_counter()
    result = fly_traffic(scenario, driver=driver, policy=task.policy if driver == "decision" else None, config=enc,
                         detection_range_m=task.detection_range_m, protocol=protocol, monitor=monitor,
                         equipage={k: "straight" for k in straight}, sensor=case.sensor(scenario_seed),
                         estimator=case.estimator)
    wall = time.perf_counter() - t0
    d_col = result.collision_distance_m
    start = {k: scenario.positions[i] for i, k in enumerate(scenario.names)}
    conflicts = set(result.conflict_pairs)
    counts = dict.fromkeys(("conflict_pairs", "conflict_collisions", "induced_collisions", "unequipped_conflict_pairs",
                            "unequipped_collisions", "inside_range_conflict_pairs", "inside_range_collisions"), 0)
    separations = []
    for (a, b), sep in result.pair_separation_m.items():
        hit = result.diverged or sep < d_col
        inside = float(np.hypot(*(start[a] - start[b]))) <= task.detection_range_m
        equipped = not (a in straight and b in straight)
        if (a, b) in conflicts:
            pairs, hits = (("inside_range_conflict_pairs", "inside_range_collisions") if inside else
                           ("unequipped_conflict_pairs", "unequipped_collisions") if not equipped else
                           ("conflict_pairs", "conflict_collisions"))  # the counted ones
            counts[pairs] += 1
            counts[hits] += int(hit)
            if pairs == "conflict_pairs":
                separations.append(round(float(sep), 6))
        elif hit and equipped and not inside:
            counts["induced_collisions"] += 1
    worst = min(result.pair_separation_m, key=result.pair_separation_m.get)
    return {
        "case": case.name, "family": case.family, "driver": case.driver, "protocol": result.protocol,
        "sample": int(index),
        "scenario_seed": int(scenario_seed), "density_per_km2": case.density_per_km2,
        "box_side_m": float(scenario.parameters["box_side_m"]), "uavs": scenario.n, "straight_uavs": len(straight),
        "flight_time_s": task.flight_time_s, "speed_m_s": enc.speed_m_s, "detection_range_m": task.detection_range_m, "collision_distance_m": d_col,
        **counts, "min_conflict_separation_m": min(separations) if separations else None,
        "conflict_separations_m": json.dumps(sorted(separations)), "worst_pair": f"{worst[0]}-{worst[1]}",
        "maneuvers": len([k for k in result.maneuvered if k not in straight]), "extra_path_m": result.extra_path_m,
        "max_climb_m": result.max_climb_m, "max_descent_m": result.max_descent_m, "diverged": bool(result.diverged),
        "sim_time_s": result.sim_time_s, "wall_time_s": wall,
        "seed": f"{task.campaign_seed}:{case.density_per_km2:g}:{index}",
        "position_noise_std_m": case.position_noise_std_m, "velocity_noise_std_m_s": case.velocity_noise_std_m_s,
        "latency_s": case.latency_s, "estimator": case.estimator,
    }


def run_traffic_task(task: TrafficTask) -> list[dict]:
    """What a Dask task calls: every flight of one chunk, one row each."""
    return [flight_row(task, i, seed) for i, seed in task.samples]


HEDGE_MONITOR = MonitorConfig(margin_m=0.3, hold_clear_m=1.0, early_vz_m_s=0.5)
"""The hedge's monitor in traffic: training/campaign_protocol's nominal one (its offset margin, its
hold until 1 m clear, its early trigger)."""
TRAFFIC_DISPLACED_M = 1.0
"""``hedge_traffic``: the threats after the first are watched, and a threat this far above or below
(or moving vertically) is escaped from, not met with the pair protocol (``ProtocolConfig.displaced_m``;
with perfect sensing a UAV at its cruise altitude is exactly there, so only a UAV in a maneuver is
displaced)."""


def case_pipeline(protocol: str) -> tuple[ProtocolConfig | None, MonitorConfig | None]:
    """A model case's ``(protocol, monitor)`` by the case's protocol name (``decide-once``: none):
    ``hedge`` the pair campaign's hedge and monitor, ``hedge_traffic`` the same with the threats
    after the first (its monitor watches every peer in range, a displaced threat is escaped from;
    docs/traffic.md, "A second threat")."""
    if protocol == "levels":
        return ProtocolConfig(levels=True), None
    if protocol == "hedge":
        return PROTOCOLS["observed"], HEDGE_MONITOR
    if protocol == "hedge_traffic":
        return replace(PROTOCOLS["observed"], displaced_m=TRAFFIC_DISPLACED_M), HEDGE_MONITOR
    return None, None


def detection_range_of(config: TrafficCampaignConfig, protocol: str = "levels") -> float:
    """A case's detection range: the campaign's own, else the model file's largest R_req (as
    ``drake-ca traffic``), the largest of its any-peer (observed) table for the hedge."""
    if config.detection_range_m is not None:
        return float(config.detection_range_m)
    from drake_ca.evaluation.required_range import load_required_range

    peers = "any" if protocol in HEDGED else "cooperative"
    return float(max(load_required_range(config.model_path, peers=peers).r_req_nominal_m))


def run_traffic_campaign(config: TrafficCampaignConfig, out, *, samples: int | None = None,
                         workers: int | None = None, dask_local: int | None = None,
                         dask_scheduler: str | None = None, resume: bool = False, progress: bool = True,
                         in_process: bool = False) -> dict:
    """Run (or resume) a traffic campaign into ``out``; returns the run summary (module docstring)."""
    from drake_ca.evaluation.generalisation import load_policy

    out = Path(out)
    if samples is not None:
        check_range("samples", samples, 1, 10_000_000)
    cases = config.cases(samples)
    meta_path = out / "campaign.json"
    prov = {"config_sha256": config.digest(), "config_file": config.source, "model": config.model,
            "code_version": code_version()}
    if meta_path.is_file():
        doc = json.loads(meta_path.read_text())
        if not resume:
            raise ValueError(f"out={str(out)!r} already holds a campaign; pass --resume or use a new folder")
        if doc.get("kind") != "traffic" or doc.get("provenance", {}).get("config_sha256") != prov["config_sha256"]:
            raise ValueError(f"out={str(out)!r} holds a campaign of another config; use a new folder")
    else:
        doc = {"kind": "traffic", "config": config.to_dict(), "provenance": prov, "runs": []}
    out.mkdir(parents=True, exist_ok=True)
    for stale in out.rglob(".*.tmp*"):
        stale.unlink(missing_ok=True)
    write_json_atomic(meta_path, doc)
    batch, _, _, enc, _ = load_policy(config.model_path)
    ranges = {p: detection_range_of(config, p) for p in {c.protocol for c in cases}}
    chunks = plan_chunks(config, cases, out)
    total = sum(len(ix) for _, _, ix in chunks)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, unit="flight", desc=config.name, smoothing=0.05)

    def task_of(case, policy, idx) -> TrafficTask:
        return TrafficTask(policy=batch, config=enc, detection_range_m=ranges[case.protocol], uavs=config.uavs,
                           flight_time_s=config.flight_time_s, straight_uavs=config.straight_uavs(case), case=case,
                           samples=tuple((i, config.scenario_seed(case.density_per_km2, i)) for i in idx),
                           campaign_seed=config.seed)

    done = 0

    def finish(case, policy, rows) -> None:
        nonlocal done
        write_part(part_dir(out, policy, case), rows, dict(prov, case=case.name, policy=policy),
                   columns=TRAFFIC_COLUMNS, check=check_traffic_row)
        done += len(rows)
        if bar is not None:
            bar.update(len(rows))

    t0 = time.perf_counter()
    try:
        run_chunks(chunks, task_of=task_of, run=run_traffic_task, finish=finish,
                   key_prefix=f"traffic-{prov['config_sha256'][:10]}", workers=workers, dask_local=dask_local,
                   dask_scheduler=dask_scheduler, in_process=in_process)
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0
    run = {"flights": done, "wall_time_s": wall, "flights_per_s": done / wall if wall > 0 else None,
           "workers": "in-process" if in_process else (dask_scheduler or dask_local or workers),
           "resume": bool(resume), "samples_override": samples, "finished": time.strftime("%Y-%m-%dT%H:%M:%S")}
    doc["runs"].append(run)
    write_json_atomic(meta_path, doc)
    return {"out": str(out), "kind": "traffic", "cases": len(cases), "chunks": len(chunks),
            "detection_range_m": ranges, **run, "provenance": prov}


__all__ = ["HEDGE_MONITOR", "TRAFFIC_DISPLACED_M", "case_pipeline", "TRAFFIC_COLUMNS", "TrafficTask", "check_traffic_row", "detection_range_of", "flight_row",
           "run_traffic_task", "run_traffic_campaign"]
