"""Training: the R_min tie-break objective and the AGENT run that writes a run folder.

The fitness of a genome (:class:`RminTieBreakFitness`) is R_min + ``mean_range_weight`` x
mean r*, rounded to :data:`FITNESS_RESOLUTION_M`. R_min = max over the 36 training angles of
r*_theta, from the batched geometric search with the flyability veto (a
:mod:`drake_ca.flyability.spec`; by default the rotor-thrust predicate) vetoing maneuvers the
controller cannot fly (docs/model.md, Training objective). Lower is better; 400 m is the penalty.

A run folder's final files (``best.json``, ``history.csv``, ``run.json``, ``convergence.png``,
``best_topology.png``) are a pure function of its last checkpoint and are rewritten on
``resume`` (:mod:`drake_ca.learning.checkpoint`); every checkpoint carries the fitness's
provenance (:func:`fitness_provenance`), and ``resume`` refuses a run whose fitness differs.

Reproduction across machines: the network a seed gives is reproduced exactly; a fitness,
R_min or mean r* agrees to :data:`FITNESS_RESOLUTION_M` (docs/training.md, "Reproduction").
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drake_ca.core.atomic import savefig_atomic, write_json_atomic
from drake_ca.core.config import TRAINING_ANGLES_DEG, EncounterConfig
from drake_ca.core.detection import SearchConfig, detection_ranges
from drake_ca.core.network import NetworkBatch
from drake_ca.core.paths import TRAINING_DIR
from drake_ca.flyability.spec import FlyabilitySpec, load_flyability
from drake_ca.learning.agent import load_agent_config
from drake_ca.learning.agent_config import load_encounter_config
from drake_ca.learning.checkpoint import run_provenance
from drake_ca.learning.evolution import format_row, run_agent
from drake_ca.learning.plots import plot_convergence, plot_network
from drake_ca.sim.executors import make_executor

DEFAULT_AGENT_TOML = TRAINING_DIR / "agent.toml"
FITNESS_VERSION = 2
"""Version of what :class:`RminTieBreakFitness` computes. Bump it whenever a change to the
fitness code (the search, the veto, the objective) changes fitness values: checkpoints record
it and ``resume`` refuses a checkpoint of another version. 2: values rounded to
:data:`FITNESS_RESOLUTION_M`."""
FITNESS_DECIMALS = 9
FITNESS_RESOLUTION_M = 10.0**-FITNESS_DECIMALS
"""Resolution of every fitness value and of the recorded R_min and mean r* (m): 1e-9 m.

They are rounded to it where they enter selection and the run's files, so that they do not
carry the last bits that differ between machines. Those differences are about 1e-13 m at
R_min ~ 20 m (a few ulp: numpy's AVX-512, AVX2 and baseline code paths for exp, log, sin, ...
round differently; docs/training.md), 10,000 times below the resolution; the resolution is a
million times finer than the r* search's tolerance (1 mm) and than anything physical."""


def quantise_m(value):
    """``value`` (m, a number or an array) rounded to :data:`FITNESS_RESOLUTION_M`.

    ``np.round`` computes ``rint(x * 1e9) / 1e9``: three IEEE operations, each correctly
    rounded, so the result has the same bits on every machine for the same ``x``.
    """
    return np.round(value, FITNESS_DECIMALS)


