"""AGENT operators: mutation, crossover, topology niches, selection and the two controllers.

Fitness is MINIMISED (it is R_min in metres). Everything here is a pure function of its
arguments and an explicit ``np.random.Generator``; the run loop is in
:mod:`drake_ca.learning.evolution`. The project's own AGENT choices are listed in docs/agent.md.

The hyperparameters and mutation rates are in :mod:`drake_ca.learning.agent_config`, the niches,
selection and controllers in :mod:`drake_ca.learning.agent_select`; this module holds the
innovation tracker and the mutation and crossover operators, and re-exports every public
name of both.
"""

from __future__ import annotations

import numpy as np

from drake_ca.core.network import (
    ACTIVATIONS,
    BIAS_ID,
    FIRST_HIDDEN_ID,
    INPUT_IDS,
    OUTPUT_IDS,
    WEIGHT_RANGE,
    EdgeGene,
    Genome,
    NodeGene,
    has_path,
    initial_edge_pairs,
    make_genome,
    validate_genome,
)
from drake_ca.learning.agent_config import RATE_NAMES, AgentConfig, MutationRates, load_agent_config
from drake_ca.learning.agent_select import (
    NODE_CLASSES,
    distance_matrix,
    goodness,
    improvement,
    k_medoids,
    mating_pool,
    mst_diversity,
    niche_offspring,
    target_diversity,
    topology_features,
    tournament_sizes,
    update_mutation_rates,
    update_tournament_ratio,
)

__all__ = [
    "NODE_CLASSES",
    "RATE_NAMES",
    "AgentConfig",
    "InnovationTracker",
    "MutationRates",
    "crossover",
    "distance_matrix",
    "goodness",
    "improvement",
    "k_medoids",
    "load_agent_config",
    "mating_pool",
    "mst_diversity",
    "mutate",
    "niche_offspring",
    "target_diversity",
    "topology_features",
    "tournament_sizes",
    "update_mutation_rates",
    "update_tournament_ratio",
]



class InnovationTracker:
    """Run-wide innovation numbers and hidden-node ids.

    Within one generation (between :meth:`start_generation` calls) the same structural
    mutation (a new edge from -> to, or the split of the edge with a given innovation) gets
    the same numbers in every genome.
    """

    def __init__(self, next_innovation: int | None = None, next_node_id: int = FIRST_HIDDEN_ID):
        self.next_innovation = (
            len(initial_edge_pairs()) if next_innovation is None else next_innovation
        )
        self.next_node_id = next_node_id
        self._seen: dict = {}

    def start_generation(self) -> None:
        """Forget this generation's structural mutations (numbers keep increasing)."""
        self._seen = {}

    def _new_innovation(self) -> int:
        self.next_innovation += 1
        return self.next_innovation - 1

    def edge(self, source: int, target: int) -> int:
        """Innovation number of a new edge source -> target."""
        key = ("edge", source, target)
        if key not in self._seen:
            self._seen[key] = self._new_innovation()
        return self._seen[key]

    def split(self, innovation: int) -> tuple[int, int, int]:
        """(node id, innovation in, innovation out) of the split of an edge."""
        key = ("split", innovation)
        if key not in self._seen:
            node = self.next_node_id
            self.next_node_id += 1
            self._seen[key] = (node, self._new_innovation(), self._new_innovation())
        return self._seen[key]

    def state(self) -> dict:
        """Counters for a checkpoint (taken between generations)."""
        return {"next_innovation": self.next_innovation, "next_node_id": self.next_node_id}


