"""``drake-ca evaluate``: the trained network over the test angles, against the offline optimum
and in Drake (docs/evaluation.md).

Per angle: the model's r* and its decision there (geometric search with the flyability
veto, exactly as in training); the offline optimum
(:func:`drake_ca.evaluation.offline.grid_optimum`, batched over all angles, with the model's
own decision added as a candidate so that the optimum is a true lower bound of the model's
r*) and the gap ``model - offline``; the
geometric d_min at r*; and with ``--fidelity drake|both`` the Drake minimum separation at r*
and at 0.95 r* (how tight r* is), and collisions. The Drake sweep runs on a
``concurrent.futures.ProcessPoolExecutor`` (``workers``), results kept in angle order.

Files written to ``out``: ``evaluation.csv`` (one row per angle, columns :data:`ROW_KEYS`),
``evaluation.json`` (``summary``, ``targets``, ``rows``, ``files``, ``orca``), the figures of
:mod:`drake_ca.evaluation.figures`, and, with Drake, ``replay_10deg.html`` / ``replay_180deg.html``
(meshcat) and ``trajectory_10deg.csv`` / ``trajectory_180deg.csv`` (flown paths).
"""

from __future__ import annotations

import csv
import io
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from drake_ca.core.atomic import write_json_atomic, write_text_atomic
from drake_ca.core.config import STRATEGIES, TEST_ANGLES_DEG, TRAINING_ANGLES_DEG, EncounterConfig
from drake_ca.core.detection import SearchConfig, detection_ranges
from drake_ca.core.encounter import check_angle
from drake_ca.core.errors import check_range
from drake_ca.core.family import family_of
from drake_ca.core.network import NetworkBatch, load_network
from drake_ca.core.network_io import (
    encounter_config_from_document,
    maneuver_settings,
    vehicle_settings,
)
from drake_ca.core.paths import DEFAULT_POLICY, REPO_ROOT
from drake_ca.core.vehicle_choice import VehicleChoice
from drake_ca.evaluation.figures import read_rows, read_trajectory, write_report_figures
from drake_ca.evaluation.offline import grid_optimum, vertical_optimum
from drake_ca.evaluation.orca import DEFAULT_ORCA_ANGLES, required_ranges
from drake_ca.flyability.spec import load_flyability
from drake_ca.learning.training import first_feasible_generation
from drake_ca.sim.simulation import simulate
from drake_ca.systems.uav import DEFAULT_CONTROLLER

DEFAULT_REPORT = Path("drake-ca-report")
"""Where ``evaluate`` writes by default (relative to the working folder): not the committed
``training/report``, which is only overwritten when passed as ``out_dir``."""
FIDELITIES = ("geometric", "drake", "both")
REPLAY_ANGLES_DEG = (10.0, 180.0)
TIGHTNESS_FACTOR = 0.95
GAP_TARGET_M = 1.0
ROW_KEYS = (
    "angle_deg", "training_angle", "model_strategy", "model_magnitude", "model_r_star_m", "model_feasible",
    "geometric_d_min_m", "offline_strategy", "offline_magnitude", "offline_r_star_m", "gap_m",
    "drake_min_sep_m", "drake_collided", "drake_min_sep_095_m", "drake_collided_095",
    "drake_max_tracking_error_m",
)
"""Columns of ``evaluation.csv`` and keys of each ``rows`` entry of ``evaluation.json``."""
SUMMARY_KEYS = (
    "policy", "n_angles", "fidelity", "r_min_test_m", "r_min_training_m", "worst_gap_m",
    "worst_gap_angle_deg", "mean_gap_m", "geometric_violations", "drake_angles", "drake_collisions",
    "drake_collisions_095", "drake_min_sep_min_m", "first_feasible_generation", "hidden_nodes",
    "wall_time_s",
)
"""Keys of ``evaluation.json``'s ``summary``."""


