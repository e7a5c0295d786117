"""NEAT baseline: the same R_min fitness and budget as AGENT, evolved by neat-python 2.0.

neat-python is an optional dependency (``pip install drake-ca[baseline]``); it is imported
inside the functions that need it.

Setup (see ``docs/baseline.md``):

* configuration ``training/neat.cfg`` (``pop_size`` is overridden by ``population``);
  4 inputs, 3 outputs, feed-forward, inputs initially connected straight to the outputs;
* output nodes always use the identity activation (forced after creation and after every
  mutation) and their raw values go through :func:`drake_ca.core.network.scale_outputs`, the
  output scaling of AGENT's networks;
* fitness = -objective (neat maximises), the objective of
  :class:`drake_ca.learning.training.RminTieBreakFitness` with its settings: the 36 training
  angles, the same encounter, search and flyability veto (``mean_range_weight`` > 0 adds
  AGENT's mean-r* tie-break to R_min), rounded as AGENT's;
* one :func:`drake_ca.core.detection.detection_ranges` call scores a whole generation (or one
  chunk per worker) through :class:`NeatBatch`, a vectorised batch policy;
* genomes kept unchanged from the previous generation (neat's elites) keep their fitness
  and are not evaluated again (the fitness is deterministic).

Determinism: neat-python draws every random number from Python's global ``random`` module.
:func:`train_neat` seeds it with ``random.seed(seed)`` (and restores the caller's
``random`` state afterwards), builds a fresh ``neat.Config`` per run (neat keeps node and
innovation counters in it), and the fitness is deterministic and independent of the chunks,
so a given seed, population, generations and config give the same run in any process and
with any number of workers (timing columns aside).

Files in ``out_dir``: ``history.csv`` (generation, best and mean objective, species, ...),
``best.json`` (best genome as data: nodes, connections, weights), ``neat.cfg`` (the
configuration used), ``convergence.png`` and ``run.json`` (the summary returned).

Layout: this module holds the run (:func:`train_neat`) and re-exports the public names of
:mod:`drake_ca.learning.neat_policy` (genome compilation, :class:`NeatBatch`,
:class:`NeatRminFitness`) and :mod:`drake_ca.learning.neat_io` (neat config, genome documents,
history and figure files), so ``from drake_ca.learning.neat_baseline import ...`` keeps working.
"""

from __future__ import annotations

import random
import sys
import time
from pathlib import Path

import numpy as np

from drake_ca.core.atomic import write_json_atomic, write_text_atomic
from drake_ca.core.errors import check_range
from drake_ca.learning.neat_io import (
    DEFAULT_NEAT_CFG,
    HISTORY_COLUMNS,
    NEAT_SCHEMA,
    genome_document,
    hidden_nodes,
    load_neat_config,
    write_convergence,
    write_history,
)
from drake_ca.learning.neat_policy import (
    NeatBatch,
    NeatRminFitness,
    compile_genome,
    reference_outputs,
    require_neat,
)
from drake_ca.learning.training import (
    RminTieBreakFitness,
    first_feasible_generation,
    recorded_ranges,
)
from drake_ca.sim.executors import make_executor

NONFINITE_R_MIN = 1.0e6
"""R_min (m) given to a genome whose evaluation returns a non-finite value (as AGENT)."""


