"""AGENT selection: topology niches, distances, diversity, tournaments and controllers.

Fitness is MINIMISED (the training objective, in metres); :func:`ranking` orders it, ties
to the lower index, and is the one ordering the run loop, its files and the tournaments use.
Genomes are compared by their weighted node and edge counts (:func:`topology_features`, L1
distance); the population's diversity is the weight of its minimum spanning tree under that
distance; niches are deterministic k-medoids clusters, and children are shared between niches
by goodness, then drawn by tournaments. The two controllers adapt the tournament ratio (to a
falling diversity target) and the mutation rates (to the best's improvement relative to the
mean's). Everything is a pure function of its arguments and an explicit
``np.random.Generator``; :mod:`drake_ca.learning.agent` re-exports the operators defined here.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from scipy.sparse.csgraph import minimum_spanning_tree
from scipy.spatial.distance import cdist

from drake_ca.core.network import ACTIVATIONS, Genome, NodeGene
from drake_ca.learning.agent_config import RATE_NAMES, AgentConfig, MutationRates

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


def ranking(fitness: np.ndarray, index: np.ndarray | None = None) -> np.ndarray:
    """Positions of ``fitness`` from best (lowest) to worst, ties to the lower ``index``.

    Args:
        fitness: Minimised fitness values.
        index: The genome index of each value (default ``0 .. n-1``); a mating pool passes
            the population indices of the genomes it drew.
    """
    f = np.asarray(fitness)
    return np.lexsort((np.arange(f.size) if index is None else index, f))


def best_index(fitness: np.ndarray) -> int:
    """Index of the best genome: the lowest fitness, the lowest index among equals."""
    return int(ranking(fitness)[0])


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
        ranked = drawn[ranking(fitness[drawn], drawn)]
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
