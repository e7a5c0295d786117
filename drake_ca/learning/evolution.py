"""The AGENT run loop: evaluation through an executor, checkpoints, history and resume.

Every random draw comes from one ``np.random.default_rng(seed)`` whose state is saved in
each generation's checkpoint, so a run resumed from its last complete checkpoint ends with
exactly the result of an uninterrupted run (the fitness must be deterministic).

Files in ``out_dir``:

* ``checkpoints/gen_NNNN.json``: full state after generation NNNN was evaluated and the
  controllers updated, with the run's provenance (below);
* ``history.csv``: one row per generation (wall time is the only non-deterministic column);
* ``best.json``: the best network so far (network JSON, see :mod:`drake_ca.core.network`).

``history.csv`` and ``best.json`` are a pure function of the newest checkpoint
(:func:`write_run_files`): they are rewritten after every checkpoint and again when the run
ends, also when ``resume`` finds nothing left to run, so a kill at any write leaves a folder
that ``resume`` completes to exactly the files of an uninterrupted run. Every file goes
through :mod:`drake_ca.core.atomic`; stale temporary files are removed on start.

Provenance: a checkpoint records a hash of the config, the config itself, and the caller's
``provenance`` (for training: the flyability model's hash, the angles, the objective and the
fitness code version; see :func:`drake_ca.learning.training.fitness_provenance`). ``resume``
refuses a checkpoint whose provenance differs, and refuses a folder whose checkpoints are
all unreadable (it never silently starts afresh over a run's files).
"""

from __future__ import annotations

import csv
import hashlib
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

from drake_ca.core.atomic import remove_stale_temps, write_json_atomic, write_text_atomic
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
CHECKPOINT_VERSION = 2
"""2: adds ``provenance`` (version-1 checkpoints are refused)."""
_clock = time.perf_counter
"""The wall-time clock of the history (tests replace it to make wall times reproducible)."""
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


