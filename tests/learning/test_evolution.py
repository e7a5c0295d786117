"""Run loop: improvement, resume equivalence, worker-count independence, Dask, retries."""

import json
import multiprocessing
import shutil
import threading
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import matplotlib
import numpy as np
import pytest

from drake_ca.core.network import NetworkBatch, load_network
from drake_ca.learning.agent import AgentConfig
from drake_ca.learning.evolution import evaluate, run_agent

matplotlib.use("Agg")

X = np.random.default_rng(1).uniform(-1, 1, (12, 4))
TARGET = np.column_stack([2.5 + 2 * X[:, 0], 15 + 10 * X[:, 1] * X[:, 2], (X[:, 3] > 0) * 1.0])


class ToyFitness:
    """Mean normalised distance of the outputs at fixed inputs from targets (minimised)."""

    def __call__(self, genomes):
        y = NetworkBatch(genomes)(X)
        return np.abs((y - TARGET) / np.array([5.0, 30.0, 1.0])).mean(axis=(1, 2))


class FlakyFitness(ToyFitness):
    """Fails the first call on each chunk."""

    def __init__(self):
        self.seen = set()
        self.lock = threading.Lock()

    def __call__(self, genomes):
        key = id(genomes[0])
        with self.lock:
            first = key not in self.seen
            self.seen.add(key)
        if first:
            raise RuntimeError("worker died")
        return super().__call__(genomes)


CFG = AgentConfig(population=12, generations=4, eval_chunk_size=5)


def strip(history):
    return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in history]


def same(a, b):
    assert strip(a.history) == strip(b.history)
    assert a.best_genome == b.best_genome
    assert a.population == b.population
    np.testing.assert_array_equal(a.fitness, b.fitness)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref")
    return run_agent(CFG, ToyFitness(), seed=11, out_dir=out, progress=False)


def test_tiny_run_improves_or_holds():
    cfg = AgentConfig(population=10, generations=3)
    res = run_agent(cfg, ToyFitness(), seed=5, progress=False)
    best = [r["best"] for r in res.history]
    assert len(best) == 3 and all(b1 <= b0 for b0, b1 in zip(best, best[1:], strict=False))
    assert res.best_fitness == best[-1]


def test_files_written(reference):
    out = reference.out_dir
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == [
        f"gen_{i:04d}.json" for i in range(4)
    ]
    genome, doc = load_network(out / "best.json")
    assert genome == reference.best_genome and doc["metadata"]["generation"] == 3
    lines = (out / "history.csv").read_text().splitlines()
    assert len(lines) == 5 and lines[0].startswith("generation,best,mean,diversity")
    assert not list(out.rglob("*.tmp*"))


def test_same_seed_same_result_and_resume_noop(reference, tmp_path):
    same(reference, run_agent(CFG, ToyFitness(), seed=11, progress=False))
    shutil.copytree(reference.out_dir, tmp_path / "r")
    same(
        reference,
        run_agent(CFG, ToyFitness(), seed=11, out_dir=tmp_path / "r", resume=True, progress=False),
    )


def test_resume_after_kill(reference, tmp_path):
    def kill(row):
        if row["generation"] == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_agent(CFG, ToyFitness(), seed=11, out_dir=tmp_path, progress=False, on_generation=kill)
    assert len(list((tmp_path / "checkpoints").glob("gen_*.json"))) == 2
    res = run_agent(CFG, ToyFitness(), seed=11, out_dir=tmp_path, resume=True, progress=False)
    same(reference, res)
    assert (tmp_path / "best.json").read_text() == (reference.out_dir / "best.json").read_text()


def test_resume_with_deleted_checkpoint_and_stray_temp(reference, tmp_path):
    out = tmp_path / "r"
    shutil.copytree(reference.out_dir, out)
    (out / "checkpoints" / "gen_0003.json").unlink()
    (out / "checkpoints" / "gen_0002.json").unlink()
    (out / "checkpoints" / "gen_0002.json.tmp4242").write_text('{"half": ')
    same(reference, run_agent(CFG, ToyFitness(), seed=11, out_dir=out, resume=True, progress=False))


def test_resume_rejects_other_settings(reference, tmp_path):
    shutil.copytree(reference.out_dir, tmp_path / "r")
    with pytest.raises(ValueError, match="seed"):
        run_agent(CFG, ToyFitness(), seed=12, out_dir=tmp_path / "r", resume=True, progress=False)
    other = AgentConfig(population=12, generations=4, eval_chunk_size=5, weight_rate=0.2)
    with pytest.raises(ValueError, match="weight_rate"):
        run_agent(other, ToyFitness(), seed=11, out_dir=tmp_path / "r", resume=True, progress=False)


def test_worker_count_independence(reference):
    ctx = multiprocessing.get_context("fork")
    for workers in (1, 2):
        with ProcessPoolExecutor(workers, mp_context=ctx) as ex:
            same(reference, run_agent(CFG, ToyFitness(), seed=11, executor=ex, progress=False))


def test_dask_executor(reference):
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            processes=False, n_workers=2, threads_per_worker=1, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        res = run_agent(CFG, ToyFitness(), seed=11, executor=client.get_executor(), progress=False)
    same(reference, res)


def test_failed_chunks_are_resubmitted(reference):
    with ThreadPoolExecutor(2) as ex:
        same(reference, run_agent(CFG, FlakyFitness(), seed=11, executor=ex, progress=False))

    def always_fails(genomes):
        raise RuntimeError("broken")

    with ThreadPoolExecutor(2) as ex, pytest.raises(RuntimeError, match="failed 3 times"):
        evaluate(reference.population, always_fails, CFG, ex)


def test_nonfinite_fitness_replaced(reference):
    vals = evaluate(reference.population[:3], lambda g: [np.nan, 1.0, np.inf], CFG)
    assert vals.tolist() == [CFG.nonfinite_fitness, 1.0, CFG.nonfinite_fitness]


def test_plots(reference):
    from drake_ca.learning.plots import plot_convergence, plot_network

    assert plot_convergence(reference.history).get_ylabel() == "objective (m)"
    doc = json.loads((reference.out_dir / "best.json").read_text())
    assert "hidden" in plot_network(doc).get_title()
