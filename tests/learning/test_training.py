"""Training pipeline: fitness, dead workers, SIGKILL + resume through the CLI."""

import json
import os
import signal
import subprocess
import sys
import time
from decimal import Decimal
from pathlib import Path

import numpy as np
import pytest

from drake_ca.core.config import EncounterConfig
from drake_ca.core.detection import SearchConfig, detection_ranges, evaluate_at_range
from drake_ca.core.network import NetworkBatch, load_network, random_initial_genome
from drake_ca.core.paths import TRAINING_DIR
from drake_ca.learning.agent import AgentConfig
from drake_ca.learning.evolution import run_agent
from drake_ca.learning.training import RminFitness, RminTieBreakFitness, quantise_m
from drake_ca.sim.executors import RespawningProcessPool, make_executor


def _first_safe_on_a_dense_grid(genome, angle, config, points=600):
    """The smallest range of a fine log grid (r_min .. r_max) where the genome's decision is
    safe, straight from the per-range evaluation (no search); inf if none is."""
    grid = np.geomspace(config.r_min_m, config.r_max_m, points)
    ev = evaluate_at_range(NetworkBatch([genome]), np.full(points, angle), grid[None, :], config=config)
    safe = np.flatnonzero(ev.feasible[0])
    return (grid[safe[0]], grid[safe[0]] / grid[safe[0] - 1] if safe[0] else 1.0) if safe.size else (np.inf, 1.0)


def _safe_at(genome, angle, r, config) -> bool:
    ev = evaluate_at_range(NetworkBatch([genome]), np.array([angle]), np.array([[r]]), config=config)
    return bool(ev.feasible[0, 0])


@pytest.mark.slow
def test_fitness_is_r_min_by_an_independent_scan():
    """R_min (docs/model.md): the largest over the angles of the smallest safe detection range.
    Expected values come from a dense scan of the per-range evaluation, not from the search:
    R_min is the penalty exactly when some angle is never safe; otherwise it lies within one
    grid step below the largest first safe range over the angles, and the binding angle is
    safe at R_min and not just below it."""
    angles = (10.0, 90.0, 180.0)
    config = EncounterConfig()
    tol = SearchConfig().tol_m
    genomes = [random_initial_genome(s) for s in range(6)]
    values = RminTieBreakFitness(flyability="none", angles_deg=angles)(genomes)
    kinds = set()
    for genome, r_min in zip(genomes, values, strict=True):
        first = [_first_safe_on_a_dense_grid(genome, a, config) for a in angles]
        if any(np.isinf(f) for f, _ in first):
            assert r_min == config.penalty_range_m
            kinds.add("penalty")
            continue
        kinds.add("feasible")
        assert r_min < config.penalty_range_m
        f, step = max(first)  # the worst angle's first safe grid range: its r* is in (f/step, f]
        assert f / step - tol <= r_min <= f + tol
        binding = [a for a in angles if _safe_at(genome, a, r_min, config)
                   and (r_min - 2 * tol < config.r_min_m or not _safe_at(genome, a, r_min - 2 * tol, config))]
        assert binding, (r_min, first)
    assert kinds == {"penalty", "feasible"}  # both branches were exercised
    assert RminTieBreakFitness(flyability="none", angles_deg=angles)([]).shape == (0,)


@pytest.mark.slow
def test_mean_weight_adds_mean_r_star():
    genomes = [random_initial_genome(s) for s in range(3)]
    plain = RminTieBreakFitness(flyability="none", angles_deg=(30.0, 120.0))
    weighted = RminTieBreakFitness(flyability="none", angles_deg=(30.0, 120.0), mean_range_weight=0.5)
    r = detection_ranges(NetworkBatch(genomes), [30.0, 120.0]).r_star_m
    np.testing.assert_allclose(weighted(genomes), plain(genomes) + 0.5 * r.mean(axis=1))


def to_nanometre(x: float) -> float:
    """Decimal rounding to 1e-9 (half to even): an independent reference for the rounding."""
    return float(Decimal(repr(float(x))).quantize(Decimal("1e-9")))


