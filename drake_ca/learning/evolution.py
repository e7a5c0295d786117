"""The AGENT run loop: evaluation through an executor, checkpoints, history and resume.

Every random draw comes from one ``np.random.default_rng(seed)`` whose state is saved in
each generation's checkpoint, so a run resumed from its last complete checkpoint ends with
exactly the result of an uninterrupted run (the fitness must be deterministic).

Files in ``out_dir``:

* ``checkpoints/gen_NNNN.json``: full state after generation NNNN was evaluated and the
  controllers updated (written to a temporary name, then renamed);
* ``history.csv``: one row per generation (wall time is the only non-deterministic column);
* ``best.json``: the best network so far (network JSON, see :mod:`drake_ca.core.network`).
"""

from __future__ import annotations

import csv
import io
import json
import logging
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from drake_ca.core.atomic import write_json_atomic, write_text_atomic
from drake_ca.core.network import (
    Genome,
    genome_from_dict,
    genome_to_dict,
    initial_genome,
    save_network,
)
from drake_ca.learning.agent import (
    RATE_NAMES,
    AgentConfig,
    InnovationTracker,
    MutationRates,
    crossover,
    distance_matrix,
    goodness,
    k_medoids,
    mating_pool,
    mst_diversity,
    mutate,
    niche_offspring,
    target_diversity,
    topology_features,
    tournament_sizes,
    update_mutation_rates,
    update_tournament_ratio,
)

log = logging.getLogger(__name__)

CHECKPOINT_SCHEMA = "drake-ca/agent-checkpoint"
CHECKPOINT_VERSION = 1
HISTORY_COLUMNS = (
    "generation",
    "best",
    "mean",
    "diversity",
    "target_diversity",
    "n_niches",
    "tournament_ratio",
    *(f"rate_{n}" for n in RATE_NAMES),
    "best_hidden",
    "wall_time_s",
)
FitnessFn = Callable[[Sequence[Genome]], np.ndarray]


@dataclass(kw_only=True)
class EvolutionState:
    """Everything a generation boundary needs to continue the run."""

    generation: int
    population: list[Genome]
    fitness: np.ndarray
    rates: MutationRates
    tournament_ratio: float
    tracker: InnovationTracker
    rng: np.random.Generator
    history: list[dict]


@dataclass(frozen=True, kw_only=True)
class RunResult:
    """Outcome of :func:`run_agent`."""

    best_genome: Genome
    best_fitness: float
    history: list[dict]
    population: list[Genome]
    fitness: np.ndarray
    out_dir: Path | None


def evaluate(
    genomes: Sequence[Genome],
    fitness: FitnessFn,
    config: AgentConfig,
    executor: Executor | None = None,
) -> np.ndarray:
    """Fitness of each genome, in order, evaluated in fixed chunks of ``eval_chunk_size``.

    With an executor the chunks run as futures; a chunk whose future raises is resubmitted
    up to ``eval_retries`` times. Non-finite values become ``nonfinite_fitness``.
    """
    size = config.eval_chunk_size
    chunks = [list(genomes[i : i + size]) for i in range(0, len(genomes), size)]
    futures = [executor.submit(fitness, c) for c in chunks] if executor is not None else None
    out = []
    for i, chunk in enumerate(chunks):
        for attempt in range(config.eval_retries + 1):
            try:
                value = futures[i].result() if futures is not None else fitness(chunk)
                break
            except Exception as exc:
                if attempt == config.eval_retries:
                    raise RuntimeError(
                        f"fitness of chunk {i} ({len(chunk)} genomes) failed {attempt + 1} times"
                    ) from exc
                log.warning("fitness chunk %d failed (%r); resubmitting", i, exc)
                if futures is not None:
                    futures[i] = executor.submit(fitness, chunk)
        value = np.asarray(value, dtype=float).reshape(-1)
        if value.shape != (len(chunk),):
            raise ValueError(f"fitness returned {value.shape[0]} values for {len(chunk)} genomes")
        out.append(value)
    result = np.concatenate(out) if out else np.zeros(0)
    bad = ~np.isfinite(result)
    if bad.any():
        log.warning(
            "%d non-finite fitness values replaced by %g", bad.sum(), config.nonfinite_fitness
        )
        result[bad] = config.nonfinite_fitness
    return result


def _niches(state: EvolutionState, config: AgentConfig):
    feats = np.array([topology_features(g, config) for g in state.population])
    order = np.lexsort((np.arange(len(state.fitness)), state.fitness))
    labels = k_medoids(distance_matrix(feats), feats, config.n_niches, order)
    return feats, labels, order