@dataclass(frozen=True)
class RminTieBreakFitness:
    """Picklable fitness: list of genomes -> R_min + ``mean_range_weight`` x mean r* per
    genome (m), rounded to :data:`FITNESS_RESOLUTION_M`; deterministic.

    Attributes:
        flyability: a :class:`~drake_ca.flyability.spec.FlyabilitySpec` or its name
            (``"default"`` = ``"flat"``, ``"classifier"``, ``"none"`` or a models folder;
            loaded once per process).
        angles_deg: training angles.
        encounter: encounter configuration.
        search: r* search settings.
    """

    flyability: str | FlyabilitySpec = "default"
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
                flyability=load_flyability(self.flyability, encounter=self.encounter),
            )

    def objective(self, result) -> np.ndarray:
        """R_min + mean_range_weight x mean r*, per policy of a search result, rounded to
        :data:`FITNESS_RESOLUTION_M` (the value selection compares and the files record)."""
        return quantise_m(result.r_min() + self.mean_range_weight * result.r_star_m.mean(axis=-1))

    @property
    def label(self) -> str:
        """What the values are, as ``best.json`` records it."""
        return f"R_min + {self.mean_range_weight:g} x mean r* (m), minimised"

    def provenance(self) -> dict:
        """What the values mean (:func:`fitness_provenance`), for the run's checkpoints."""
        return fitness_provenance(self)

    def __call__(self, genomes) -> np.ndarray:

        if len(genomes) == 0:
            return np.zeros(0)
        return self.objective(self.search_ranges(NetworkBatch(list(genomes))))

    def ranges(self, genome):
        """(R_min, per-angle r*) of one genome searched alone, unrounded, for reports
        (:func:`recorded_ranges` gives the numbers a run records)."""

        res = self.search_ranges(NetworkBatch([genome]))
        return float(res.r_min()[0]), res.r_star_m[0]


def flyability_sha256(spec) -> str:
    """The ``flyability_sha256`` a checkpoint records for ``spec``:
    :meth:`drake_ca.flyability.spec.FlyabilitySpec.sha256` (ModelFileError if its files are
    missing)."""
    return FlyabilitySpec.parse(spec).sha256()


RminFitness = RminTieBreakFitness
"""The former name (it computes more than R_min), kept for existing callers."""


def recorded_ranges(r_min_m: float, r_star_m) -> dict:
    """``r_min_m`` and ``mean_r_star_m`` as a run's summary records them (rounded to
    :data:`FITNESS_RESOLUTION_M`)."""
    return {
        "r_min_m": float(quantise_m(r_min_m)),
        "mean_r_star_m": float(quantise_m(np.mean(r_star_m))),
    }


def fitness_provenance(fitness: RminTieBreakFitness) -> dict:
    """What the fitness values of a run mean, recorded in every checkpoint (through
    :func:`drake_ca.learning.checkpoint.run_provenance`)."""
    return {
        "fitness": "RminTieBreakFitness: R_min + mean_range_weight x mean r* (m), "
                   f"rounded to {FITNESS_RESOLUTION_M:g} m, minimised",
        "fitness_version": FITNESS_VERSION,
        "flyability_sha256": flyability_sha256(fitness.flyability),
        "angles_deg": [float(a) for a in fitness.angles_deg],
        "objective": {
            "mean_range_weight": float(fitness.mean_range_weight),
            "encounter": dataclasses.asdict(fitness.encounter),
            "search": dataclasses.asdict(fitness.search),
        },
    }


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
    """Run AGENT on the R_min tie-break objective and write the run's files into ``out_dir``.

    Every file is a pure function of the last checkpoint: ``run.json``'s ``wall_time_s`` is
    the sum of the generations' recorded wall times, not this call's duration.
    """

    config = load_agent_config(config_path, population=population, generations=generations, seed=seed)
    encounter = load_encounter_config(config_path)
    out = Path(out_dir)
    fitness = RminTieBreakFitness(flyability=flyability, mean_range_weight=config.mean_range_weight,
                                  encounter=encounter)
    provenance = run_provenance(config, fitness)  # validates the flyability models before any work
    out.mkdir(parents=True, exist_ok=True)
    stream = sys.stderr if log_stream is None else log_stream

    def on_generation(row):
        print(format_row(row), file=stream, flush=True)

    with make_executor(workers=workers, dask_local=dask_local, dask_scheduler=dask_scheduler) as executor:
        result = run_agent(
            config, fitness, executor=executor, out_dir=out, resume=resume, progress=progress,
            on_generation=on_generation,
        )
    wall = float(sum(row["wall_time_s"] for row in result.history))
    penalty = fitness.encounter.penalty_range_m
    summary = {
        "fitness": result.best_fitness,
        **recorded_ranges(*fitness.ranges(result.best_genome)),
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
        "provenance": provenance,
    }
    summary["figures"] = write_run_figures(out, result.history, result.best_genome)
    write_json_atomic(out / "run.json", summary)
    return summary
