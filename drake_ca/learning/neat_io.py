"""NEAT configuration and files: the neat-python config, genome documents, history.

neat-python is an optional dependency (``pip install drake-ca[baseline]``): this module
imports without it; the functions that need it import it through
:func:`drake_ca.learning.neat_policy.require_neat`.

* :func:`load_neat_config` builds a fresh ``neat.Config`` from ``training/neat.cfg`` (with
  ``pop_size`` overridden) whose genomes keep identity-activation output nodes;
* :func:`genome_document` describes a genome as JSON-ready data (``best.json``);
* :func:`hidden_nodes` counts a genome's hidden nodes;
* the run's ``history.csv`` and ``convergence.png`` writers used by
  :func:`drake_ca.learning.neat_baseline.train_neat`.
"""

from __future__ import annotations

import configparser
import csv
import io
import os
import tempfile
from pathlib import Path

from drake_ca.core.atomic import savefig_atomic, write_text_atomic
from drake_ca.core.network import N_INPUTS, N_OUTPUTS, OUTPUT_NAMES, OUTPUT_RANGES, OUTPUT_SCALING
from drake_ca.core.paths import TRAINING_DIR
from drake_ca.learning.neat_policy import compile_genome, require_neat
from drake_ca.learning.plots import plot_convergence

DEFAULT_NEAT_CFG = TRAINING_DIR / "neat.cfg"
NEAT_SCHEMA = "drake-ca/neat-genome"
HISTORY_COLUMNS = (
    "generation",
    "best",
    "mean",
    "n_species",
    "population",
    "n_evaluated",
    "best_hidden",
    "wall_time_s",
)


def _genome_class():
    """``neat.DefaultGenome`` whose output nodes always use the identity activation."""
    neat = require_neat()

    class ScaledOutputGenome(neat.DefaultGenome):
        def configure_new(self, config):
            super().configure_new(config)
            self._identity_outputs(config)

        def configure_crossover(self, genome1, genome2, config):
            super().configure_crossover(genome1, genome2, config)
            self._identity_outputs(config)

        def mutate(self, config):
            super().mutate(config)
            self._identity_outputs(config)

        def _identity_outputs(self, config):
            for k in config.output_keys:
                self.nodes[k].activation = "identity"

    # neat reads the genome's settings from the section named after the class.
    ScaledOutputGenome.__name__ = "DefaultGenome"
    return ScaledOutputGenome


def load_neat_config(config_path=DEFAULT_NEAT_CFG, *, population: int | None = None):
    """A fresh ``neat.Config`` from ``config_path`` with ``pop_size`` overridden.

    Returns:
        ``(config, text)``: the config and the exact file text it was read from.
    """
    neat = require_neat()
    parser = configparser.ConfigParser()
    with open(config_path, encoding="utf-8") as fh:
        parser.read_file(fh)
    if population is not None:
        parser["NEAT"]["pop_size"] = str(int(population))
    ins, outs = (
        parser["DefaultGenome"].getint("num_inputs"),
        parser["DefaultGenome"].getint("num_outputs"),
    )
    if (ins, outs) != (N_INPUTS, N_OUTPUTS):
        raise ValueError(
            f"{config_path}: num_inputs={ins}, num_outputs={outs}; {N_INPUTS} and {N_OUTPUTS} are required"
        )
    if not parser["DefaultGenome"].getboolean("feed_forward"):
        raise ValueError(f"{config_path}: feed_forward must be True")
    buf = io.StringIO()
    parser.write(buf)
    text = buf.getvalue()
    fd, tmp = tempfile.mkstemp(suffix=".cfg", prefix="neat-")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        config = neat.Config(
            _genome_class(),
            neat.DefaultReproduction,
            neat.DefaultSpeciesSet,
            neat.DefaultStagnation,
            tmp,
        )
    finally:
        os.unlink(tmp)
    return config, text


def hidden_nodes(genome, config, *, used_only: bool = False) -> int:
    """Hidden node genes of a neat genome (``used_only``: those the outputs depend on)."""
    outputs = set(config.genome_config.output_keys)
    if not used_only:
        return sum(1 for k in genome.nodes if k not in outputs)
    net = compile_genome(genome, config)
    return sum(1 for n in net["nodes"] if n[0] not in outputs)


def genome_document(genome, config, metadata: dict | None = None) -> dict:
    """JSON-ready description of a neat genome (data, not pickle)."""
    gc = config.genome_config
    return {
        "schema": NEAT_SCHEMA,
        "schema_version": 1,
        "input_keys": list(gc.input_keys),
        "output_keys": list(gc.output_keys),
        "outputs": [
            {"key": k, "name": name, "range": list(rng)}
            for k, name, rng in zip(gc.output_keys, OUTPUT_NAMES, OUTPUT_RANGES, strict=True)
        ],
        "output_scaling": OUTPUT_SCALING,
        "nodes": [
            {
                "key": int(k),
                "type": "output" if k in gc.output_keys else "hidden",
                "activation": n.activation,
                "aggregation": n.aggregation,
                "bias": float(n.bias),
                "response": float(n.response),
            }
            for k, n in sorted(genome.nodes.items())
        ],
        "connections": [
            {"in": int(a), "out": int(b), "weight": float(c.weight), "enabled": bool(c.enabled)}
            for (a, b), c in sorted(genome.connections.items())
        ],
        "network": compile_genome(genome, config),
        "metadata": dict(metadata or {}),
    }


def write_history(path: Path, history: list[dict]) -> None:
    """Write the per-generation rows (:data:`HISTORY_COLUMNS`) to ``path`` as CSV."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=HISTORY_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(history)
    write_text_atomic(path, buf.getvalue())


def write_convergence(out: Path, history, penalty_m: float) -> list[str]:
    """Write ``out/convergence.png`` from the history; returns the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt


    fig, ax = plt.subplots(figsize=(6, 4))
    plot_convergence(history, ax=ax, penalty_m=penalty_m)
    ax.set_title("NEAT (neat-python)")
    fig.tight_layout()
    path = savefig_atomic(fig, out / "convergence.png", dpi=120)
    plt.close(fig)
    return [str(path)]


__all__ = [
    "DEFAULT_NEAT_CFG",
    "HISTORY_COLUMNS",
    "NEAT_SCHEMA",
    "genome_document",
    "hidden_nodes",
    "load_neat_config",
    "write_convergence",
    "write_history",
]
