"""NEAT networks as numpy batch policies, and their R_min fitness.

neat-python is an optional dependency (``pip install drake-ca[baseline]``): this module
imports without it, and :func:`require_neat` imports it inside the functions that need it.

* :func:`compile_genome` turns a neat genome's feed-forward phenotype into plain data
  (picklable, JSON-ready);
* :class:`NeatBatch` evaluates ``P`` compiled networks as one
  :class:`drake_ca.core.policy.BatchPolicy`, so one :func:`drake_ca.core.detection.detection_ranges`
  call scores a whole generation (or one chunk per worker);
* :class:`NeatRminFitness` scores compiled networks exactly as
  :class:`drake_ca.learning.training.RminTieBreakFitness` scores AGENT's.

The training run is :func:`drake_ca.learning.neat_baseline.train_neat`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from drake_ca.core.network import N_INPUTS, N_OUTPUTS, batch_inputs, scale_outputs
from drake_ca.learning.training import RminTieBreakFitness


def require_neat():
    """The ``neat`` module; an ImportError naming the ``baseline`` extra if it is missing."""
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
    neat = require_neat()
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
    """``P`` compiled NEAT networks as one :class:`drake_ca.core.policy.BatchPolicy`.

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
    neat = require_neat()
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
    ``base`` (an :class:`drake_ca.learning.training.RminTieBreakFitness`, which also rounds the
    values), so NEAT and AGENT are scored identically.
    """

    base: RminTieBreakFitness = field(default_factory=RminTieBreakFitness)

    def __call__(self, networks) -> np.ndarray:
        if len(networks) == 0:
            return np.zeros(0)
        return self.base.objective(self.base.search_ranges(NeatBatch(networks)))

    def ranges(self, network) -> tuple[float, np.ndarray]:
        """(R_min, per-angle r*) of one compiled network searched alone, unrounded, for reports."""
        res = self.base.search_ranges(NeatBatch([network]))
        return float(res.r_min()[0]), res.r_star_m[0]


__all__ = [
    "NeatBatch",
    "NeatRminFitness",
    "compile_genome",
    "reference_outputs",
    "require_neat",
]
