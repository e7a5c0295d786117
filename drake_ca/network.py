"""Feed-forward genomes, their batched forward pass and their versioned JSON files.

A genome has node genes (id, type, activation) and edge genes (from, to, weight, enabled,
innovation number). Node ids are fixed for the non-hidden nodes: inputs 0-3, bias 4 (its
value is always 1), outputs 5-7 (dV, phi, s); hidden nodes have ids >= 8.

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

The whole edge graph (enabled and disabled genes) must be acyclic, edges never enter an
input or the bias and never leave an output, and one (from, to) pair has at most one gene.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.sparse import csr_matrix
from scipy.special import expit

from drake_ca.atomic import write_json_atomic
from drake_ca.config import EncounterConfig

SCHEMA = "drake-ca/network"
SCHEMA_VERSION = 1
N_INPUTS = 4
N_OUTPUTS = 3
INPUT_IDS = (0, 1, 2, 3)
BIAS_ID = 4
OUTPUT_IDS = (5, 6, 7)
FIRST_HIDDEN_ID = 8
NODE_TYPES = ("input", "bias", "hidden", "output")
ACTIVATIONS = ("steep_sigmoid", "clipped_linear", "sigmoid")
"""Hidden-node activations; their index is the activation code used in arrays."""
ACTIVATION_FORMULAS = {
    "steep_sigmoid": "1 / (1 + exp(-4.9 v))",
    "clipped_linear": "clip(v + 0.5, 0, 1)",
    "sigmoid": "1 / (1 + exp(-v))",
}
FIXED_ACTIVATION = {"input": "identity", "bias": "identity", "output": "linear"}
OUTPUT_NAMES = ("dV_m_s", "phi_deg", "s")
OUTPUT_RANGES = ((0.0, 5.0), (0.0, 30.0), (0.0, 1.0))
OUTPUT_SCALING = "lo + (hi - lo) * clip((v + 1) / 2, 0, 1)"
WEIGHT_RANGE = (-1.0, 1.0)

_LO = np.array([r[0] for r in OUTPUT_RANGES])
_SPAN = np.array([r[1] - r[0] for r in OUTPUT_RANGES])
_SLOPE = np.array([4.9, 1.0, 1.0])
"""Sigmoid slope per activation code (clipped_linear is handled separately)."""


@dataclass(frozen=True, kw_only=True)
class NodeGene:
    """One node.

    Attributes:
        id: Node id (inputs 0-3, bias 4, outputs 5-7, hidden >= 8).
        type: One of ``NODE_TYPES``.
        activation: A name from ``ACTIVATIONS`` for hidden nodes; "identity" for inputs and
            the bias, "linear" for outputs.
    """

    id: int
    type: str
    activation: str


@dataclass(frozen=True, kw_only=True)
class EdgeGene:
    """One connection.

    Attributes:
        source: Id of the node the edge leaves.
        target: Id of the node the edge enters.
        weight: Weight in [-1, 1].
        enabled: Disabled edges are kept in the genome but carry no signal.
        innovation: Run-wide innovation number (the same structure has the same number).
    """

    source: int
    target: int
    weight: float
    enabled: bool
    innovation: int


@dataclass(frozen=True, kw_only=True)
class Genome:
    """A network: node genes sorted by id and edge genes sorted by innovation number."""

    nodes: tuple[NodeGene, ...]
    edges: tuple[EdgeGene, ...]

    @property
    def n_hidden(self) -> int:
        """Number of hidden nodes."""
        return sum(1 for n in self.nodes if n.type == "hidden")

    def node_map(self) -> dict[int, NodeGene]:
        """Node genes by id."""
        return {n.id: n for n in self.nodes}


def make_genome(nodes: Iterable[NodeGene], edges: Iterable[EdgeGene]) -> Genome:
    """Build a genome with nodes sorted by id and edges by innovation number."""
    return Genome(
        nodes=tuple(sorted(nodes, key=lambda n: n.id)),
        edges=tuple(sorted(edges, key=lambda e: e.innovation)),
    )


def fixed_nodes() -> list[NodeGene]:
    """The input, bias and output nodes every genome has."""
    nodes = [NodeGene(id=i, type="input", activation="identity") for i in INPUT_IDS]
    nodes.append(NodeGene(id=BIAS_ID, type="bias", activation="identity"))
    nodes += [NodeGene(id=i, type="output", activation="linear") for i in OUTPUT_IDS]
    return nodes


def initial_edge_pairs() -> list[tuple[int, int]]:
    """(from, to) of the initial edges, in innovation order 0, 1, ...: inputs+bias -> outputs."""
    return [(s, t) for s in (*INPUT_IDS, BIAS_ID) for t in OUTPUT_IDS]


def initial_genome(rng: np.random.Generator) -> Genome:
    """A genome connecting all inputs and the bias to all outputs, weights uniform in [-1, 1]."""
    pairs = initial_edge_pairs()
    weights = rng.uniform(*WEIGHT_RANGE, size=len(pairs))
    edges = [
        EdgeGene(source=s, target=t, weight=float(w), enabled=True, innovation=i)
        for i, ((s, t), w) in enumerate(zip(pairs, weights, strict=True))
    ]
    return make_genome(fixed_nodes(), edges)


def random_initial_genome(seed: int | None) -> Genome:
    """:func:`initial_genome` with ``np.random.default_rng(seed)``."""
    return initial_genome(np.random.default_rng(seed))


def topological_order(node_ids: Iterable[int], edges: Iterable[tuple[int, int]]) -> list[int]:
    """Kahn's order of the nodes (ties by id); raise ValueError on a cycle."""
    ids = sorted(node_ids)
    succ: dict[int, list[int]] = {i: [] for i in ids}
    indeg = dict.fromkeys(ids, 0)
    for s, t in edges:
        succ[s].append(t)
        indeg[t] += 1
    ready = [i for i in ids if indeg[i] == 0]
    order = []
    while ready:
        ready.sort(reverse=True)
        n = ready.pop()
        order.append(n)
        for t in succ[n]:
            indeg[t] -= 1
            if indeg[t] == 0:
                ready.append(t)
    if len(order) != len(ids):
        cyc = sorted(i for i in ids if indeg[i] > 0)
        raise ValueError(
            f"the edges form a cycle through nodes {cyc}; networks must be feed-forward"
        )
    return order


