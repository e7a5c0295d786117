"""AGENT operators: mutation, crossover, topology niches, selection and the two controllers.

Fitness is MINIMISED (it is R_min in metres). Everything here is a pure function of its
arguments and an explicit ``np.random.Generator``; the run loop is in
:mod:`drake_ca.evolution`. The choices DESIGN.md leaves open are listed in docs/agent.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np
from scipy.sparse.csgraph import minimum_spanning_tree
from scipy.spatial.distance import cdist

from drake_ca.errors import check_range
from drake_ca.network import (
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

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

RATE_NAMES = ("weight", "add_node", "add_edge", "activation")


@dataclass(frozen=True, kw_only=True)
class AgentConfig:
    """AGENT hyperparameters (training/agent.toml). Rates are per gene and per generation."""

    population: int = 100
    """Genomes per generation."""
    generations: int = 30
    """Generations evaluated, the initial one included."""
    seed: int = 0
    """Seed of the run's ``np.random.default_rng``."""
    weight_rate: float = 0.10
    """Initial probability that an edge's weight mutates."""
    weight_rate_bounds: tuple[float, float] = (0.01, 0.2)
    add_node_rate: float = 0.003
    """Initial probability that an enabled edge is split by a new hidden node."""
    add_node_rate_bounds: tuple[float, float] = (0.002, 0.05)
    add_edge_rate: float = 0.007
    """Initial probability that an absent (from, to) pair gets an edge (if acyclic)."""
    add_edge_rate_bounds: tuple[float, float] = (0.005, 0.1)
    activation_rate: float = 0.01
    """Initial probability that a hidden node switches to another activation."""
    activation_rate_bounds: tuple[float, float] = (0.01, 0.15)
    removal_factor: float = 0.8
    """Edge / node removal rates are this times the add-edge / add-node rates."""
    weight_nudge_probability: float = 0.9
    """A weight mutation is a Gaussian nudge with this probability, else a fresh uniform draw."""
    weight_nudge_std: float = 0.1
    """Standard deviation of the nudge (weights are clipped to [-1, 1])."""
    max_hidden_nodes: int = 20
    """No node is added to a genome that has this many hidden nodes."""
    crossover_probability: float = 0.85
    crossover_retries: int = 3
    """Crossovers tried before a child falls back to a copy of the fitter parent."""
    genomes_per_niche: int = 10
    """Niches = min(ceil(population / genomes_per_niche), max_niches)."""
    max_niches: int = 8
    node_distance_weight: float = 1.0
    """Weight of node-count differences (by node type) in the topology distance."""
    edge_distance_weight: float = 1.0
    """Weight of edge-count differences (by type pair) in the topology distance."""
    elite_fraction: float = 0.05
    """Fraction of the population (at least one) copied unchanged, best first."""
    goodness_floor: float = 0.01
    """Goodness of the worst genome in fitness sharing (the best has 1 + floor)."""
    tournament_entrants: int = 5
    tournament_winners: int = 2
    """Initial winners-to-entrants ratio = tournament_winners / tournament_entrants."""
    tournament_ratio_bounds: tuple[float, float] = (0.1, 0.6)
    max_tournament_entrants: int = 10
    diversity_target_per_genome: float = 1.0
    """Initial diversity target divided by (population - 1): the mean MST edge length."""
    diversity_gain: float = 1.0
    diversity_step_cap: float = 0.5
    """|log change| of the tournament ratio per generation is at most gain x cap."""
    improvement_window: int = 5
    """Generations over which the best's and the mean's improvements are compared."""
    mutation_gain: float = 1.0
    mutation_step_cap: float = 0.5
    """|log change| of every mutation rate per generation is at most gain x cap."""
    eval_chunk_size: int = 50
    """Genomes per evaluation task (fixed, so results do not depend on the worker count)."""
    eval_retries: int = 2
    """Resubmissions of a failed evaluation chunk before the run fails."""
    nonfinite_fitness: float = 1.0e6
    """Fitness given to a genome whose fitness came back NaN or infinite."""
    mean_range_weight: float = 0.01
    """Objective = R_min + this x mean r* over the training angles (0: the paper's R_min;
    training/agent_paper.toml).

    A small weight keeps R_min first and breaks its ties by how good the maneuver is at the
    other angles, which R_min alone does not see (docs/training.md).
    """

    def __post_init__(self) -> None:
        check_range("population", self.population, 2, math.inf)
        check_range("generations", self.generations, 1, math.inf)
        check_range("mean_range_weight", self.mean_range_weight, 0.0, 1.0)
        for name in RATE_NAMES:
            lo, hi = getattr(self, f"{name}_rate_bounds")
            check_range(f"{name}_rate_bounds", [lo, hi], 0.0, 1.0)
            check_range(f"{name}_rate", getattr(self, f"{name}_rate"), lo, hi)
        for name in ("removal_factor", "weight_nudge_probability", "crossover_probability"):
            check_range(name, getattr(self, name), 0.0, 1.0)
        check_range("elite_fraction", self.elite_fraction, 0.0, 1.0, high_open=True)
        lo, hi = self.tournament_ratio_bounds
        check_range("tournament_ratio_bounds", [lo, hi], 0.0, 1.0, low_open=True)
        check_range("tournament_winners", self.tournament_winners, 1, self.tournament_entrants - 1)
        check_range("eval_chunk_size", self.eval_chunk_size, 1, math.inf)
        check_range("max_tournament_entrants", self.max_tournament_entrants, 2, math.inf)

    @property
    def n_niches(self) -> int:
        """min(ceil(N / genomes_per_niche), max_niches)."""
        return min(math.ceil(self.population / self.genomes_per_niche), self.max_niches)

    @property
    def n_elites(self) -> int:
        """Genomes copied unchanged into the next generation."""
        return max(1, round(self.elite_fraction * self.population))

    def to_dict(self) -> dict:
        """JSON-ready field values."""
        return {f.name: _plain(getattr(self, f.name)) for f in fields(self)}

    @classmethod
    def from_dict(cls, data: dict) -> AgentConfig:
        """Build from flat field values (tuples may be lists); unknown keys are an error."""
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown AGENT settings {unknown}; allowed: {sorted(names)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})


