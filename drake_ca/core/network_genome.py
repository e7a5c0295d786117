"""Feed-forward genomes: node and edge genes, their fixed ids, validation and dict form.

A genome has node genes (id, type, activation) and edge genes (from, to, weight, enabled,
innovation number). Node ids are fixed for the non-hidden nodes: inputs 0-3, bias 4 (its
value is always 1), outputs 5-7 (dV, phi, s); hidden nodes have ids >= 8.

The whole edge graph (enabled and disabled genes) must be acyclic, edges never enter an
input or the bias and never leave an output, and one (from, to) pair has at most one gene.

The batched forward pass is in :mod:`drake_ca.core.network`, the versioned JSON files in
:mod:`drake_ca.core.network_io`; :mod:`drake_ca.core.network` re-exports everything defined here.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from drake_ca.core.input_bounds import MAX_NETWORK_EDGES, MAX_NETWORK_HIDDEN_NODES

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
    """Kahn's order of the nodes; raise ValueError on a cycle.

    Linear time, O(V + E) after one sort of the ids: the nodes without inputs start the
    queue in id order, and every node joins it (first in, first out) once its last input
    edge is removed, so the order is deterministic.
    """
    ids = sorted(node_ids)
    succ: dict[int, list[int]] = {i: [] for i in ids}
    indeg = dict.fromkeys(ids, 0)
    for s, t in edges:
        succ[s].append(t)
        indeg[t] += 1
    ready = deque(i for i in ids if indeg[i] == 0)
    order = []
    while ready:
        n = ready.popleft()
        order.append(n)
        for t in succ[n]:
            indeg[t] -= 1
            if indeg[t] == 0:
                ready.append(t)
    if len(order) != len(ids):
        cyc = [i for i in ids if indeg[i] > 0]
        shown = ", ".join(str(i) for i in cyc[:10]) + (f", ... ({len(cyc)} nodes)" if len(cyc) > 10 else "")
        raise ValueError(
            f"the edges form a cycle through nodes [{shown}]; networks must be feed-forward"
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
        seen: set[int] = set()
        dup = next(i for i in ids if i in seen or seen.add(i))
        raise ValueError(f"node id {dup} appears more than once; node ids must be unique")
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


def genome_from_dict(data: Mapping, *, max_hidden_nodes: int = MAX_NETWORK_HIDDEN_NODES,
                     max_edges: int = MAX_NETWORK_EDGES) -> Genome:
    """Inverse of :func:`genome_to_dict`; validates and raises ValueError when malformed.

    Every field must have its exact JSON type: ids and innovation numbers integers, weights
    numbers (not strings, not booleans), ``enabled`` a boolean, types and activations
    strings. At most ``max_hidden_nodes`` hidden nodes and ``max_edges`` edges are accepted
    (checked before anything is built).
    """
    nodes_raw, edges_raw = data.get("nodes"), data.get("edges")
    if not isinstance(nodes_raw, list) or not isinstance(edges_raw, list):
        raise ValueError("malformed genome: 'nodes' and 'edges' must be JSON lists")
    max_nodes = max_hidden_nodes + N_INPUTS + 1 + N_OUTPUTS
    if len(nodes_raw) > max_nodes:
        raise ValueError(f"the network has {len(nodes_raw)} nodes; at most {max_nodes} "
                         f"({max_hidden_nodes} hidden) are allowed")
    if len(edges_raw) > max_edges:
        raise ValueError(f"the network has {len(edges_raw)} edges; at most {max_edges} are allowed")
    nodes = [
        NodeGene(id=_field(n, "id", _int, "node", i), type=_field(n, "type", _str, "node", i),
                 activation=_field(n, "activation", _str, "node", i))
        for i, n in enumerate(nodes_raw)
    ]
    edges = [
        EdgeGene(
            source=_field(e, "from", _int, "edge", i),
            target=_field(e, "to", _int, "edge", i),
            weight=_field(e, "weight", _number, "edge", i),
            enabled=_field(e, "enabled", _bool, "edge", i),
            innovation=_field(e, "innovation", _int, "edge", i),
        )
        for i, e in enumerate(edges_raw)
    ]
    genome = make_genome(nodes, edges)
    validate_genome(genome)
    return genome


def _field(item, key: str, kind, what: str, index: int):
    if not isinstance(item, Mapping):
        raise ValueError(f"malformed genome: {what} {index} is not a JSON object")
    if key not in item:
        raise ValueError(f"malformed genome: {what} {index} has no {key!r} field")
    try:
        return kind(item[key])
    except TypeError as exc:
        raise ValueError(f"malformed genome: {what} {index} field {key!r}: {exc}") from None


def _short(v) -> str:
    text = repr(v)
    return text if len(text) <= 40 else text[:37] + "..."


def _int(v) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise TypeError(f"{_short(v)} is not an integer")
    if abs(v) > 2**53:
        raise TypeError(f"{v} is outside the allowed range [-2^53, 2^53]")
    return v


def _number(v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise TypeError(f"{_short(v)} is not a number")
    try:
        return float(v)
    except OverflowError:
        raise TypeError("the number is too large") from None


def _str(v) -> str:
    if not isinstance(v, str):
        raise TypeError(f"{_short(v)} is not a string")
    return v


def _bool(v) -> bool:
    if not isinstance(v, bool):
        raise TypeError(f"{_short(v)} is not a boolean")
    return v