def breed(state: EvolutionState, config: AgentConfig) -> tuple[list[Genome], list[Genome]]:
    """Elites and children of the next generation (uses and advances ``state.rng``)."""
    rng, fit, pop = state.rng, state.fitness, state.population
    _, labels, order = _niches(state, config)
    elites = [pop[i] for i in order[: config.n_elites]]
    counts = niche_offspring(
        labels, goodness(fit, config.goodness_floor), config.population - config.n_elites
    )
    win, enter = tournament_sizes(state.tournament_ratio, config.max_tournament_entrants)
    state.tracker.start_generation()
    children = []
    for niche, n in enumerate(counts):
        pool = mating_pool(np.flatnonzero(labels == niche), fit, 2 * n, win, enter, rng)
        for a, b in zip(pool[0::2], pool[1::2], strict=True):
            if rng.random() < config.crossover_probability and a != b:
                fa, fb = (a, b) if (fit[a], a) <= (fit[b], b) else (b, a)
                child = crossover(pop[fa], pop[fb], rng, retries=config.crossover_retries)
            else:
                child = pop[a]
            children.append(mutate(child, state.rates, state.tracker, rng, config))
    return elites, children


def _record(state: EvolutionState, config: AgentConfig, wall: float) -> dict:
    """Measure diversity and niches, update both controllers, append a history row."""
    feats, labels, order = _niches(state, config)
    diversity = mst_diversity(feats)
    target = target_diversity(config, state.generation)
    state.tournament_ratio = update_tournament_ratio(
        state.tournament_ratio, diversity, target, config
    )
    best_hist = [r["best"] for r in state.history] + [float(state.fitness.min())]
    mean_hist = [r["mean"] for r in state.history] + [float(state.fitness.mean())]
    state.rates = update_mutation_rates(state.rates, best_hist, mean_hist, config)
    row = {
        "generation": state.generation,
        "best": best_hist[-1],
        "mean": mean_hist[-1],
        "diversity": diversity,
        "target_diversity": target,
        "n_niches": int(labels.max()) + 1,
        "tournament_ratio": state.tournament_ratio,
        **{f"rate_{n}": getattr(state.rates, n) for n in RATE_NAMES},
        "best_hidden": state.population[int(order[0])].n_hidden,
        "wall_time_s": wall,
    }
    state.history.append(row)
    return row


def checkpoint_document(state: EvolutionState, config: AgentConfig, seed: int) -> dict:
    """JSON-ready full state (RNG included)."""
    return {
        "schema": CHECKPOINT_SCHEMA,
        "schema_version": CHECKPOINT_VERSION,
        "generation": state.generation,
        "seed": seed,
        "config": config.to_dict(),
        "rng_state": state.rng.bit_generator.state,
        "innovation": state.tracker.state(),
        "rates": {n: getattr(state.rates, n) for n in RATE_NAMES},
        "tournament_ratio": state.tournament_ratio,
        "population": [genome_to_dict(g) for g in state.population],
        "fitness": [float(f) for f in state.fitness],
        "history": state.history,
    }


def state_from_checkpoint(doc: dict, config: AgentConfig, seed: int) -> EvolutionState:
    """Rebuild the state; raise ValueError when the checkpoint belongs to another run."""
    if doc.get("schema") != CHECKPOINT_SCHEMA or doc.get("schema_version") != CHECKPOINT_VERSION:
        raise ValueError(f"not a version-{CHECKPOINT_VERSION} {CHECKPOINT_SCHEMA} document")
    if doc["seed"] != seed:
        raise ValueError(f"checkpoint seed={doc['seed']} differs from seed={seed}")
    theirs = doc["config"]
    diff = sorted(k for k, v in config.to_dict().items() if theirs.get(k) != v)
    if diff:
        raise ValueError(f"checkpoint was written with different settings: {diff}")
    rng = np.random.default_rng()
    rng.bit_generator.state = doc["rng_state"]
    inn = doc["innovation"]
    return EvolutionState(
        generation=int(doc["generation"]),
        population=[genome_from_dict(g) for g in doc["population"]],
        fitness=np.asarray(doc["fitness"], dtype=float),
        rates=MutationRates(**doc["rates"]),
        tournament_ratio=float(doc["tournament_ratio"]),
        tracker=InnovationTracker(inn["next_innovation"], inn["next_node_id"]),
        rng=rng,
        history=list(doc["history"]),
    )


def last_checkpoint(out_dir: str | os.PathLike) -> dict | None:
    """The newest readable ``checkpoints/gen_*.json`` (temporary files are ignored)."""
    for path in sorted((Path(out_dir) / "checkpoints").glob("gen_*.json"), reverse=True):
        try:
            with open(path, encoding="utf-8") as fh:
                return json.load(fh)
        except (OSError, json.JSONDecodeError) as exc:
            log.warning("skipping unreadable checkpoint %s (%s)", path, exc)
    return None