def _plain(v):
    return list(v) if isinstance(v, tuple) else v


def load_agent_config(path: str | Path, **overrides) -> AgentConfig:
    """Read a TOML file (its tables are only grouping and are flattened) plus overrides."""
    with open(path, "rb") as fh:
        raw = tomllib.load(fh)
    flat: dict = {}
    for key, value in raw.items():
        items = value.items() if isinstance(value, dict) else [(key, value)]
        for k, v in items:
            if k in flat:
                raise ValueError(f"{path}: setting {k!r} appears twice")
            flat[k] = v
    flat.update({k: v for k, v in overrides.items() if v is not None})
    return AgentConfig.from_dict(flat)


@dataclass(frozen=True, kw_only=True)
class MutationRates:
    """Current per-gene mutation rates (removal rates follow the add rates)."""

    weight: float
    add_node: float
    add_edge: float
    activation: float

    @classmethod
    def initial(cls, config: AgentConfig) -> MutationRates:
        """The rates the configuration starts with."""
        return cls(**{n: getattr(config, f"{n}_rate") for n in RATE_NAMES})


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


# ------------------------------------------------------------------ niches and sharing

NODE_CLASSES = ("input", "bias", "output", *(f"hidden:{a}" for a in ACTIVATIONS))


def _node_class(n: NodeGene) -> int:
    return NODE_CLASSES.index(f"hidden:{n.activation}" if n.type == "hidden" else n.type)


def topology_features(genome: Genome, config: AgentConfig) -> np.ndarray:
    """Weighted node counts by class and enabled-edge counts by class pair (42 numbers).

    Node classes are input, bias, output and hidden by activation (AGENT's node "types").
    """
    c = len(NODE_CLASSES)
    cls = {n.id: _node_class(n) for n in genome.nodes}
    nodes = np.bincount(list(cls.values()), minlength=c).astype(float)
    pairs = [cls[e.source] * c + cls[e.target] for e in genome.edges if e.enabled]
    edges = np.bincount(pairs, minlength=c * c).astype(float)
    return np.concatenate(
        [config.node_distance_weight * nodes, config.edge_distance_weight * edges]
    )


def distance_matrix(features: np.ndarray) -> np.ndarray:
    """Topology distance (L1 between weighted count vectors) for all pairs."""
    return cdist(features, features, "cityblock")


def mst_diversity(features: np.ndarray) -> float:
    """Weight of the minimum spanning tree of the population under the topology distance.

    Identical topologies are merged first (they add nothing, and scipy reads a zero
    distance as a missing edge).
    """
    uniq = np.unique(features, axis=0)
    if len(uniq) < 2:
        return 0.0
    return float(minimum_spanning_tree(distance_matrix(uniq)).sum())


def k_medoids(dist: np.ndarray, features: np.ndarray, k: int, order: np.ndarray) -> np.ndarray:
    """Deterministic k-medoids niche labels (0 .. k_eff-1), k_eff = min(k, distinct topologies).

    Medoids start farthest-first from ``order[0]`` (the best genome), then alternate between
    assignment (nearest medoid, ties to the lower niche) and medoid update (the member with
    the least summed distance to its niche).
    """
    _, first = np.unique(features, axis=0, return_index=True)
    k = min(k, len(first))
    medoids = [int(order[0])]
    while len(medoids) < k:
        d = dist[:, medoids].min(axis=1)
        medoids.append(int(np.argmax(d)))
    for _ in range(30):
        labels = np.argmin(dist[:, medoids], axis=1)
        new = []
        for j in range(k):
            members = np.flatnonzero(labels == j)
            new.append(int(members[np.argmin(dist[np.ix_(members, members)].sum(axis=1))]))
        if new == medoids:
            break
        medoids = new
    return np.argmin(dist[:, medoids], axis=1)