def has_path(edges: Iterable[tuple[int, int]], start: int, goal: int) -> bool:
    """True when ``goal`` is reachable from ``start`` along the given edges."""
    succ: dict[int, list[int]] = {}
    for s, t in edges:
        succ.setdefault(s, []).append(t)
    stack, seen = [start], {start}
    while stack:
        n = stack.pop()
        if n == goal:
            return True
        for t in succ.get(n, ()):
            if t not in seen:
                seen.add(t)
                stack.append(t)
    return False


def validate_genome(genome: Genome) -> None:
    """Raise ValueError unless the genome is a well-formed feed-forward network."""
    ids = [n.id for n in genome.nodes]
    if len(set(ids)) != len(ids):
        raise ValueError(f"duplicate node ids in {sorted(ids)}")
    nodes = genome.node_map()
    expected = (
        {i: "input" for i in INPUT_IDS} | {BIAS_ID: "bias"} | {i: "output" for i in OUTPUT_IDS}
    )
    n_in = sum(1 for n in genome.nodes if n.type == "input")
    if n_in != N_INPUTS:
        raise ValueError(f"the network has {n_in} input nodes; exactly {N_INPUTS} are required")
    for i, kind in expected.items():
        if i not in nodes or nodes[i].type != kind:
            raise ValueError(f"node {i} must exist and be of type {kind!r}")
    for n in genome.nodes:
        if n.type not in NODE_TYPES:
            raise ValueError(f"node {n.id} has unknown type {n.type!r}; allowed: {NODE_TYPES}")
        if n.type == "hidden":
            if n.id < FIRST_HIDDEN_ID:
                raise ValueError(f"hidden node id {n.id} must be >= {FIRST_HIDDEN_ID}")
            if n.activation not in ACTIVATIONS:
                raise ValueError(
                    f"node {n.id} has unknown activation {n.activation!r}; allowed: {ACTIVATIONS}"
                )
        elif n.id not in expected:
            raise ValueError(
                f"node {n.id} of type {n.type!r} is not allowed (only hidden nodes may be added)"
            )
        elif n.activation != FIXED_ACTIVATION[n.type]:
            raise ValueError(
                f"node {n.id} ({n.type}) has activation {n.activation!r}; "
                f"it must be {FIXED_ACTIVATION[n.type]!r}"
            )
    pairs, innovs = set(), set()
    for e in genome.edges:
        for end in (e.source, e.target):
            if end not in nodes:
                raise ValueError(
                    f"edge {e.innovation} ({e.source}->{e.target}) is dangling: node {end} does not exist"
                )
        if nodes[e.target].type in ("input", "bias"):
            raise ValueError(f"edge {e.innovation} enters {nodes[e.target].type} node {e.target}")
        if nodes[e.source].type == "output":
            raise ValueError(f"edge {e.innovation} leaves output node {e.source}")
        if not (math.isfinite(e.weight) and WEIGHT_RANGE[0] <= e.weight <= WEIGHT_RANGE[1]):
            raise ValueError(
                f"edge {e.innovation} weight={e.weight!r} is outside the allowed range [-1, 1]"
            )
        if (e.source, e.target) in pairs:
            raise ValueError(f"duplicate edge {e.source}->{e.target}")
        if e.innovation in innovs or e.innovation < 0:
            raise ValueError(f"innovation number {e.innovation} is repeated or negative")
        pairs.add((e.source, e.target))
        innovs.add(e.innovation)
    topological_order(ids, pairs)