def write_history_csv(path: str | os.PathLike, history: list[dict]) -> None:
    """history.csv through a temporary file and a rename."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=HISTORY_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(history)
    write_text_atomic(path, buf.getvalue())


def _save(state: EvolutionState, config: AgentConfig, seed: int, out: Path) -> None:
    write_json_atomic(
        out / "checkpoints" / f"gen_{state.generation:04d}.json",
        checkpoint_document(state, config, seed),
    )
    write_history_csv(out / "history.csv", state.history)
    i = int(np.lexsort((np.arange(len(state.fitness)), state.fitness))[0])
    save_network(
        out / "best.json",
        state.population[i],
        {
            "generation": state.generation,
            "fitness": float(state.fitness[i]),
            "seed": seed,
            "objective": "R_min (m), minimised",
        },
    )


def format_row(row: dict) -> str:
    """One log line for a history row."""
    rates = " ".join(f"{n}={row[f'rate_{n}']:.4g}" for n in RATE_NAMES)
    return (
        f"gen {row['generation']}: best={row['best']:.4g} mean={row['mean']:.4g} "
        f"diversity={row['diversity']:.3g}/{row['target_diversity']:.3g} "
        f"niches={row['n_niches']} ratio={row['tournament_ratio']:.3f} {rates} "
        f"hidden={row['best_hidden']}"
    )


def run_agent(
    config: AgentConfig,
    fitness: FitnessFn,
    *,
    seed: int | None = None,
    executor: Executor | None = None,
    out_dir: str | os.PathLike | None = None,
    resume: bool = False,
    progress: bool = True,
    on_generation: Callable[[dict], None] | None = None,
) -> RunResult:
    """Run AGENT and return the best network (lowest fitness).

    Args:
        config: Hyperparameters.
        fitness: Picklable callable: list of genomes -> array of fitness values (lower is
            better); must be deterministic for resume and worker-count independence.
        seed: Seed of ``np.random.default_rng``; ``config.seed`` when None.
        executor: Optional ``concurrent.futures.Executor`` for the fitness chunks.
        out_dir: Folder for checkpoints, history.csv and best.json (none written if None).
        resume: Continue from the last complete checkpoint in ``out_dir`` (a fresh run if
            there is none).
        progress: Show a tqdm bar.
        on_generation: Called with each history row after its checkpoint is written.
    """
    seed = config.seed if seed is None else seed
    out = Path(out_dir) if out_dir is not None else None
    doc = last_checkpoint(out) if (resume and out is not None) else None
    if doc is not None:
        state = state_from_checkpoint(doc, config, seed)
        log.info("resuming after generation %d", state.generation)
    else:
        t0 = time.perf_counter()
        rng = np.random.default_rng(seed)
        pop = [initial_genome(rng) for _ in range(config.population)]
        state = EvolutionState(
            generation=0,
            population=pop,
            fitness=evaluate(pop, fitness, config, executor),
            rates=MutationRates.initial(config),
            tournament_ratio=config.tournament_winners / config.tournament_entrants,
            tracker=InnovationTracker(),
            rng=rng,
            history=[],
        )
        _finish_generation(state, config, seed, out, time.perf_counter() - t0, on_generation)
    bar = tqdm(
        total=config.generations,
        initial=state.generation + 1,
        disable=not progress,
        desc="AGENT",
        unit="gen",
    )
    try:
        while state.generation < config.generations - 1:
            t0 = time.perf_counter()
            elites, children = breed(state, config)
            child_fit = evaluate(children, fitness, config, executor)
            state.population = elites + children
            state.fitness = np.concatenate(
                [
                    state.fitness[
                        np.lexsort((np.arange(len(state.fitness)), state.fitness))[: len(elites)]
                    ],
                    child_fit,
                ]
            )
            state.generation += 1
            _finish_generation(state, config, seed, out, time.perf_counter() - t0, on_generation)
            bar.update(1)
            bar.set_postfix(best=f"{state.history[-1]['best']:.4g}")
    finally:
        bar.close()
    i = int(np.lexsort((np.arange(len(state.fitness)), state.fitness))[0])
    return RunResult(
        best_genome=state.population[i],
        best_fitness=float(state.fitness[i]),
        history=state.history,
        population=state.population,
        fitness=state.fitness,
        out_dir=out,
    )


def _finish_generation(state, config, seed, out, wall, on_generation) -> None:
    row = _record(state, config, wall)
    if out is not None:
        _save(state, config, seed, out)
    log.info(format_row(row))
    if on_generation is not None:
        on_generation(row)