def goodness(fitness: np.ndarray, floor: float) -> np.ndarray:
    """Positive, larger-is-better transform of a minimised fitness: floor + (worst - f) / span."""
    f = np.asarray(fitness, dtype=float)
    span = f.max() - f.min()
    if span <= 0:
        return np.ones_like(f)
    return floor + (f.max() - f) / span


def niche_offspring(labels: np.ndarray, good: np.ndarray, n_children: int) -> np.ndarray:
    """Children per niche, proportional to its summed shared goodness (= mean goodness).

    Shared goodness is goodness / niche size; counts by largest remainder (ties to the
    lower niche).
    """
    k = int(labels.max()) + 1
    size = np.bincount(labels, minlength=k)
    share = np.bincount(labels, weights=good / size[labels], minlength=k)
    quota = n_children * share / share.sum()
    counts = np.floor(quota).astype(int)
    rest = n_children - counts.sum()
    order = np.lexsort((np.arange(k), -(quota - counts)))
    counts[order[:rest]] += 1
    return counts


def tournament_sizes(ratio: float, max_entrants: int) -> tuple[int, int]:
    """(winners, entrants) with 1 <= winners < entrants <= max_entrants closest to ratio."""
    best = None
    for enter in range(2, max_entrants + 1):
        for win in range(1, enter):
            err = abs(win / enter - ratio)
            if best is None or err < best[0] - 1e-12:
                best = (err, win, enter)
    return best[1], best[2]


def mating_pool(
    members: np.ndarray,
    fitness: np.ndarray,
    n: int,
    winners: int,
    entrants: int,
    rng: np.random.Generator,
) -> list[int]:
    """``n`` parents of one niche from repeated tournaments (lowest fitness wins)."""
    pool: list[int] = []
    enter = min(entrants, len(members))
    win = min(winners, enter)
    while len(pool) < n:
        drawn = rng.choice(members, size=enter, replace=False)
        ranked = drawn[np.lexsort((drawn, fitness[drawn]))]
        pool.extend(int(i) for i in ranked[:win])
    return pool[:n]


# ------------------------------------------------------------------ controllers


def target_diversity(config: AgentConfig, generation: int) -> float:
    """Falls linearly from target_per_genome x (N - 1) at generation 0 to 0 at the last."""
    start = config.diversity_target_per_genome * (config.population - 1)
    frac = generation / max(config.generations - 1, 1)
    return start * max(0.0, 1.0 - frac)


def update_tournament_ratio(
    ratio: float, diversity: float, target: float, config: AgentConfig
) -> float:
    """Diversity below target raises the winners-to-entrants ratio (less selection
    pressure), above target lowers it; log-step gain x clip((target - D) / (N - 1), +-cap),
    result clipped to tournament_ratio_bounds."""
    change = np.clip(
        (target - diversity) / (config.population - 1),
        -config.diversity_step_cap,
        config.diversity_step_cap,
    )
    return float(
        np.clip(ratio * math.exp(config.diversity_gain * change), *config.tournament_ratio_bounds)
    )


def improvement(series, window: int) -> float:
    """Decrease of a minimised series over the last ``window`` generations (>= 0)."""
    s = np.asarray(series, dtype=float)
    ref = s[max(0, len(s) - 1 - window)]
    return max(0.0, float(ref - s[-1]))


def update_mutation_rates(
    rates: MutationRates, best_history, mean_history, config: AgentConfig
) -> MutationRates:
    """Scale every rate by exp(gain x c), within its bounds, where
    c = clip((I_mean - I_best) / max(I_mean, I_best), +-cap): the best stagnating relative
    to the mean (or both stagnating, c = +cap) raises the rates; the best improving faster
    than the mean lowers them. Unchanged before two generations exist."""
    if len(best_history) < 2:
        return rates
    ib = improvement(best_history, config.improvement_window)
    im = improvement(mean_history, config.improvement_window)
    scale = max(ib, im)
    cap = config.mutation_step_cap
    c = cap if scale <= 0 else float(np.clip((im - ib) / scale, -cap, cap))
    factor = math.exp(config.mutation_gain * c)
    new = {
        n: float(np.clip(getattr(rates, n) * factor, *getattr(config, f"{n}_rate_bounds")))
        for n in RATE_NAMES
    }
    return replace(rates, **new)