def load_policy(path=None):
    """``(NetworkBatch, genome, document, config, path)`` of a network file.

    Raises:
        ValueError: the file is missing (the message says how to make one) or malformed.
    """

    path = Path(DEFAULT_POLICY if path is None else path)
    if not path.is_file():
        raise ValueError(
            f"policy file {str(path)!r} does not exist; train one (drake-ca train) or pass --policy FILE")
    try:
        genome, doc = load_network(path)
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"policy file {str(path)!r} cannot be read: {exc}") from exc
    config = encounter_config_from_document(doc)  # input scaling and maneuver family
    return NetworkBatch([genome]), genome, doc, config, path


def find_history(policy_path: Path) -> Path | None:
    """The run's history CSV beside a network file (``agent_history.csv`` or ``history.csv``)."""
    stem = policy_path.stem
    names = [f"{stem.removesuffix('_best')}_history.csv", "agent_history.csv", "history.csv"]
    for name in names:
        cand = policy_path.parent / name
        if cand.is_file():
            return cand
    return None


def _drake_job(job: dict) -> dict:
    """One Drake encounter (worker process): the summary numbers only."""

    res = simulate(angle_deg=job["angle_deg"], range_m=job["range_m"], policy=job["policy"],
                   encounter_config=job["config"], html=job.get("html"), log_csv=job.get("log_csv"),
                   controller=job.get("controller", DEFAULT_CONTROLLER))
    return {"angle_deg": job["angle_deg"], "range_m": job["range_m"],
            "min_separation_m": float(res.min_separation_m), "collided": bool(res.collided),
            "max_tracking_error_m": float(max(res.max_tracking_error_m.values())),
            "wall_time_s": float(res.wall_time_s)}


def run_jobs(jobs: list[dict], *, workers: int = 2, progress: bool = True, desc: str = "drake") -> list[dict]:
    """Run Drake jobs in a process pool (or in process for ``workers == 1``), in order."""
    check_range("workers", workers, 1, 256)
    from tqdm import tqdm

    bar = tqdm(total=len(jobs), desc=desc, disable=not progress, file=sys.stderr, leave=False)
    out: list = [None] * len(jobs)
    try:
        if workers == 1 or len(jobs) <= 1:
            for i, job in enumerate(jobs):
                out[i] = _drake_job(job)
                bar.update()
            return out
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(max_workers=int(workers)) as pool:
            futures = {pool.submit(_drake_job, job): i for i, job in enumerate(jobs)}
            for fut in as_completed(futures):
                out[futures[fut]] = fut.result()
                bar.update()
        return out
    finally:
        bar.close()


def _fmt(v):
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v) if isinstance(v, float) else str(v)


def rows_csv(rows) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(ROW_KEYS)
    for r in rows:
        writer.writerow([_fmt(r[k]) for k in ROW_KEYS])
    return buf.getvalue()