def test_objective_is_rounded_to_a_nanometre():
    genomes = [random_initial_genome(s) for s in range(4)]
    r = detection_ranges(NetworkBatch(genomes), [30.0, 120.0]).r_star_m
    raw = r.max(axis=1) + 0.5 * r.mean(axis=1)
    got = RminTieBreakFitness(flyability="none", angles_deg=(30.0, 120.0), mean_range_weight=0.5)(genomes)
    assert got.tolist() == [to_nanometre(x) for x in raw]
    assert np.any(got != raw)  # the rounding did something
    for x in (22.578942543948795, 22.57894254394875, 0.1234567895000001, 400.0):
        assert quantise_m(x) == to_nanometre(x) == quantise_m(quantise_m(x))
    # the two machines: values 4.5e-14 apart record the same number
    assert quantise_m(22.578942543948795) == quantise_m(22.57894254394875) == 22.578942544


def test_objective_is_named_for_what_it_computes():
    f = RminTieBreakFitness(flyability="none", mean_range_weight=0.03)
    assert f.label == "R_min + 0.03 x mean r* (m), minimised"
    assert RminTieBreakFitness(flyability="none").label == "R_min + 0 x mean r* (m), minimised"
    assert f.provenance()["fitness"] == (
        "RminTieBreakFitness: R_min + mean_range_weight x mean r* (m), rounded to 1e-09 m, minimised")
    assert RminFitness is RminTieBreakFitness  # the former name still works


def test_files_with_the_former_label_still_load():
    """Run folders written before the objective was renamed keep their label and load."""
    genome, doc = load_network(TRAINING_DIR / "runs" / "agent-paper-seed0" / "best.json")
    assert doc["metadata"]["objective"] == "R_min (m), minimised"
    assert genome.n_hidden >= 0 and doc["metadata"]["fitness"] > 0


class DiesOnce:
    """Fitness whose first call in a worker process kills that process (os._exit)."""

    def __init__(self, marker: Path):
        self.marker = str(marker)
        self.inner = RminTieBreakFitness(flyability="none", angles_deg=(45.0, 180.0))

    def __call__(self, genomes):
        if not os.path.exists(self.marker):
            Path(self.marker).write_text("died")
            os._exit(1)
        return self.inner(genomes)


@pytest.mark.slow
def test_dead_worker_work_is_retried(tmp_path):
    cfg = AgentConfig(population=8, generations=2, eval_chunk_size=4)
    reference = run_agent(cfg, RminTieBreakFitness(flyability="none", angles_deg=(45.0, 180.0)), seed=3, progress=False)
    with RespawningProcessPool(2) as pool:
        res = run_agent(cfg, DiesOnce(tmp_path / "marker"), seed=3, executor=pool, progress=False)
        assert pool.respawns >= 1
    assert (tmp_path / "marker").exists()
    np.testing.assert_array_equal(res.fitness, reference.fitness)
    assert res.best_genome == reference.best_genome


def test_make_executor_rejects_bad_worker_count():
    with pytest.raises(ValueError, match="workers=0"):
        with make_executor(workers=0):
            pass


def _train(out, *extra):
    args = [sys.executable, "-m", "drake_ca.cli", "train", "--population", "10", "--generations", "6"]
    args += ["--seed", "4", "--flyability", "none", "--no-progress", "--out", str(out), *extra]
    return args


def _history(out):
    rows = (Path(out) / "history.csv").read_text().splitlines()
    header = rows[0].split(",")
    keep = [i for i, h in enumerate(header) if h != "wall_time_s"]
    return [[r.split(",")[i] for i in keep] for r in rows]


@pytest.mark.slow
def test_sigkill_then_resume_equals_uninterrupted(tmp_path):
    full = tmp_path / "full"
    done = subprocess.run(_train(full, "--json"), capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary["generations"] == 6 and summary["r_min_m"] < 400.0

    killed = tmp_path / "killed"
    proc = subprocess.Popen(_train(killed), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while not (killed / "checkpoints" / "gen_0002.json").exists():
        assert proc.poll() is None and time.time() < deadline, "run ended before it could be killed"
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    resumed = subprocess.run(_train(killed, "--resume", "--json"), capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    assert json.loads(resumed.stdout)["r_min_m"] == summary["r_min_m"]
    assert _history(killed) == _history(full)
    assert (killed / "best.json").read_text() == (full / "best.json").read_text()