def mutate(
    genome: Genome,
    rates: MutationRates,
    tracker: InnovationTracker,
    rng: np.random.Generator,
    config: AgentConfig,
) -> Genome:
    """Apply every per-gene mutation once; the result is validated (acyclic)."""
    acts = {n.id: n.activation for n in genome.nodes if n.type == "hidden"}
    edges = {e.innovation: [e.source, e.target, e.weight, e.enabled] for e in genome.edges}
    # weights
    keys = sorted(edges)
    hit = rng.random(len(keys)) < rates.weight
    nudge = rng.random(len(keys)) < config.weight_nudge_probability
    step = rng.normal(0.0, config.weight_nudge_std, len(keys))
    fresh = rng.uniform(*WEIGHT_RANGE, len(keys))
    for i, k in enumerate(keys):
        if hit[i]:
            w = edges[k][2] + step[i] if nudge[i] else fresh[i]
            edges[k][2] = float(np.clip(w, *WEIGHT_RANGE))
    # activations of hidden nodes
    hidden = sorted(acts)
    hit = rng.random(len(hidden)) < rates.activation
    shift = rng.integers(1, len(ACTIVATIONS), len(hidden))
    for i, n in enumerate(hidden):
        if hit[i]:
            acts[n] = ACTIVATIONS[(ACTIVATIONS.index(acts[n]) + shift[i]) % len(ACTIVATIONS)]
    # add nodes: split enabled edges
    keys = [k for k in sorted(edges) if edges[k][3]]
    hit = rng.random(len(keys)) < rates.add_node
    new_act = rng.integers(0, len(ACTIVATIONS), len(keys))
    for i, k in enumerate(keys):
        if not hit[i] or len(acts) >= config.max_hidden_nodes:
            continue
        node, inn_in, inn_out = tracker.split(k)
        if node in acts:
            continue
        s, t, w, _ = edges[k]
        edges[k][3] = False
        acts[node] = ACTIVATIONS[new_act[i]]
        edges[inn_in] = [s, node, 1.0, True]
        edges[inn_out] = [node, t, w, True]
    # add edges between absent pairs when acyclic
    sources = [*INPUT_IDS, BIAS_ID, *sorted(acts)]
    targets = [*sorted(acts), *OUTPUT_IDS]
    present = {(e[0], e[1]) for e in edges.values()}
    cand = [(s, t) for s in sources for t in targets if s != t and (s, t) not in present]
    hit = rng.random(len(cand)) < rates.add_edge
    weights = rng.uniform(*WEIGHT_RANGE, len(cand))
    for i, (s, t) in enumerate(cand):
        if hit[i] and not has_path([(e[0], e[1]) for e in edges.values()], t, s):
            edges[tracker.edge(s, t)] = [s, t, float(weights[i]), True]
    # remove edges (only when both ends keep another enabled edge on that side)
    keys = [k for k in sorted(edges) if edges[k][3]]
    hit = rng.random(len(keys)) < config.removal_factor * rates.add_edge
    for i, k in enumerate(keys):
        if hit[i]:
            s, t = edges[k][0], edges[k][1]
            on = [e for e in edges.values() if e[3]]
            if sum(e[0] == s for e in on) > 1 and sum(e[1] == t for e in on) > 1:
                del edges[k]
    # remove hidden nodes, reconnecting predecessors to successors (weight = product)
    hidden = sorted(acts)
    hit = rng.random(len(hidden)) < config.removal_factor * rates.add_node
    for i, n in enumerate(hidden):
        if not hit[i]:
            continue
        ins = [(e[0], e[2]) for e in edges.values() if e[1] == n and e[3]]
        outs = [(e[1], e[2]) for e in edges.values() if e[0] == n and e[3]]
        for k in [k for k, e in edges.items() if n in (e[0], e[1])]:
            del edges[k]
        del acts[n]
        by_pair = {(e[0], e[1]): k for k, e in edges.items()}
        for p, w_in in ins:
            for s, w_out in outs:
                if (p, s) in by_pair:
                    edges[by_pair[(p, s)]][3] = True
                else:
                    edges[tracker.edge(p, s)] = [p, s, w_in * w_out, True]
    child = _assemble(genome, acts, edges)
    validate_genome(child)
    return child


def _assemble(template: Genome, acts: dict, edges: dict) -> Genome:
    nodes = [n for n in template.nodes if n.type != "hidden"]
    nodes += [NodeGene(id=i, type="hidden", activation=a) for i, a in acts.items()]
    genes = [
        EdgeGene(source=s, target=t, weight=float(w), enabled=bool(en), innovation=k)
        for k, (s, t, w, en) in edges.items()
    ]
    return make_genome(nodes, genes)


def crossover(
    fitter: Genome, other: Genome, rng: np.random.Generator, *, retries: int = 3
) -> Genome:
    """Child aligned on innovation numbers: matching genes from either parent at random,
    disjoint and excess genes (and so the topology) from the fitter parent.

    A child that fails validation (e.g. a cycle) is redrawn up to ``retries`` times, then
    the fitter parent is copied.
    """
    other_edges = {e.innovation: e for e in other.edges}
    other_acts = {n.id: n.activation for n in other.nodes if n.type == "hidden"}
    for _ in range(retries):
        pick_e = rng.random(len(fitter.edges)) < 0.5
        pick_n = rng.random(len(fitter.nodes)) < 0.5
        edges = {}
        for e, pick in zip(fitter.edges, pick_e, strict=True):
            src = other_edges.get(e.innovation) if pick else None
            g = src if src is not None and (src.source, src.target) == (e.source, e.target) else e
            edges[e.innovation] = [g.source, g.target, g.weight, g.enabled]
        acts = {
            n.id: other_acts[n.id] if p and n.id in other_acts else n.activation
            for n, p in zip(fitter.nodes, pick_n, strict=True)
            if n.type == "hidden"
        }
        child = _assemble(fitter, acts, edges)
        try:
            validate_genome(child)
            return child
        except ValueError:
            continue
    return fitter

