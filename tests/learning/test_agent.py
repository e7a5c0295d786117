"""AGENT operators keep genomes valid; controllers move in their documented directions."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drake_ca.core.network import has_path, initial_genome, validate_genome
from drake_ca.learning.agent import (
    AgentConfig,
    InnovationTracker,
    MutationRates,
    crossover,
    distance_matrix,
    goodness,
    k_medoids,
    load_agent_config,
    mst_diversity,
    mutate,
    niche_offspring,
    target_diversity,
    topology_features,
    tournament_sizes,
    update_mutation_rates,
    update_tournament_ratio,
)
from drake_ca.learning.agent_select import best_index, ranking

CFG = AgentConfig(max_hidden_nodes=15)
STRONG = MutationRates(weight=0.2, add_node=0.05, add_edge=0.1, activation=0.15)


def lineage(seed, n=4, steps=8):
    rng = np.random.default_rng(seed)
    tracker = InnovationTracker()
    pop = [initial_genome(rng) for _ in range(n)]
    for _ in range(steps):
        tracker.start_generation()
        pop = [mutate(g, STRONG, tracker, rng, CFG) for g in pop]
    return pop, rng


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 100_000))
@pytest.mark.slow
def test_mutation_and_crossover_keep_genomes_valid(seed):
    pop, rng = lineage(seed)
    for g in pop:
        validate_genome(g)
        assert g.n_hidden <= CFG.max_hidden_nodes
        assert all(-1 <= e.weight <= 1 for e in g.edges)
    for a in pop:
        for b in pop:
            child = crossover(a, b, rng)
            validate_genome(child)
            assert {(e.source, e.target) for e in child.edges} == {
                (e.source, e.target) for e in a.edges
            }


def test_same_structural_mutation_same_innovation():
    tracker = InnovationTracker()
    tracker.start_generation()
    assert tracker.edge(0, 8) == tracker.edge(0, 8)
    assert tracker.split(3) == tracker.split(3)
    n1 = tracker.edge(1, 9)
    tracker.start_generation()
    assert tracker.edge(1, 9) != n1


def test_networks_shrink_as_well_as_grow():
    pop, rng = lineage(1, n=20, steps=15)
    tracker = InnovationTracker(10_000, 10_000)
    shrink = MutationRates(weight=0.1, add_node=0.05, add_edge=0.1, activation=0.01)
    cfg = AgentConfig(removal_factor=1.0)
    removed_node = False
    for g in pop:
        child = mutate(g, shrink, tracker, rng, cfg)
        removed_node |= bool(
            {n.id for n in g.nodes if n.type == "hidden"} - {n.id for n in child.nodes}
        )
    assert removed_node


def test_mutation_is_deterministic():
    a, _ = lineage(7)
    b, _ = lineage(7)
    assert a == b


def test_distance_niches_and_mst():
    pop, _ = lineage(2, n=30, steps=10)
    feats = np.array([topology_features(g, CFG) for g in pop])
    d = distance_matrix(feats)
    assert np.allclose(d, d.T) and np.all(np.diag(d) == 0)
    labels = k_medoids(d, feats, 3, np.arange(30))
    assert set(labels) == {0, 1, 2}
    # duplicates do not change the MST weight
    assert mst_diversity(np.vstack([feats, feats[:5]])) == pytest.approx(mst_diversity(feats))
    assert mst_diversity(np.zeros((5, 3))) == 0.0
    line = np.array([[0.0], [1.0], [3.0]])
    assert mst_diversity(line) == pytest.approx(3.0)


def test_goodness_and_offspring():
    f = np.array([400.0, 10.0, 20.0, 400.0])
    g = goodness(f, 0.01)
    assert g[1] > g[2] > g[0] == g[3] > 0
    counts = niche_offspring(np.array([0, 1, 1, 0]), g, 10)
    assert counts.sum() == 10 and counts[1] > counts[0]


def test_tournament_sizes():
    assert tournament_sizes(0.4, 10) == (2, 5)
    win, enter = tournament_sizes(0.1, 10)
    assert win / enter == pytest.approx(0.1)


def test_diversity_controller_direction():
    cfg = AgentConfig()
    assert update_tournament_ratio(0.3, 0.0, 50.0, cfg) > 0.3  # below target: less pressure
    assert update_tournament_ratio(0.3, 500.0, 50.0, cfg) < 0.3  # above target: more pressure
    lo, hi = cfg.tournament_ratio_bounds
    assert update_tournament_ratio(hi, 0.0, 1e6, cfg) == hi
    assert update_tournament_ratio(lo, 1e6, 0.0, cfg) == lo
    assert target_diversity(cfg, 0) == pytest.approx(99.0)
    assert target_diversity(cfg, cfg.generations - 1) == 0.0
    assert target_diversity(cfg, 10) > target_diversity(cfg, 20)


def test_mutation_controller_direction():
    cfg = AgentConfig()
    r0 = MutationRates.initial(cfg)
    best_stalls = update_mutation_rates(r0, [50, 50, 50], [300, 250, 200], cfg)
    best_improves = update_mutation_rates(r0, [300, 200, 100], [300, 300, 300], cfg)
    both_stall = update_mutation_rates(r0, [50, 50, 50], [90, 90, 90], cfg)
    assert best_stalls.weight > r0.weight and best_stalls.add_node > r0.add_node
    assert both_stall.add_edge > r0.add_edge
    # activation starts at its lower bound, so only the others can fall
    assert best_improves.weight < r0.weight and best_improves.add_edge < r0.add_edge
    assert best_improves.activation == r0.activation  # already at its lower bound
    assert update_mutation_rates(r0, [1.0], [2.0], cfg) == r0
    high = MutationRates(weight=0.2, add_node=0.05, add_edge=0.1, activation=0.15)
    assert update_mutation_rates(high, [5, 5, 5], [9, 8, 7], cfg) == high  # at the bounds


def test_toml_matches_defaults_and_rejects_unknown(tmp_path):
    assert load_agent_config("training/agent.toml") == AgentConfig()
    assert load_agent_config("training/agent.toml", population=10).population == 10
    bad = tmp_path / "bad.toml"
    bad.write_text("[run]\npopulaton = 3\n")
    with pytest.raises(ValueError, match="unknown"):
        load_agent_config(bad)
    with pytest.raises(ValueError, match="weight_rate"):
        AgentConfig(weight_rate=0.5)


def test_has_path():
    assert has_path([(0, 1), (1, 2)], 0, 2) and not has_path([(0, 1), (1, 2)], 2, 0)


def test_ranking_lowest_first_ties_to_the_lower_index():
    f = np.array([3.0, 1.0, 2.0, 1.0, 3.0])
    assert ranking(f).tolist() == [1, 3, 2, 0, 4]
    assert best_index(f) == 1 and best_index(f[::-1]) == 1  # reversed: the 1.0 at index 1 first
    # a mating pool's draw: positions ordered by fitness, ties by the genome index given
    drawn = np.array([4, 0, 3, 1])
    assert drawn[ranking(f[drawn], drawn)].tolist() == [1, 3, 0, 4]
