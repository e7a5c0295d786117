"""Training: R_min fitness, executors (local processes or Dask), ``drake-ca train``.

The fitness of a genome is R_min = max over the 36 training angles of r*_theta, from the
batched geometric search with the flyability classifier vetoing maneuvers the controller
cannot fly (DESIGN.md, Training objective). Lower is better; 400 m is the penalty.
"""

from __future__ import annotations

import contextlib
import json
import sys
import time
from concurrent.futures import Executor, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drake_ca.cli.util import emit
from drake_ca.core.atomic import savefig_atomic, write_json_atomic
from drake_ca.core.config import TRAINING_ANGLES_DEG, EncounterConfig
from drake_ca.core.detection import SearchConfig, detection_ranges
from drake_ca.core.errors import check_range

DEFAULT_AGENT_TOML = Path(__file__).resolve().parents[2] / "training" / "agent.toml"

_FLYABILITY_CACHE: dict = {}


def load_flyability(spec: str):
    """``"none"`` (no veto), ``"default"`` (the committed classifier) or a models folder."""
    if spec == "none":
        return None
    if spec not in _FLYABILITY_CACHE:
        from drake_ca.flyability.classifier import FlyabilityModel, default_flyability

        _FLYABILITY_CACHE[spec] = default_flyability() if spec == "default" else FlyabilityModel.load(spec)
    return _FLYABILITY_CACHE[spec]


@dataclass(frozen=True)
class RminFitness:
    """Picklable fitness: list of genomes -> R_min per genome (m), deterministic.

    Attributes:
        flyability: ``"default"``, ``"none"`` or a models folder (loaded once per process).
        angles_deg: training angles.
        encounter: encounter configuration.
        search: r* search settings.
    """

    flyability: str = "default"
    angles_deg: tuple = tuple(TRAINING_ANGLES_DEG.tolist())
    encounter: EncounterConfig = field(default_factory=EncounterConfig)
    search: SearchConfig = field(default_factory=SearchConfig)
    mean_range_weight: float = 0.0

    def search_ranges(self, policy):
        """The batched r* search of a batch policy at the training angles (a DetectionResult).

        One BLAS thread: the batched matrices are small (threads only add overhead), and the
        result then cannot depend on the machine's core count.
        """
        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=1):
            return detection_ranges(
                policy,
                np.asarray(self.angles_deg),
                config=self.encounter,
                search=self.search,
                flyability=load_flyability(self.flyability),
            )

    def objective(self, result) -> np.ndarray:
        """R_min + mean_range_weight x mean r*, per policy of a search result."""
        return result.r_min() + self.mean_range_weight * result.r_star_m.mean(axis=-1)

    def __call__(self, genomes) -> np.ndarray:
        from drake_ca.core.network import NetworkBatch

        if len(genomes) == 0:
            return np.zeros(0)
        return self.objective(self.search_ranges(NetworkBatch(list(genomes))))

    def ranges(self, genome):
        """(R_min, per-angle r*) of one genome, for reports."""
        from drake_ca.core.network import NetworkBatch

        res = self.search_ranges(NetworkBatch([genome]))
        return float(res.r_min()[0]), res.r_star_m[0]


class RespawningProcessPool(Executor):
    """A local process pool that replaces itself when a worker process dies.

    A dead worker breaks a ``ProcessPoolExecutor`` for good: every pending future fails with
    ``BrokenProcessPool``. The run loop resubmits failed chunks; this pool then starts a
    fresh set of processes, so the work is retried and nothing is lost.
    """

    def __init__(self, max_workers: int):
        self._max_workers = int(max_workers)
        self._pool = ProcessPoolExecutor(max_workers=self._max_workers)
        self.respawns = 0

    def submit(self, fn, /, *args, **kwargs):
        try:
            return self._pool.submit(fn, *args, **kwargs)
        except BrokenProcessPool:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = ProcessPoolExecutor(max_workers=self._max_workers)
            self.respawns += 1
            return self._pool.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._pool.shutdown(wait=wait, cancel_futures=cancel_futures)


@contextlib.contextmanager
def make_executor(*, workers: int = 1, dask_local: int | None = None, dask_scheduler: str | None = None):
    """A ``concurrent.futures`` executor: None (in process), local processes, or Dask."""
    if dask_local is not None or dask_scheduler is not None:
        from distributed import Client, LocalCluster

        if dask_scheduler is not None:
            client = Client(dask_scheduler)
            cluster = None
        else:
            check_range("dask_local", dask_local, 1, 1024)
            cluster = LocalCluster(n_workers=int(dask_local), threads_per_worker=1, processes=True, dashboard_address=None)
            client = Client(cluster)
        try:
            yield client.get_executor()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
        return
    check_range("workers", workers, 1, 1024)
    if workers == 1:
        yield None
        return
    with RespawningProcessPool(int(workers)) as pool:
        yield pool


