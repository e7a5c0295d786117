"""NEAT baseline: the same R_min fitness and budget as AGENT, evolved by neat-python 2.0.

neat-python is an optional dependency (``pip install drake-ca[baseline]``); it is imported
inside the functions that need it.

Setup (see ``docs/baseline.md``):

* configuration ``training/neat.cfg`` (``pop_size`` is overridden by ``population``);
  4 inputs, 3 outputs, feed-forward, inputs initially connected straight to the outputs;
* output nodes always use the identity activation (forced after creation and after every
  mutation) and their raw values go through :func:`drake_ca.network.scale_outputs`, the
  output scaling of AGENT's networks;
* fitness = -R_min (neat maximises), R_min from :class:`drake_ca.training.RminFitness`'s
  settings: the 36 training angles, the same encounter, search and flyability veto
  (``mean_range_weight`` > 0 adds AGENT's optional mean-r* tie-break to R_min);
* one :func:`drake_ca.detection.detection_ranges` call scores a whole generation (or one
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
"""

from __future__ import annotations

import configparser
import csv
import io
import os
import random
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drake_ca.atomic import write_json_atomic, write_text_atomic
from drake_ca.errors import check_range
from drake_ca.network import (
    N_INPUTS,
    N_OUTPUTS,
    OUTPUT_NAMES,
    OUTPUT_RANGES,
    OUTPUT_SCALING,
    batch_inputs,
    scale_outputs,
)
from drake_ca.training import RminFitness, first_feasible_generation, load_flyability, make_executor

DEFAULT_NEAT_CFG = Path(__file__).resolve().parent.parent / "training" / "neat.cfg"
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
NONFINITE_R_MIN = 1.0e6
"""R_min (m) given to a genome whose evaluation returns a non-finite value (as AGENT)."""


def _require_neat():
    try:
        import neat
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "the NEAT baseline needs neat-python 2.0; install it with "
            "`pip install 'drake-ca[baseline]'` (or `pip install neat-python`)"
        ) from exc
    return neat


# ----------------------------------------------------------------------------- networks

_NP_ACTIVATIONS = {
    "sigmoid": lambda z: 1.0 / (1.0 + np.exp(-np.clip(5.0 * z, -60.0, 60.0))),
    "tanh": lambda z: np.tanh(np.clip(2.5 * z, -60.0, 60.0)),
    "clamped": lambda z: np.clip(z, -1.0, 1.0),
    "identity": lambda z: z,
    "relu": lambda z: np.maximum(z, 0.0),
}
"""numpy versions of neat-python's activation functions (same clamps as neat.activations)."""


def compile_genome(genome, config) -> dict:
    """A neat genome's feed-forward phenotype as plain data (picklable, JSON-ready).

    Uses ``neat.nn.FeedForwardNetwork.create`` for the evaluation order and the links that
    matter, so the result computes exactly what ``FeedForwardNetwork.activate`` does
    (outputs with the identity activation).

    Returns:
        ``{"inputs": [...], "outputs": [...], "nodes": [[node, activation, bias, response,
        [sources], [weights]], ...]}`` in evaluation order.
    """
    neat = _require_neat()
    net = neat.nn.FeedForwardNetwork.create(genome, config)
    nodes = []
    for node, _act, _agg, bias, response, links in net.node_evals:
        gene = genome.nodes[node]
        if gene.aggregation != "sum":
            raise ValueError(
                f"aggregation={gene.aggregation!r} of node {node} is not supported; use 'sum'"
            )
        if gene.activation not in _NP_ACTIVATIONS:
            raise ValueError(
                f"activation={gene.activation!r} of node {node} is not supported; "
                f"allowed: {sorted(_NP_ACTIVATIONS)}"
            )
        nodes.append(
            [
                int(node),
                gene.activation,
                float(bias),
                float(response),
                [int(i) for i, _ in links],
                [float(w) for _, w in links],
            ]
        )
    return {"inputs": list(net.input_nodes), "outputs": list(net.output_nodes), "nodes": nodes}


class NeatBatch:
    """``P`` compiled NEAT networks as one :class:`drake_ca.policy.BatchPolicy`.

    ``(P, K, 4)`` inputs give ``(P, K, 3)`` outputs in the output ranges; each network is
    evaluated on all its ``K`` rows at once with numpy (a Python loop over genomes and
    nodes, not over rows). An output node that nothing feeds stays at 0 (as in neat).

    Args:
        networks: :func:`compile_genome` results.
    """

    def __init__(self, networks):
        self.networks = list(networks)
        if not self.networks:
            raise ValueError("NeatBatch needs at least one network")
        for net in self.networks:
            if len(net["inputs"]) != N_INPUTS or len(net["outputs"]) != N_OUTPUTS:
                raise ValueError(
                    f"a network has {len(net['inputs'])} inputs and {len(net['outputs'])} outputs; "
                    f"{N_INPUTS} and {N_OUTPUTS} are required"
                )
        self.n_policies = len(self.networks)
        self._plans = [
            [
                (node, _NP_ACTIVATIONS[act], bias, response, list(src), np.asarray(w, dtype=float))
                for node, act, bias, response, src, w in net["nodes"]
            ]
            for net in self.networks
        ]

    def raw(self, inputs: np.ndarray) -> np.ndarray:
        """Unscaled output values ``(P, K, 3)``."""
        x = batch_inputs(inputs, self.n_policies)
        P, K, _ = x.shape
        out = np.zeros((P, K, N_OUTPUTS))
        zero = np.zeros(K)
        for p, (net, plan) in enumerate(zip(self.networks, self._plans, strict=True)):
            values = {k: x[p, :, i] for i, k in enumerate(net["inputs"])}
            for node, act, bias, response, src, w in plan:
                s = zero
                for j, i in enumerate(src):
                    s = s + w[j] * values[i]
                values[node] = act(bias + response * s)
            for k, o in enumerate(net["outputs"]):
                if o in values:
                    out[p, :, k] = values[o]
        return out

    def __call__(self, inputs: np.ndarray) -> np.ndarray:
        return scale_outputs(self.raw(inputs))