def node_depths(genome: Genome) -> dict[int, int]:
    """Longest-path depth of every node (inputs and bias 0; outputs one past the deepest)."""
    nodes = genome.node_map()
    pairs = [(e.source, e.target) for e in genome.edges]
    pred: dict[int, list[int]] = {}
    for s, t in pairs:
        pred.setdefault(t, []).append(s)
    depth: dict[int, int] = {}
    for n in topological_order(nodes, pairs):
        kind = nodes[n].type
        depth[n] = (
            0
            if kind in ("input", "bias")
            else 1 + max((depth[p] for p in pred.get(n, ())), default=0)
        )
    deepest = max((d for n, d in depth.items() if nodes[n].type == "hidden"), default=0)
    for i in OUTPUT_IDS:
        depth[i] = deepest + 1
    return depth


def _as_genome(g) -> Genome:
    return g if isinstance(g, Genome) else genome_from_dict(g)


class NetworkBatch:
    """``P`` genomes evaluated together: a :class:`drake_ca.policy.BatchPolicy`.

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
        x = np.asarray(inputs, dtype=float)
        if x.ndim == 2:
            x = np.broadcast_to(x, (self.n_policies, *x.shape))
        if x.ndim != 3 or x.shape[0] != self.n_policies or x.shape[2] != N_INPUTS:
            raise ValueError(
                f"inputs have shape {x.shape}; ({self.n_policies}, K, {N_INPUTS}) is required"
            )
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


# ----------------------------------------------------------------------------- JSON


def genome_to_dict(genome: Genome) -> dict:
    """The genome's nodes and edges as JSON-ready lists."""
    return {
        "nodes": [{"id": n.id, "type": n.type, "activation": n.activation} for n in genome.nodes],
        "edges": [
            {
                "from": e.source,
                "to": e.target,
                "weight": e.weight,
                "enabled": e.enabled,
                "innovation": e.innovation,
            }
            for e in genome.edges
        ],
    }


def genome_from_dict(data: Mapping) -> Genome:
    """Inverse of :func:`genome_to_dict`; validates and raises ValueError when malformed."""
    try:
        nodes = [
            NodeGene(id=_int(n["id"]), type=str(n["type"]), activation=str(n["activation"]))
            for n in data["nodes"]
        ]
        edges = [
            EdgeGene(
                source=_int(e["from"]),
                target=_int(e["to"]),
                weight=float(e["weight"]),
                enabled=_bool(e["enabled"]),
                innovation=_int(e["innovation"]),
            )
            for e in data["edges"]
        ]
    except (KeyError, TypeError) as exc:
        raise ValueError(f"malformed genome: missing or mistyped field ({exc!r})") from exc
    genome = make_genome(nodes, edges)
    validate_genome(genome)
    return genome


