"""The AGENT run loop: evaluation through an executor, breeding, history and resume.

Every random draw comes from one ``np.random.default_rng(seed)`` whose state is saved in
each generation's checkpoint, so a run resumed from its last complete checkpoint ends with
exactly the result of an uninterrupted run (the fitness must be deterministic).

The files of a run folder (checkpoints, ``history.csv``, ``best.json``), the provenance they
record and the checks ``resume`` makes are in :mod:`drake_ca.learning.checkpoint`; this
module calls them once per generation, and again when the run ends (also when ``resume``
finds nothing left to run), so a kill at any write leaves a folder that ``resume`` completes
to exactly the files of an uninterrupted run. Stale temporary files are removed on start.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from drake_ca.core.atomic import remove_stale_temps
from drake_ca.core.network import Genome, initial_genome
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
from drake_ca.learning.agent_select import best_index, ranking
from drake_ca.learning.checkpoint import (
    HISTORY_COLUMNS,
    EvolutionState,
    last_checkpoint,
    objective_label,
    run_provenance,
    save_generation,
    state_from_checkpoint,
    write_run_files,
)

log = logging.getLogger(__name__)

_clock = time.perf_counter
"""The wall-time clock of the history (tests replace it to make wall times reproducible)."""
FitnessFn = Callable[[Sequence[Genome]], np.ndarray]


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
    order = ranking(state.fitness)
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
            better); must be deterministic for resume and worker-count independence. Its
            ``provenance()`` (when it has one) is recorded in each checkpoint and compared on
            resume, and its ``label`` names the values in ``best.json``
            (:mod:`drake_ca.learning.checkpoint`).
        seed: Seed of ``np.random.default_rng``; ``config.seed`` when None.
        executor: Optional ``concurrent.futures.Executor`` for the fitness chunks.
        out_dir: Folder for checkpoints, history.csv and best.json (none written if None).
        resume: Continue from the last complete checkpoint in ``out_dir`` (a fresh run if
            there is none; ValueError if there are checkpoints but none is readable, or if
            the checkpoint's seed, config or provenance differ).
        progress: Show a tqdm bar.
        on_generation: Called with each history row after its checkpoint is written.
    """
    seed = config.seed if seed is None else seed
    out = Path(out_dir) if out_dir is not None else None
    files = None if out is None else _RunFolder(
        out=out, config=config, seed=seed, provenance=run_provenance(config, fitness),
        objective=objective_label(fitness), encounter=getattr(fitness, "encounter", None),
    )
    doc = last_checkpoint(out) if (resume and out is not None) else None
    if doc is not None:
        state = state_from_checkpoint(doc, config, seed, files.provenance)
        log.info("resuming after generation %d", state.generation)
    if out is not None:  # what a killed writer left (this folder and its checkpoints only)
        remove_stale_temps(out, recursive=False)
        remove_stale_temps(out / "checkpoints", recursive=False)
    if doc is None:
        t0 = _clock()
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
        _finish_generation(state, config, files, _clock() - t0, on_generation)
    bar = tqdm(
        total=config.generations,
        initial=state.generation + 1,
        disable=not progress,
        desc="AGENT",
        unit="gen",
    )
    try:
        while state.generation < config.generations - 1:
            t0 = _clock()
            elites, children = breed(state, config)
            child_fit = evaluate(children, fitness, config, executor)
            state.population = elites + children
            elite_fit = state.fitness[ranking(state.fitness)[: len(elites)]]
            state.fitness = np.concatenate([elite_fit, child_fit])
            state.generation += 1
            _finish_generation(state, config, files, _clock() - t0, on_generation)
            bar.update(1)
            bar.set_postfix(best=f"{state.history[-1]['best']:.4g}")
    finally:
        bar.close()
    if files is not None:
        write_run_files(state, seed, out, files.objective, files.encounter)  # also when resume found nothing to run
    i = best_index(state.fitness)
    return RunResult(
        best_genome=state.population[i],
        best_fitness=float(state.fitness[i]),
        history=state.history,
        population=state.population,
        fitness=state.fitness,
        out_dir=out,
    )


@dataclass(frozen=True, kw_only=True)
class _RunFolder:
    """Where a run writes and what its files record (the provenance is built once per run)."""

    out: Path
    config: AgentConfig
    seed: int
    provenance: dict
    objective: str
    encounter: object = None


def _save(state: EvolutionState, files: _RunFolder) -> None:
    """One generation's checkpoint and run files (a separate step so benchmarks can time it)."""
    save_generation(state, files.config, files.seed, files.out, files.provenance, files.objective, files.encounter)


def _finish_generation(state, config, files, wall, on_generation) -> None:
    row = _record(state, config, wall)
    if files is not None:
        _save(state, files)
    log.info(format_row(row))
    if on_generation is not None:
        on_generation(row)


__all__ = [
    "HISTORY_COLUMNS",
    "EvolutionState",
    "FitnessFn",
    "RunResult",
    "breed",
    "evaluate",
    "format_row",
    "run_agent",
]
