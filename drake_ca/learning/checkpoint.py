"""AGENT run files: checkpoints, provenance, history.csv and best.json.

The run loop (:mod:`drake_ca.learning.evolution`) keeps its state in an
:class:`EvolutionState`; this module writes and reads it, as neat-python keeps its
``neat/checkpoint.py`` beside its population.

Files in a run folder:

* ``checkpoints/gen_NNNN.json``: full state after generation NNNN was evaluated and the
  controllers updated (the RNG state included), with the run's provenance;
* ``history.csv``: one row per generation (wall time is the only non-deterministic column);
* ``best.json``: the best network so far (network JSON, see :mod:`drake_ca.core.network`),
  with the generation, its fitness, the seed and the objective's label.

``history.csv`` and ``best.json`` are a pure function of the newest checkpoint
(:func:`write_run_files`), so a kill at any write leaves a folder that resume completes to
exactly the files of an uninterrupted run. Every file goes through :mod:`drake_ca.core.atomic`.

Provenance (:func:`run_provenance`, the one place it is built): a hash of the config and
the fitness's own description (``fitness.provenance()``, e.g.
:meth:`drake_ca.learning.training.RminTieBreakFitness.provenance`). Resume refuses a
checkpoint whose provenance differs (:func:`check_provenance`).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drake_ca.core.atomic import write_json_atomic, write_text_atomic
from drake_ca.core.config import EncounterConfig
from drake_ca.core.network import Genome, genome_from_dict, genome_to_dict, save_network
from drake_ca.learning.agent import RATE_NAMES, AgentConfig, InnovationTracker, MutationRates
from drake_ca.learning.agent_select import best_index

log = logging.getLogger(__name__)

CHECKPOINT_SCHEMA = "drake-ca/agent-checkpoint"
CHECKPOINT_VERSION = 2
"""2: adds ``provenance`` (version-1 checkpoints are refused)."""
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
DEFAULT_OBJECTIVE_LABEL = "fitness, minimised"
"""``best.json``'s objective label when the fitness has no ``label`` of its own."""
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


def config_sha256(config: AgentConfig) -> str:
    """SHA-256 of the config's canonical JSON."""
    text = json.dumps(config.to_dict(), sort_keys=True, allow_nan=False, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def run_provenance(config: AgentConfig, fitness=None) -> dict:
    """What a run's fitness values mean: the config hash and ``fitness.provenance()``.

    Args:
        config: The run's hyperparameters.
        fitness: The run's fitness; its ``provenance()`` (a JSON-ready dict) is recorded
            when it has one (a fitness without it records the config hash only).

    Returns:
        The dict every checkpoint records (and ``run.json`` repeats), normalised through
        JSON so that it compares equal to what a checkpoint reads back.
    """
    describe = getattr(fitness, "provenance", None)
    doc = {"config_sha256": config_sha256(config), **(describe() if callable(describe) else {})}
    return json.loads(json.dumps(doc, sort_keys=True, allow_nan=False))


def objective_label(fitness) -> str:
    """The label ``best.json`` gives the fitness values (``fitness.label`` when it has one)."""
    return str(getattr(fitness, "label", DEFAULT_OBJECTIVE_LABEL))


def checkpoint_document(
    state: EvolutionState, config: AgentConfig, seed: int, provenance: dict
) -> dict:
    """JSON-ready full state (RNG included) and provenance (from :func:`run_provenance`)."""
    return {
        "schema": CHECKPOINT_SCHEMA,
        "schema_version": CHECKPOINT_VERSION,
        "generation": state.generation,
        "seed": seed,
        "config": config.to_dict(),
        "provenance": provenance,
        "rng_state": state.rng.bit_generator.state,
        "innovation": state.tracker.state(),
        "rates": {n: getattr(state.rates, n) for n in RATE_NAMES},
        "tournament_ratio": state.tournament_ratio,
        "population": [genome_to_dict(g) for g in state.population],
        "fitness": [float(f) for f in state.fitness],
        "history": state.history,
    }


def _short(value) -> str:
    text = json.dumps(value, sort_keys=True) if not isinstance(value, str) else repr(value)
    return text if len(text) <= 72 else text[:69] + "..."


def check_provenance(doc: dict, provenance: dict) -> None:
    """ValueError (one line, naming the field) unless the checkpoint's provenance is ours."""
    theirs = doc.get("provenance")
    if not isinstance(theirs, dict):
        raise ValueError("checkpoint field 'provenance' is missing or not an object")
    for key in sorted(set(provenance) | set(theirs)):
        if provenance.get(key) != theirs.get(key):
            raise ValueError(
                f"resume refused: the checkpoint's {key} is {_short(theirs.get(key))}, this "
                f"run's is {_short(provenance.get(key))}; resume with the same settings or use a new --out"
            )


def state_from_checkpoint(
    doc: dict, config: AgentConfig, seed: int, provenance: dict
) -> EvolutionState:
    """Rebuild the state; raise ValueError (one line) when the checkpoint belongs to another
    run, was written for another fitness (``provenance`` from :func:`run_provenance`), or is
    malformed."""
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
    check_provenance(doc, provenance)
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


def write_run_files(
    state: EvolutionState, seed: int, out: Path, objective: str = DEFAULT_OBJECTIVE_LABEL,
    encounter: EncounterConfig | None = None,
) -> None:
    """``history.csv`` and ``best.json`` from a state (a pure function of its checkpoint).

    Args:
        state: The state of the newest checkpoint.
        seed: The run's seed (recorded in ``best.json``).
        out: The run folder.
        objective: What the fitness values are (:func:`objective_label`).
        encounter: The fitness's encounter configuration: ``best.json`` records its input
            scaling and, beyond the paper's family, its maneuver settings.
    """
    write_history_csv(out / "history.csv", state.history)
    i = best_index(state.fitness)
    save_network(
        out / "best.json",
        state.population[i],
        {
            "generation": state.generation,
            "fitness": float(state.fitness[i]),
            "seed": seed,
            "objective": objective,
        },
        encounter=encounter,
    )


def save_generation(
    state: EvolutionState,
    config: AgentConfig,
    seed: int,
    out: Path,
    provenance: dict,
    objective: str = DEFAULT_OBJECTIVE_LABEL,
    encounter: EncounterConfig | None = None,
) -> None:
    """The generation's checkpoint, then the run files derived from it."""
    write_json_atomic(
        out / "checkpoints" / f"gen_{state.generation:04d}.json",
        checkpoint_document(state, config, seed, provenance),
    )
    write_run_files(state, seed, out, objective, encounter)


__all__ = [
    "CHECKPOINT_FIELDS",
    "CHECKPOINT_SCHEMA",
    "CHECKPOINT_VERSION",
    "DEFAULT_OBJECTIVE_LABEL",
    "HISTORY_COLUMNS",
    "EvolutionState",
    "check_provenance",
    "checkpoint_document",
    "config_sha256",
    "last_checkpoint",
    "objective_label",
    "run_provenance",
    "save_generation",
    "state_from_checkpoint",
    "write_history_csv",
    "write_run_files",
]