def reference_outputs(genome, config, inputs) -> np.ndarray:
    """Scalar reference: ``FeedForwardNetwork.create(genome, config).activate(row)`` per row,
    scaled like :class:`NeatBatch` (for tests; ``inputs`` is ``(K, 4)``)."""
    neat = _require_neat()
    net = neat.nn.FeedForwardNetwork.create(genome, config)
    raw = np.array(
        [net.activate([float(v) for v in row]) for row in np.asarray(inputs, dtype=float)]
    )
    return scale_outputs(raw.reshape(-1, N_OUTPUTS))


# ----------------------------------------------------------------------------- fitness


@dataclass(frozen=True)
class NeatRminFitness:
    """Picklable fitness: list of compiled networks -> objective per network (m), deterministic.

    The angles, encounter, search settings, flyability veto and objective (R_min +
    ``mean_range_weight`` x mean r*; the paper's R_min when the weight is 0) are those of
    ``base`` (an :class:`drake_ca.training.RminFitness`), so NEAT and AGENT are scored
    identically.
    """

    base: RminFitness = field(default_factory=RminFitness)

    def __call__(self, networks) -> np.ndarray:
        if len(networks) == 0:
            return np.zeros(0)
        res = self._ranges(networks)
        return res.r_min() + self.base.mean_range_weight * res.r_star_m.mean(axis=-1)

    def ranges(self, network) -> tuple[float, np.ndarray]:
        """(R_min, per-angle r*) of one compiled network, for reports."""
        res = self._ranges([network])
        return float(res.r_min()[0]), res.r_star_m[0]

    def _ranges(self, networks):
        from drake_ca.detection import detection_ranges

        b = self.base
        return detection_ranges(
            NeatBatch(networks),
            np.asarray(b.angles_deg),
            config=b.encounter,
            search=b.search,
            flyability=load_flyability(b.flyability),
        )


# ----------------------------------------------------------------------------- config


def _genome_class():
    """``neat.DefaultGenome`` whose output nodes always use the identity activation."""
    neat = _require_neat()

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
    neat = _require_neat()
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


# ----------------------------------------------------------------------------- outputs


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


def _write_history(path: Path, history: list[dict]) -> None:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=HISTORY_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(history)
    write_text_atomic(path, buf.getvalue())


def _write_convergence(out: Path, history, penalty_m: float) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from drake_ca.atomic import savefig_atomic
    from drake_ca.plots_agent import plot_convergence

    fig, ax = plt.subplots(figsize=(6, 4))
    plot_convergence(history, ax=ax, penalty_m=penalty_m)
    ax.set_title("NEAT (neat-python)")
    fig.tight_layout()
    path = savefig_atomic(fig, out / "convergence.png", dpi=120)
    plt.close(fig)
    return [str(path)]


# ----------------------------------------------------------------------------- training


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
            (m); default ``NeatRminFitness(RminFitness(flyability, mean_range_weight))``
            (benchmarks pass a timed equivalent). It must have a ``base`` RminFitness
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
    neat = _require_neat()
    config, cfg_text = load_neat_config(config_path, population=int(population))
    check_range("mean_range_weight", mean_range_weight, 0.0, 1.0)
    if fitness is None:
        fitness = NeatRminFitness(
            RminFitness(flyability=flyability, mean_range_weight=float(mean_range_weight))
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
                _write_history(out / "history.csv", history)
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
    r_min, r_star = report.ranges(compile_genome(best, config))
    weight = float(fitness.base.mean_range_weight)
    doc = genome_document(
        best,
        config,
        {
            "fitness": objective,
            "r_min_m": r_min,
            "mean_r_star_m": float(np.mean(r_star)),
            "mean_range_weight": weight,
            "generation": best_generation,
            "seed": int(seed),
            "objective": "R_min + mean_range_weight x mean r* (m), minimised; neat fitness = -objective",
            "flyability": flyability,
        },
    )
    write_json_atomic(out / "best.json", doc)
    summary = {
        "method": "neat-python",
        "neat_version": getattr(neat, "__version__", None),
        "fitness": objective,
        "r_min_m": r_min,
        "mean_r_star_m": float(np.mean(r_star)),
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
    summary["figures"] = _write_convergence(out, history, penalty) if figures else []
    write_json_atomic(out / "run.json", summary)
    return summary


__all__ = [
    "DEFAULT_NEAT_CFG",
    "NeatBatch",
    "NeatRminFitness",
    "compile_genome",
    "genome_document",
    "hidden_nodes",
    "load_neat_config",
    "reference_outputs",
    "train_neat",
]