def first_feasible_generation(history, *, penalty_m: float) -> int | None:
    """The first generation whose best R_min is below the penalty (paper: 3)."""
    for row in history:
        if row["best"] < penalty_m:
            return int(row["generation"])
    return None


def write_run_figures(out: Path, history, best_genome) -> list[str]:
    """Convergence history and best topology pictures (paper figure 7)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from drake_ca.learning.plots import plot_convergence, plot_network

    files = []
    fig, ax = plt.subplots(figsize=(6, 4))
    plot_convergence(history, ax=ax)
    fig.tight_layout()
    files.append(str(savefig_atomic(fig, out / "convergence.png", dpi=120)))
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4))
    plot_network(best_genome, ax=ax)
    fig.tight_layout()
    files.append(str(savefig_atomic(fig, out / "best_topology.png", dpi=120)))
    plt.close(fig)
    return files


def train(
    *,
    config_path=DEFAULT_AGENT_TOML,
    out_dir,
    seed: int | None = None,
    population: int | None = None,
    generations: int | None = None,
    workers: int = 1,
    dask_local: int | None = None,
    dask_scheduler: str | None = None,
    resume: bool = False,
    flyability: str = "default",
    progress: bool = True,
    log_stream=None,
) -> dict:
    """Run AGENT on the R_min fitness and write the run's files into ``out_dir``."""
    from drake_ca.learning.agent import load_agent_config
    from drake_ca.learning.evolution import format_row, run_agent

    config = load_agent_config(config_path, population=population, generations=generations, seed=seed)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fitness = RminFitness(flyability=flyability, mean_range_weight=config.mean_range_weight)
    stream = sys.stderr if log_stream is None else log_stream

    def on_generation(row):
        print(format_row(row), file=stream, flush=True)

    t0 = time.perf_counter()
    with make_executor(workers=workers, dask_local=dask_local, dask_scheduler=dask_scheduler) as executor:
        result = run_agent(
            config, fitness, executor=executor, out_dir=out, resume=resume, progress=progress, on_generation=on_generation
        )
    wall = time.perf_counter() - t0
    penalty = fitness.encounter.penalty_range_m
    r_min, r_star = fitness.ranges(result.best_genome)
    summary = {
        "fitness": result.best_fitness,
        "r_min_m": r_min,
        "mean_r_star_m": float(np.mean(r_star)),
        "mean_range_weight": config.mean_range_weight,
        "generations": len(result.history),
        "population": config.population,
        "seed": config.seed,
        "first_feasible_generation": first_feasible_generation(result.history, penalty_m=penalty),
        "hidden_nodes": result.best_genome.n_hidden,
        "wall_time_s": wall,
        "flyability": flyability,
        "out_dir": str(out),
        "best": str(out / "best.json"),
    }
    summary["figures"] = write_run_figures(out, result.history, result.best_genome)
    write_json_atomic(out / "run.json", summary)
    return summary


def _cmd_train(args) -> None:
    if args.baseline == "neat-python":
        from drake_ca.learning.neat_baseline import train_neat

        summary = train_neat(
            out_dir=args.out, seed=args.seed, population=args.population, generations=args.generations, flyability=args.flyability
        )
    else:
        summary = train(
            config_path=args.config,
            out_dir=args.out,
            seed=args.seed,
            population=args.population,
            generations=args.generations,
            workers=args.workers,
            dask_local=args.dask_local,
            dask_scheduler=args.dask_scheduler,
            resume=args.resume,
            flyability=args.flyability,
            progress=not args.no_progress,
        )
    text = json.dumps(summary, indent=1)
    emit(args, summary, text)


def add_train_subcommands(sub) -> None:
    p = sub.add_parser("train", help="evolve the avoidance network with AGENT")
    p.add_argument("--config", default=str(DEFAULT_AGENT_TOML), help="AGENT TOML config")
    p.add_argument("--population", type=int, help="override the config's population")
    p.add_argument("--generations", type=int, help="override the config's generations")
    p.add_argument("--seed", type=int, help="override the config's seed")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--workers", type=int, default=1, help="local worker processes")
    group.add_argument("--dask-local", type=int, help="start a local Dask cluster of K workers")
    group.add_argument("--dask-scheduler", help="address of a running Dask scheduler")
    p.add_argument("--out", default="training/runs/latest", help="output folder")
    p.add_argument("--resume", action="store_true", help="continue from the last checkpoint in --out")
    p.add_argument("--flyability", default="default", help="'default' classifier, 'none', or a models folder")
    p.add_argument("--baseline", choices=["agent", "neat-python"], default="agent", help="learning method")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_train)
