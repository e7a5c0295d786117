"""Training: the AGENT run that writes a run folder, on the paper's objective or the robust one.

The objective is the AGENT TOML's ``objective``: ``"r_star"`` (the default; the R_min tie-break
of :mod:`drake_ca.learning.fitness`) or ``"r_req"`` (R_req on the encounter distribution of the
TOML's ``[sensor]`` table, :mod:`drake_ca.learning.robust_fitness`; ``vc`` only).

A run folder's final files (``best.json``, ``history.csv``, ``run.json``, ``convergence.png``,
``best_topology.png``) are a pure function of its last checkpoint and are rewritten on
``resume`` (:mod:`drake_ca.learning.checkpoint`); every checkpoint carries the fitness's
provenance (:func:`fitness_provenance`), and ``resume`` refuses a run whose fitness differs.

Reproduction across machines: the network a seed gives is reproduced exactly; a fitness,
R_min or mean r* agrees to :data:`FITNESS_RESOLUTION_M` (docs/training.md, "Reproduction").
"""

from __future__ import annotations

import sys
from pathlib import Path

from drake_ca.core.atomic import savefig_atomic, write_json_atomic
from drake_ca.core.paths import TRAINING_DIR
from drake_ca.core.vehicle_choice import VehicleChoice
from drake_ca.learning.agent import load_agent_config
from drake_ca.learning.agent_config import load_encounter_config, load_sensor_model
from drake_ca.learning.checkpoint import run_provenance
from drake_ca.learning.evolution import format_row, run_agent
from drake_ca.learning.fitness import (  # noqa: F401  (re-exported: the run's fitness names)
    FITNESS_DECIMALS,
    FITNESS_RESOLUTION_M,
    FITNESS_VERSION,
    RminFitness,
    RminTieBreakFitness,
    fitness_provenance,
    flyability_sha256,
    quantise_m,
    recorded_ranges,
)
from drake_ca.learning.plots import plot_convergence, plot_network
from drake_ca.learning.robust_fitness import RreqFitness
from drake_ca.sim.executors import make_executor

DEFAULT_AGENT_TOML = TRAINING_DIR / "agent.toml"


def training_encounter(config_path, vehicle: VehicleChoice | None = None):
    """The TOML's ``[encounter]`` flown by ``vehicle`` (None or the paper's: the TOML's as is); a
    vertical push the vehicle cannot climb is refused (one-line InputError)."""
    encounter = load_encounter_config(config_path)
    if vehicle is None:
        return encounter
    return vehicle.flyable_encounter(encounter, source=f"{config_path}: [encounter]")


def make_fitness(config, encounter, *, flyability="default", sensor=None):
    """The run's fitness for an AgentConfig's ``objective`` (module docstring)."""
    if config.objective == "r_req":
        kwargs = {} if sensor is None else {"sensor": sensor}
        return RreqFitness(flyability=flyability, encounter=encounter, quantile=config.r_req_quantile,
                           mean_range_weight=config.mean_range_weight, **kwargs)
    return RminTieBreakFitness(flyability=flyability, mean_range_weight=config.mean_range_weight, encounter=encounter)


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
    vehicle: VehicleChoice | None = None,
) -> dict:
    """Run AGENT on the config's objective (module docstring) and write the run's files into ``out_dir``.

    ``vehicle`` (default the paper's) flies the training encounter (its cruise speed, d_col, speed
    headroom, and the flyability of its rotors); the run's provenance and ``best.json`` record it
    when it is not the paper's.

    Every file is a pure function of the last checkpoint: ``run.json``'s ``wall_time_s`` is
    the sum of the generations' recorded wall times, not this call's duration.
    """

    config = load_agent_config(config_path, population=population, generations=generations, seed=seed)
    encounter = training_encounter(config_path, vehicle)
    out = Path(out_dir)
    fitness = make_fitness(config, encounter, flyability=flyability, sensor=load_sensor_model(config_path))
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
        "objective": config.objective,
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