def _clean(v):
    """JSON-safe: NaN/inf -> None, numpy -> python."""
    if isinstance(v, (np.generic,)):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def evaluate(*, policy=None, angles=None, fidelity: str = "both", out_dir=DEFAULT_REPORT,
             workers: int = 2, grid_points: int = 501, drake_angles=None, orca: bool = False,
             orca_angles=None, history=None, progress: bool = True, replays: bool = True,
             log=None, controller: str = DEFAULT_CONTROLLER, flyability: str = "default",
             vehicle: VehicleChoice | None = None) -> dict:
    """Evaluate a network (see the module docstring); return the ``evaluation.json`` document.

    Args:
        policy: network JSON path (default ``training/models/agent_best.json``).
        angles: test angles (default 1, 2, ..., 180).
        fidelity: ``geometric``, ``drake`` or ``both`` (Drake adds the simulated columns; the
            geometric columns are always computed since Drake runs at the geometric r*).
        drake_angles: subset of ``angles`` simulated in Drake (default: all).
        controller: the tracking controller flown in Drake (``pd`` or ``flatness``); the
            flyability models ``flyability`` must be the ones fitted for it.
        orca: also find ORCA's required detection range (:mod:`drake_ca.evaluation.orca`) on ``orca_angles``
            (the paper's vehicle only).
        vehicle: the vehicle both UAVs are (its encounter, flyability and rotor lag); default the
            one the network file records (``vehicle``; the paper's when it records none).
    """
    if fidelity not in FIDELITIES:
        raise ValueError(f"fidelity={fidelity!r} is not allowed; use one of {', '.join(FIDELITIES)}")
    check_range("grid_points", grid_points, 2, 100_000)
    check_range("workers", workers, 1, 256)
    log = log or (lambda msg: print(msg, file=sys.stderr, flush=True) if progress else None)
    t_start = time.perf_counter()
    batch, genome, doc, config, policy_path = load_policy(policy)
    if vehicle is not None and not vehicle.is_default:
        config = vehicle.flyable_encounter(config, source=f"policy {str(policy_path)!r}")
    if orca and config.vehicle != EncounterConfig().vehicle:
        raise ValueError("orca=True flies the paper's vehicle (the ORCA baseline has no other); "
                         "drop it for another vehicle")
    angles = TEST_ANGLES_DEG.copy() if angles is None else np.atleast_1d(np.asarray(angles, dtype=float))

    check_angle(angles)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)

    fly = load_flyability(flyability, encounter=config)
    walls = {}
    t0 = time.perf_counter()
    model = detection_ranges(batch, angles, config=config, search=SearchConfig(), flyability=fly)
    walls["model_geometric_s"] = time.perf_counter() - t0
    log(f"model r*: {angles.size} angles in {walls['model_geometric_s']:.1f} s")
    t0 = time.perf_counter()
    if family_of(config).dimensions == 3:  # the vertical family's optimum is over its magnitude
        offline = vertical_optimum(angles, points=grid_points, config=config, flyability=fly)
    else:
        offline = grid_optimum(angles, points=grid_points, config=config, flyability=fly,
                               extra=(model.strategy[0], model.magnitude[0]))
    walls["offline_grid_s"] = time.perf_counter() - t0
    log(f"offline grid ({grid_points} magnitudes per strategy): {walls['offline_grid_s']:.1f} s")
    d_col = config.collision_distance_m
    rows = []
    training = set(TRAINING_ANGLES_DEG.tolist())
    for i, a in enumerate(angles):
        r_model = float(model.r_star_m[0, i])
        off = offline[i]
        rows.append({
            "angle_deg": float(a), "training_angle": float(a) in training,
            "model_strategy": STRATEGIES[int(model.strategy[0, i])],
            "model_magnitude": float(model.magnitude[0, i]), "model_r_star_m": r_model,
            "model_feasible": bool(model.feasible[0, i]),
            "geometric_d_min_m": _clean(float(model.d_min_m[0, i])),
            "offline_strategy": off.strategy, "offline_magnitude": off.magnitude,
            "offline_r_star_m": off.r_star_m, "gap_m": r_model - off.r_star_m,
            "drake_min_sep_m": None, "drake_collided": None, "drake_min_sep_095_m": None,
            "drake_collided_095": None, "drake_max_tracking_error_m": None,
        })
    files = []
    trajectories = {}
    do_drake = fidelity in ("drake", "both")
    if do_drake:
        sim_set = angles if drake_angles is None else np.atleast_1d(np.asarray(drake_angles, dtype=float))
        idx = [i for i, a in enumerate(angles) if a in set(sim_set.tolist()) and rows[i]["model_feasible"]]
        jobs = []
        for i in idx:
            for factor in (1.0, TIGHTNESS_FACTOR):
                jobs.append({"angle_deg": rows[i]["angle_deg"], "range_m": factor * rows[i]["model_r_star_m"],
                             "policy": str(policy_path), "config": config,
                             "controller": controller})
        t0 = time.perf_counter()
        results = run_jobs(jobs, workers=workers, progress=progress)
        walls["drake_sweep_s"] = time.perf_counter() - t0
        walls["drake_encounters"] = len(jobs)
        log(f"drake: {len(jobs)} encounters in {walls['drake_sweep_s']:.1f} s ({workers} workers)")
        for k, i in enumerate(idx):
            at, tight = results[2 * k], results[2 * k + 1]
            rows[i].update(drake_min_sep_m=at["min_separation_m"], drake_collided=at["collided"],
                           drake_min_sep_095_m=tight["min_separation_m"], drake_collided_095=tight["collided"],
                           drake_max_tracking_error_m=at["max_tracking_error_m"])
        if replays:
            t0 = time.perf_counter()
            rep_jobs = []
            for a in REPLAY_ANGLES_DEG:
                hit = [r for r in rows if r["angle_deg"] == a and r["model_feasible"]]
                if hit:
                    tag = f"{a:g}deg"
                    rep_jobs.append({"angle_deg": a, "range_m": hit[0]["model_r_star_m"], "policy": str(policy_path),
                                     "config": config, "controller": controller,
                                     "html": str(out / f"replay_{tag}.html"),
                                     "log_csv": str(out / f"trajectory_{tag}.csv")})
            run_jobs(rep_jobs, workers=min(workers, len(rep_jobs) or 1), progress=False)

            for job in rep_jobs:
                files += [job["html"], job["log_csv"]]
                trajectories[job["angle_deg"]] = read_trajectory(job["log_csv"])
            walls["replays_s"] = time.perf_counter() - t0
    orca_rows = None
    if orca:

        t0 = time.perf_counter()
        orca_rows = required_ranges(DEFAULT_ORCA_ANGLES if orca_angles is None else orca_angles,
                                    workers=workers, progress=progress, controller=controller)
        walls["orca_s"] = time.perf_counter() - t0
        log(f"orca: {len(orca_rows)} angles in {walls['orca_s']:.1f} s")
        model_at = {r["angle_deg"]: r for r in rows}
        for o in orca_rows:
            m = model_at.get(float(o["angle_deg"]))
            o["model_r_star_m"] = None if m is None else m["model_r_star_m"]
            o["offline_r_star_m"] = None if m is None else m["offline_r_star_m"]
    hist_path = Path(history) if history is not None else find_history(policy_path)
    history_rows = None
    if hist_path is not None and hist_path.is_file():

        history_rows = read_rows(hist_path)

    files += write_report_figures(out, rows, collision_distance_m=d_col, orca=orca_rows,
                                  trajectories=trajectories, history=history_rows, genome=genome,
                                  training_angles=TRAINING_ANGLES_DEG)
    summary = summarise(rows, config=config, fidelity=fidelity, policy_path=policy_path, genome=genome,
                        history_rows=history_rows)
    summary["wall_time_s"] = time.perf_counter() - t_start
    summary["wall_times_s"] = walls
    summary["history"] = None if hist_path is None else str(hist_path)
    targets = {
        "zero_drake_collisions": None if summary["drake_angles"] == 0 else summary["drake_collisions"] == 0,
        "gap_at_most_1m_everywhere": bool(summary["worst_gap_m"] <= GAP_TARGET_M),
        "gap_target_m": GAP_TARGET_M,
        "paper_gap_claim": "< 2 m except above 140 deg (six angles, PSO)",
    }
    payload = {"summary": summary, "targets": targets, "rows": [{k: _clean(r[k]) for k in ROW_KEYS} for r in rows],
               "orca": orca_rows, "config": {"collision_distance_m": d_col, "grid_points": grid_points,
                                             "separation_margin_m": getattr(config, "separation_margin_m", 0.0),
                                             "tightness_factor": TIGHTNESS_FACTOR, "workers": workers,
                                             "controller": controller, "flyability": str(flyability),
                                             "maneuver": maneuver_settings(config),
                                             **({"vehicle": vehicle_settings(config)}
                                                if config.vehicle != EncounterConfig().vehicle else {})}}
    files += [str(out / "evaluation.csv"), str(out / "evaluation.json")]
    payload["files"] = files
    write_text_atomic(out / "evaluation.csv", rows_csv(rows))
    write_json_atomic(out / "evaluation.json", payload)
    return payload