def train_neat(
    *,
    out_dir,
    seed: int | None = 0,
    population: int | None = 100,
    generations: int | None = 30,
    flyability: str = "default",
    config_path=DEFAULT_NEAT_CFG,
    workers: int = 1,
    chunk_size: int = 50,
    figures: bool = True,
    log_stream=None,
    mean_range_weight: float = 0.0,
    fitness=None,
) -> dict:
    """Evolve the avoidance network with neat-python on the R_min fitness.

    Args:
        out_dir: Folder for history.csv, best.json, neat.cfg, convergence.png, run.json.
        seed: Seed of Python's ``random`` (neat's only source of randomness); None -> 0.
        population: ``pop_size`` (None -> 100, the paper's budget).
        generations: Evaluated generations (None -> 30).
        flyability: ``"default"``, ``"none"`` or a models folder (as ``drake-ca train``).
        config_path: neat-python config file (``training/neat.cfg``).
        workers: Local processes for the fitness chunks (1: in process).
        chunk_size: Genomes per fitness call (one chunk per worker with the default 50).
        figures: Write convergence.png.
        log_stream: Where one line per generation goes (None: stderr; False: nowhere).
        mean_range_weight: Objective = R_min + this x mean r* (0: the paper's R_min;
            ``training/agent.toml`` uses 0.01 as a tie-break, see docs/training.md).
        fitness: Picklable callable, list of :func:`compile_genome` networks -> objective
            (m); default ``NeatRminFitness(RminTieBreakFitness(flyability, mean_range_weight))``
            (benchmarks pass a timed equivalent). It must have a ``base`` RminTieBreakFitness
            (penalty and report settings are taken from it).

    Returns:
        The summary also written to ``run.json``: fitness (best objective), r_min_m,
        mean_r_star_m, mean_range_weight, generations, population, seed,
        first_feasible_generation, hidden_nodes, hidden_nodes_used, evaluations,
        wall_time_s, eval_time_s, flyability, out_dir, best, history, config, figures.
    """
    seed = 0 if seed is None else seed
    population = 100 if population is None else population
    generations = 30 if generations is None else generations
    check_range("population", population, 2, 100_000)
    check_range("generations", generations, 1, 100_000)
    check_range("workers", workers, 1, 1024)
    check_range("chunk_size", chunk_size, 1, 100_000)
    if int(seed) != seed:
        raise ValueError(f"seed={seed!r} is not an integer")
    neat = require_neat()
    config, cfg_text = load_neat_config(config_path, population=int(population))
    check_range("mean_range_weight", mean_range_weight, 0.0, 1.0)
    if fitness is None:
        fitness = NeatRminFitness(
            RminTieBreakFitness(flyability=flyability, mean_range_weight=float(mean_range_weight))
        )
    penalty = fitness.base.encounter.penalty_range_m
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "neat.cfg", cfg_text)
    stream = sys.stderr if log_stream is None else log_stream
    history: list[dict] = []
    eval_time = [0.0]
    n_evaluations = [0]

    saved_random = random.getstate()
    t0 = time.perf_counter()
    try:
        random.seed(int(seed))
        with make_executor(workers=workers) as executor:
            pop = neat.Population(config, seed=int(seed))
            t_gen = [time.perf_counter()]

            def eval_genomes(pairs, cfg):
                te = time.perf_counter()
                todo = [g for _, g in pairs if g.fitness is None]
                nets = [compile_genome(g, cfg) for g in todo]
                chunks = [nets[i : i + chunk_size] for i in range(0, len(nets), chunk_size)]
                if executor is None:
                    parts = [fitness(c) for c in chunks]
                else:
                    parts = [f.result() for f in [executor.submit(fitness, c) for c in chunks]]
                r = np.concatenate(parts) if parts else np.zeros(0)
                r = np.where(np.isfinite(r), r, NONFINITE_R_MIN)
                for g, v in zip(todo, r, strict=True):
                    g.fitness = -float(v)
                eval_time[0] += time.perf_counter() - te
                n_evaluations[0] += len(todo)
                r_all = np.array([-g.fitness for _, g in pairs])
                best = max((g for _, g in pairs), key=lambda g: g.fitness)
                now = time.perf_counter()
                row = {
                    "generation": len(history),
                    "best": float(r_all.min()),
                    "mean": float(r_all.mean()),
                    "n_species": len(pop.species.species),
                    "population": len(pairs),
                    "n_evaluated": len(todo),
                    "best_hidden": hidden_nodes(best, cfg),
                    "wall_time_s": now - t_gen[0],
                }
                t_gen[0] = now
                history.append(row)
                write_history(out / "history.csv", history)
                if stream is not False:
                    print(
                        f"neat gen {row['generation']}: best={row['best']:.4g} mean={row['mean']:.4g} "
                        f"species={row['n_species']} pop={row['population']} hidden={row['best_hidden']}",
                        file=stream,
                        flush=True,
                    )

            best = pop.run(eval_genomes, int(generations))
    finally:
        random.setstate(saved_random)
    wall = time.perf_counter() - t0
    objective = -float(best.fitness)
    best_generation = next(i for i, row in enumerate(history) if row["best"] <= objective)
    report = NeatRminFitness(fitness.base)
    ranges = recorded_ranges(*report.ranges(compile_genome(best, config)))
    weight = float(fitness.base.mean_range_weight)
    doc = genome_document(
        best,
        config,
        {
            "fitness": objective,
            **ranges,
            "mean_range_weight": weight,
            "generation": best_generation,
            "seed": int(seed),
            "objective": f"{fitness.base.label}; neat fitness = -objective",
            "flyability": flyability,
        },
    )
    write_json_atomic(out / "best.json", doc)
    summary = {
        "method": "neat-python",
        "neat_version": getattr(neat, "__version__", None),
        "fitness": objective,
        **ranges,
        "mean_range_weight": weight,
        "generations": len(history),
        "population": int(population),
        "seed": int(seed),
        "first_feasible_generation": first_feasible_generation(history, penalty_m=penalty),
        "hidden_nodes": hidden_nodes(best, config),
        "hidden_nodes_used": hidden_nodes(best, config, used_only=True),
        "evaluations": n_evaluations[0],
        "wall_time_s": wall,
        "eval_time_s": eval_time[0],
        "workers": int(workers),
        "flyability": flyability,
        "out_dir": str(out),
        "best": str(out / "best.json"),
        "history": str(out / "history.csv"),
        "config": str(out / "neat.cfg"),
    }
    summary["figures"] = write_convergence(out, history, penalty) if figures else []
    write_json_atomic(out / "run.json", summary)
    return summary


__all__ = [
    "DEFAULT_NEAT_CFG",
    "HISTORY_COLUMNS",
    "NEAT_SCHEMA",
    "NONFINITE_R_MIN",
    "NeatBatch",
    "NeatRminFitness",
    "compile_genome",
    "genome_document",
    "hidden_nodes",
    "load_neat_config",
    "reference_outputs",
    "train_neat",
]