def config_sha256(config: AgentConfig) -> str:
    """SHA-256 of the config's canonical JSON."""
    text = json.dumps(config.to_dict(), sort_keys=True, allow_nan=False, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def run_provenance(config: AgentConfig, provenance: dict | None = None) -> dict:
    """What a checkpoint's fitness values mean: config hash and the caller's provenance."""
    doc = {"config_sha256": config_sha256(config), **(provenance or {})}
    return json.loads(json.dumps(doc, sort_keys=True, allow_nan=False))


def checkpoint_document(
    state: EvolutionState, config: AgentConfig, seed: int, provenance: dict | None = None
) -> dict:
    """JSON-ready full state (RNG included) and provenance."""
    return {
        "schema": CHECKPOINT_SCHEMA,
        "schema_version": CHECKPOINT_VERSION,
        "generation": state.generation,
        "seed": seed,
        "config": config.to_dict(),
        "provenance": run_provenance(config, provenance),
        "rng_state": state.rng.bit_generator.state,
        "innovation": state.tracker.state(),
        "rates": {n: getattr(state.rates, n) for n in RATE_NAMES},
        "tournament_ratio": state.tournament_ratio,
        "population": [genome_to_dict(g) for g in state.population],
        "fitness": [float(f) for f in state.fitness],
        "history": state.history,
    }


CHECKPOINT_FIELDS = {
    "generation": int,
    "seed": int,
    "config": dict,
    "provenance": dict,
    "rng_state": dict,
    "innovation": dict,
    "rates": dict,
    "tournament_ratio": (int, float),
    "population": list,
    "fitness": list,
    "history": list,
}
"""Required fields of a checkpoint and their JSON types."""


def _short(value) -> str:
    text = json.dumps(value, sort_keys=True) if not isinstance(value, str) else repr(value)
    return text if len(text) <= 72 else text[:69] + "..."


def check_provenance(doc: dict, config: AgentConfig, provenance: dict | None = None) -> None:
    """ValueError (one line, naming the field) unless the checkpoint's provenance is ours."""
    ours = run_provenance(config, provenance)
    theirs = doc.get("provenance")
    if not isinstance(theirs, dict):
        raise ValueError("checkpoint field 'provenance' is missing or not an object")
    for key in sorted(set(ours) | set(theirs)):
        if ours.get(key) != theirs.get(key):
            raise ValueError(
                f"resume refused: the checkpoint's {key} is {_short(theirs.get(key))}, this "
                f"run's is {_short(ours.get(key))}; resume with the same settings or use a new --out"
            )


def state_from_checkpoint(
    doc: dict, config: AgentConfig, seed: int, provenance: dict | None = None
) -> EvolutionState:
    """Rebuild the state; raise ValueError (one line) when the checkpoint belongs to another
    run, was written for another fitness, or is malformed."""
    if not isinstance(doc, dict):
        raise ValueError("a checkpoint must hold a JSON object")
    if doc.get("schema") != CHECKPOINT_SCHEMA or doc.get("schema_version") != CHECKPOINT_VERSION:
        raise ValueError(
            f"schema={doc.get('schema')!r} schema_version={doc.get('schema_version')!r}: not a "
            f"version-{CHECKPOINT_VERSION} {CHECKPOINT_SCHEMA} document"
        )
    for key, kind in CHECKPOINT_FIELDS.items():
        if key not in doc:
            raise ValueError(f"checkpoint field {key!r} is missing")
        if not isinstance(doc[key], kind) or isinstance(doc[key], bool):
            raise ValueError(f"checkpoint field {key!r} has the wrong type ({type(doc[key]).__name__})")
    if doc["seed"] != seed:
        raise ValueError(f"checkpoint seed={doc['seed']} differs from seed={seed}")
    theirs = doc["config"]
    diff = sorted(k for k, v in config.to_dict().items() if theirs.get(k) != v)
    if diff:
        raise ValueError(f"checkpoint was written with different settings: {diff}")
    check_provenance(doc, config, provenance)
    try:
        rng = np.random.default_rng()
        rng.bit_generator.state = doc["rng_state"]
        inn = doc["innovation"]
        state = EvolutionState(
            generation=int(doc["generation"]),
            population=[genome_from_dict(g) for g in doc["population"]],
            fitness=np.asarray(doc["fitness"], dtype=float),
            rates=MutationRates(**doc["rates"]),
            tournament_ratio=float(doc["tournament_ratio"]),
            tracker=InnovationTracker(inn["next_innovation"], inn["next_node_id"]),
            rng=rng,
            history=list(doc["history"]),
        )
    except (KeyError, TypeError, ValueError, AttributeError, IndexError) as exc:
        raise ValueError(f"checkpoint is malformed: {type(exc).__name__}: {exc}") from None
    if len(state.population) != config.population or state.fitness.shape != (config.population,):
        raise ValueError(
            f"checkpoint holds {len(state.population)} genomes and {state.fitness.size} fitness "
            f"values; population={config.population} is required"
        )
    if len(state.history) != state.generation + 1:
        raise ValueError(
            f"checkpoint history has {len(state.history)} rows for generation {state.generation}"
        )
    return state


def last_checkpoint(out_dir: str | os.PathLike) -> dict | None:
    """The newest readable ``checkpoints/gen_*.json`` (temporary files are ignored).

    None when the folder has no checkpoint at all; ValueError when it has some but none can
    be read (resume must not start afresh over that run's files).
    """
    paths = sorted((Path(out_dir) / "checkpoints").glob("gen_*.json"), reverse=True)
    for path in paths:
        try:
            with open(path, encoding="utf-8") as fh:
                return json.load(fh)
        except (OSError, UnicodeDecodeError, RecursionError, ValueError) as exc:
            log.warning("skipping unreadable checkpoint %s (%s)", path, exc)
    if paths:
        raise ValueError(
            f"resume refused: none of the {len(paths)} checkpoints in "
            f"{Path(out_dir) / 'checkpoints'} is readable; remove them or use a new --out"
        )
    return None


def write_history_csv(path: str | os.PathLike, history: list[dict]) -> None:
    """history.csv through a temporary file and a rename."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=HISTORY_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(history)
    write_text_atomic(path, buf.getvalue())


def _save(
    state: EvolutionState, config: AgentConfig, seed: int, out: Path, provenance: dict | None
) -> None:
    write_json_atomic(
        out / "checkpoints" / f"gen_{state.generation:04d}.json",
        checkpoint_document(state, config, seed, provenance),
    )
    write_run_files(state, seed, out)


def write_run_files(state: EvolutionState, seed: int, out: Path) -> None:
    """``history.csv`` and ``best.json`` from a state (a pure function of its checkpoint)."""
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
    provenance: dict | None = None,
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
            there is none; ValueError if there are checkpoints but none is readable, or if
            the checkpoint's seed, config or provenance differ).
        progress: Show a tqdm bar.
        on_generation: Called with each history row after its checkpoint is written.
        provenance: JSON-ready description of what the fitness means (recorded in each
            checkpoint and compared on resume).
    """
    seed = config.seed if seed is None else seed
    out = Path(out_dir) if out_dir is not None else None
    doc = last_checkpoint(out) if (resume and out is not None) else None
    if doc is not None:
        state = state_from_checkpoint(doc, config, seed, provenance)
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
        _finish_generation(state, config, seed, out, _clock() - t0, on_generation, provenance)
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
            state.fitness = np.concatenate(
                [
                    state.fitness[
                        np.lexsort((np.arange(len(state.fitness)), state.fitness))[: len(elites)]
                    ],
                    child_fit,
                ]
            )
            state.generation += 1
            _finish_generation(
                state, config, seed, out, _clock() - t0, on_generation, provenance
            )
            bar.update(1)
            bar.set_postfix(best=f"{state.history[-1]['best']:.4g}")
    finally:
        bar.close()
    if out is not None:
        write_run_files(state, seed, out)  # also when resume found nothing left to run
    i = int(np.lexsort((np.arange(len(state.fitness)), state.fitness))[0])
    return RunResult(
        best_genome=state.population[i],
        best_fitness=float(state.fitness[i]),
        history=state.history,
        population=state.population,
        fitness=state.fitness,
        out_dir=out,
    )


def _finish_generation(state, config, seed, out, wall, on_generation, provenance) -> None:
    row = _record(state, config, wall)
    if out is not None:
        _save(state, config, seed, out, provenance)
    log.info(format_row(row))
    if on_generation is not None:
        on_generation(row)