def summarise(rows, *, config: EncounterConfig, fidelity: str, policy_path, genome, history_rows) -> dict:
    """The ``summary`` block (keys :data:`SUMMARY_KEYS`)."""
    r = np.array([row["model_r_star_m"] for row in rows])
    gap = np.array([row["gap_m"] for row in rows])
    training = np.array([row["training_angle"] for row in rows])
    d_col = config.collision_distance_m
    geo = [row["geometric_d_min_m"] for row in rows if row["model_feasible"]]
    drake_rows = [row for row in rows if row["drake_min_sep_m"] is not None]
    k = int(np.argmax(gap))
    first = None
    if history_rows:

        first = first_feasible_generation([{"generation": int(h["generation"]), "best": float(h["best"])}
                                           for h in history_rows], penalty_m=config.penalty_range_m)
    try:
        rel = os.path.relpath(policy_path, REPO_ROOT)
    except ValueError:
        rel = str(policy_path)
    return {
        "policy": rel if not rel.startswith("..") else str(policy_path),
        "n_angles": len(rows), "fidelity": fidelity,
        "r_min_test_m": float(r.max()),
        "r_min_training_m": float(r[training].max()) if training.any() else None,
        "worst_gap_m": float(gap[k]), "worst_gap_angle_deg": rows[k]["angle_deg"],
        "mean_gap_m": float(gap.mean()),
        "geometric_violations": int(sum(d < d_col for d in geo)) + int(sum(not row["model_feasible"] for row in rows)),
        "drake_angles": len(drake_rows),
        "drake_collisions": int(sum(bool(row["drake_collided"]) for row in drake_rows)),
        "drake_collisions_095": int(sum(bool(row["drake_collided_095"]) for row in drake_rows)),
        "drake_min_sep_min_m": min((row["drake_min_sep_m"] for row in drake_rows), default=None),
        "first_feasible_generation": first, "hidden_nodes": int(genome.n_hidden),
    }


