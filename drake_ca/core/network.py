"""Feed-forward networks: the batched forward pass, activations and output scaling.

Genomes (node and edge genes, the fixed node ids, validation, dict form) are in
:mod:`drake_ca.core.network_genome`, the versioned JSON files in :mod:`drake_ca.core.network_io`;
every public name of both is re-exported here, so ``drake_ca.core.network`` stays the one
module to import networks from.

Activations of hidden nodes (``v`` is the weighted sum of the node's enabled inputs):

* ``steep_sigmoid``: ``1 / (1 + exp(-4.9 v))``
* ``clipped_linear``: ``clip(v + 0.5, 0, 1)``
* ``sigmoid``: ``1 / (1 + exp(-v))``

Outputs are linear and then scaled onto their ranges::

    output = lo + (hi - lo) * clip((v + 1) / 2, 0, 1)

so a raw value in [-1, 1] spans the range linearly (v = 0 is mid-range, and ``s > 0.5``,
direction change, is ``v > 0``). Random initial networks (weights uniform in [-1, 1] on 4
inputs in [-1, 1] plus the bias) give raw values of standard deviation about 0.9, so their
outputs cover the whole range and only about a quarter of them sit at a bound.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from scipy.sparse import csr_matrix
from scipy.special import expit

from drake_ca.core.network_genome import (
    ACTIVATION_FORMULAS,
    ACTIVATIONS,
    BIAS_ID,
    FIRST_HIDDEN_ID,
    FIXED_ACTIVATION,
    INPUT_IDS,
    N_INPUTS,
    N_OUTPUTS,
    NODE_TYPES,
    OUTPUT_IDS,
    OUTPUT_NAMES,
    OUTPUT_RANGES,
    OUTPUT_SCALING,
    WEIGHT_RANGE,
    EdgeGene,
    Genome,
    NodeGene,
    fixed_nodes,
    genome_from_dict,
    genome_to_dict,
    has_path,
    initial_edge_pairs,
    initial_genome,
    make_genome,
    node_depths,
    random_initial_genome,
    topological_order,
    validate_genome,
)
from drake_ca.core.network_io import (
    SCHEMA,
    SCHEMA_VERSION,
    load_network,
    network_document,
    network_from_document,
    save_network,
)

__all__ = [
    "batch_inputs",
    "ACTIVATIONS",
    "ACTIVATION_FORMULAS",
    "BIAS_ID",
    "FIRST_HIDDEN_ID",
    "FIXED_ACTIVATION",
    "INPUT_IDS",
    "NODE_TYPES",
    "N_INPUTS",
    "N_OUTPUTS",
    "OUTPUT_IDS",
    "OUTPUT_NAMES",
    "OUTPUT_RANGES",
    "OUTPUT_SCALING",
    "SCHEMA",
    "SCHEMA_VERSION",
    "WEIGHT_RANGE",
    "EdgeGene",
    "Genome",
    "NetworkBatch",
    "NodeGene",
    "activate",
    "fixed_nodes",
    "forward",
    "genome_from_dict",
    "genome_to_dict",
    "has_path",
    "initial_edge_pairs",
    "initial_genome",
    "load_network",
    "make_genome",
    "network_document",
    "network_from_document",
    "node_depths",
    "random_initial_genome",
    "save_network",
    "scale_outputs",
    "topological_order",
    "validate_genome",
]

_LO = np.array([r[0] for r in OUTPUT_RANGES])
_SPAN = np.array([r[1] - r[0] for r in OUTPUT_RANGES])
_SLOPE = np.array([4.9, 1.0, 1.0])
"""Sigmoid slope per activation code (clipped_linear is handled separately)."""


def _as_genome(g) -> Genome:
    return g if isinstance(g, Genome) else genome_from_dict(g)


def batch_inputs(inputs, n_policies: int) -> np.ndarray:
    """Inputs as ``(P, K, 4)``: a shared ``(K, 4)`` is broadcast; other shapes are an error."""
    x = np.asarray(inputs, dtype=float)
    if x.ndim == 2:
        x = np.broadcast_to(x, (n_policies, *x.shape))
    if x.ndim != 3 or x.shape[0] != n_policies or x.shape[2] != N_INPUTS:
        raise ValueError(f"inputs have shape {x.shape}; ({n_policies}, K, {N_INPUTS}) is required")
    return x


class NetworkBatch:
    """``P`` genomes evaluated together: a :class:`drake_ca.core.policy.BatchPolicy`.

    The nodes of all networks are stacked on one axis, ordered by (longest-path) depth:
    every input and bias, then every depth-1 hidden node, every depth-2 hidden node, ...,
    then every output. The edges entering one depth level (over all networks) form one
    sparse matrix, so a level costs one sparse-times-dense product over all ``K`` inputs
    (work proportional to its edges) plus the activations of its nodes; nothing is padded.

    Args:
        genomes: Genomes (or their JSON dicts); validated.
    """

    def __init__(self, genomes: Sequence[Genome | Mapping]):
        genomes = [_as_genome(g) for g in genomes]
        if not genomes:
            raise ValueError("NetworkBatch needs at least one genome")
        for g in genomes:
            validate_genome(g)
        self.n_policies = P = len(genomes)
        n_src = N_INPUTS + 1
        depths = [node_depths(g) for g in genomes]
        hidden = sorted(
            (dep[n.id], p, n.id, ACTIVATIONS.index(n.activation))
            for p, (g, dep) in enumerate(zip(genomes, depths, strict=True))
            for n in g.nodes
            if n.type == "hidden"
        )
        index = {(p, i): p * n_src + i for p in range(P) for i in (*INPUT_IDS, BIAS_ID)}
        for k, (_, p, node, _) in enumerate(hidden):
            index[(p, node)] = P * n_src + k
        out0 = P * n_src + len(hidden)
        for p in range(P):
            for k, o in enumerate(OUTPUT_IDS):
                index[(p, o)] = out0 + p * N_OUTPUTS + k
        self._n_rows = out0 + P * N_OUTPUTS
        level = np.array([h[0] for h in hidden], dtype=int)
        code = np.array([h[3] for h in hidden], dtype=int)
        bounds = [
            P * n_src + int(np.searchsorted(level, d)) for d in range(1, level.max(initial=0) + 2)
        ]
        self._levels = list(zip(bounds[:-1], bounds[1:], strict=True))
        tgt, src, w = [], [], []
        for p, g in enumerate(genomes):
            for e in g.edges:
                if e.enabled:
                    tgt.append(index[(p, e.target)])
                    src.append(index[(p, e.source)])
                    w.append(e.weight)
        tgt, src, w = np.array(tgt, dtype=int), np.array(src, dtype=int), np.array(w, dtype=float)
        self._mats = []
        for a, b in [*self._levels, (out0, self._n_rows)]:
            sel = (tgt >= a) & (tgt < b)
            self._mats.append(
                csr_matrix((w[sel], (tgt[sel] - a, src[sel])), shape=(b - a, self._n_rows))
            )
        base = P * n_src
        self._slope = [_SLOPE[code[a - base : b - base]][:, None] for a, b in self._levels]
        self._clip = [(code[a - base : b - base] == 1)[:, None] for a, b in self._levels]

    def __call__(self, inputs: np.ndarray) -> np.ndarray:
        """Map inputs ``(P, K, 4)`` (or ``(K, 4)``, shared by all networks) to ``(P, K, 3)``."""
        x = batch_inputs(inputs, self.n_policies)
        P, K, _ = x.shape
        n_src = N_INPUTS + 1
        v = np.empty((self._n_rows, K))
        src = v[: P * n_src].reshape(P, n_src, K)
        src[:, :N_INPUTS, :] = x.transpose(0, 2, 1)
        src[:, N_INPUTS, :] = 1.0
        for (a, b), mat, slope, clip in zip(
            self._levels, self._mats, self._slope, self._clip, strict=False
        ):
            pre = mat @ v
            v[a:b] = np.where(clip, np.clip(pre + 0.5, 0.0, 1.0), expit(slope * pre))
        raw = (self._mats[-1] @ v).reshape(P, N_OUTPUTS, K).transpose(0, 2, 1)
        return _LO + _SPAN * np.clip(0.5 * (raw + 1.0), 0.0, 1.0)


def scale_outputs(raw: np.ndarray) -> np.ndarray:
    """Map raw (linear) output values ``(..., 3)`` onto the output ranges."""
    return _LO + _SPAN * np.clip(0.5 * (np.asarray(raw, dtype=float) + 1.0), 0.0, 1.0)


def activate(name: str, v):
    """Apply a named activation (``ACTIVATIONS``, or "identity"/"linear")."""
    if name == "steep_sigmoid":
        return expit(4.9 * np.asarray(v, dtype=float))
    if name == "clipped_linear":
        return np.clip(np.asarray(v, dtype=float) + 0.5, 0.0, 1.0)
    if name == "sigmoid":
        return expit(np.asarray(v, dtype=float))
    if name in ("identity", "linear"):
        return np.asarray(v, dtype=float)
    raise ValueError(f"activation={name!r} is unknown; allowed: {ACTIVATIONS}")


def forward(genome: Genome | Mapping, x: np.ndarray) -> np.ndarray:
    """One network on inputs ``(K, 4)`` -> outputs ``(K, 3)``."""
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] != N_INPUTS:
        raise ValueError(f"inputs have shape {x.shape}; (K, {N_INPUTS}) is required")
    return NetworkBatch([genome])(x[None])[0]