def _int(v) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise TypeError(f"{v!r} is not an integer")
    return v


def _bool(v) -> bool:
    if not isinstance(v, bool):
        raise TypeError(f"{v!r} is not a boolean")
    return v


def network_document(
    genome: Genome, metadata: Mapping | None = None, encounter: EncounterConfig | None = None
) -> dict:
    """The versioned JSON document of a network (see docs/agent.md)."""
    enc = encounter or EncounterConfig()
    return {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "n_inputs": N_INPUTS,
        "input_ids": list(INPUT_IDS),
        "bias_id": BIAS_ID,
        "input_scaling": {
            "position_bound_m": enc.position_bound_m,
            "velocity_bound_m_s": enc.velocity_bound_m_s,
        },
        "outputs": [
            {"id": i, "name": name, "range": list(rng)}
            for i, name, rng in zip(OUTPUT_IDS, OUTPUT_NAMES, OUTPUT_RANGES, strict=True)
        ],
        "output_scaling": OUTPUT_SCALING,
        "activations": dict(ACTIVATION_FORMULAS),
        **genome_to_dict(genome),
        "metadata": dict(metadata or {}),
    }


def save_network(
    path: str | os.PathLike,
    genome: Genome,
    metadata: Mapping | None = None,
    *,
    encounter: EncounterConfig | None = None,
) -> Path:
    """Validate and save a network as versioned JSON (temporary file, then rename)."""
    validate_genome(genome)
    return write_json_atomic(path, network_document(genome, metadata, encounter))


def network_from_document(doc) -> tuple[Genome, dict]:
    """Validate a network document; return ``(genome, document)``."""
    if not isinstance(doc, dict):
        raise ValueError("a network file must hold a JSON object")
    if doc.get("schema") != SCHEMA:
        raise ValueError(f"schema={doc.get('schema')!r}; a {SCHEMA!r} document is required")
    if doc.get("schema_version") != SCHEMA_VERSION:
        raise ValueError(
            f"schema_version={doc.get('schema_version')!r} is not supported; version {SCHEMA_VERSION} is required"
        )
    if doc.get("n_inputs") != N_INPUTS:
        raise ValueError(
            f"n_inputs={doc.get('n_inputs')!r}; the network must have {N_INPUTS} inputs"
        )
    outs = doc.get("outputs")
    if not isinstance(outs, list) or [
        o.get("range") if isinstance(o, dict) else None for o in outs
    ] != [list(r) for r in OUTPUT_RANGES]:
        raise ValueError(f"outputs={outs!r} do not match the output ranges {OUTPUT_RANGES}")
    if doc.get("output_scaling") != OUTPUT_SCALING:
        raise ValueError(
            f"output_scaling={doc.get('output_scaling')!r}; {OUTPUT_SCALING!r} is required"
        )
    scaling = doc.get("input_scaling")
    if not isinstance(scaling, dict) or not all(
        isinstance(scaling.get(k), (int, float)) and scaling[k] > 0
        for k in ("position_bound_m", "velocity_bound_m_s")
    ):
        raise ValueError(
            f"input_scaling={scaling!r} needs positive position_bound_m and velocity_bound_m_s"
        )
    acts = doc.get("activations")
    if not isinstance(acts, dict) or set(acts) != set(ACTIVATIONS):
        raise ValueError(f"activations={acts!r}; exactly {ACTIVATIONS} are required")
    return genome_from_dict(doc), doc


def load_network(path: str | os.PathLike) -> tuple[Genome, dict]:
    """Load and validate a network file; return ``(genome, document)``.

    Raises:
        ValueError: bad JSON, wrong schema or version, wrong input count, unknown activation,
            dangling edge, cycle, or any other inconsistency (the message says which).
    """
    try:
        with open(path, encoding="utf-8") as fh:
            doc = json.load(fh)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not valid JSON ({exc})") from exc
    try:
        return network_from_document(doc)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from exc