def format_evaluation(payload: dict) -> str:
    s, t = payload["summary"], payload["targets"]
    lines = [
        f"policy {s['policy']}: {s['n_angles']} angles, fidelity {s['fidelity']}",
        f"R_min over the test angles {s['r_min_test_m']:.3f} m (training angles {s['r_min_training_m']})",
        f"worst gap model - offline {s['worst_gap_m']:.3f} m at {s['worst_gap_angle_deg']:g} deg "
        f"(mean {s['mean_gap_m']:.3f} m); target <= {t['gap_target_m']} m: {t['gap_at_most_1m_everywhere']}",
        f"geometric violations {s['geometric_violations']}",
    ]
    if s["drake_angles"]:
        lines.append(f"Drake: {s['drake_collisions']} collisions over {s['drake_angles']} angles at r* "
                     f"(min separation {s['drake_min_sep_min_m']:.3f} m); {s['drake_collisions_095']} at 0.95 r*")
    if payload.get("orca"):
        lines.append("ORCA required range (m): " + ", ".join(
            f"{o['angle_deg']:g} deg {o['required_range_m']}" for o in payload["orca"]))
    lines.append(f"wall time {s['wall_time_s']:.1f} s; wrote {len(payload['files'])} files")
    return "\n".join(lines)


__all__ = ["DEFAULT_POLICY", "ROW_KEYS", "SUMMARY_KEYS", "evaluate", "find_history", "load_policy", "run_jobs"]
