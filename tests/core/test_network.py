"""Genome validation, batched forward pass and network JSON files."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drake_ca.core.network import (
    OUTPUT_IDS,
    EdgeGene,
    NetworkBatch,
    activate,
    forward,
    initial_genome,
    load_network,
    make_genome,
    network_document,
    save_network,
    scale_outputs,
    topological_order,
)
from drake_ca.learning.agent import AgentConfig, InnovationTracker, MutationRates, mutate


def naive_forward(genome, x):
    """Per-node evaluation in topological order (the reference)."""
    nodes = genome.node_map()
    order = topological_order(nodes, [(e.source, e.target) for e in genome.edges])
    val = {i: x[:, i] for i in range(4)}
    val[4] = np.ones(len(x))
    for n in order:
        if n in val:
            continue
        pre = sum(e.weight * val[e.source] for e in genome.edges if e.enabled and e.target == n)
        pre = pre + np.zeros(len(x))
        val[n] = activate(nodes[n].activation, pre)
    return scale_outputs(np.stack([val[o] for o in OUTPUT_IDS], axis=1))


def grown(seed, steps=6):
    """A genome grown by strong mutation (hidden nodes, all activations)."""
    rng = np.random.default_rng(seed)
    cfg = AgentConfig(max_hidden_nodes=12)
    rates = MutationRates(weight=0.2, add_node=0.3, add_edge=0.1, activation=0.15)
    tracker = InnovationTracker()
    g = initial_genome(rng)
    for _ in range(steps):
        tracker.start_generation()
        g = mutate(g, rates, tracker, rng, cfg)
    return g


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000))
@pytest.mark.slow
def test_batched_forward_matches_naive(seed):
    genomes = [grown(seed + i) for i in range(4)]
    x = np.random.default_rng(seed).uniform(-1, 1, (4, 7, 4))
    y = NetworkBatch(genomes)(x)
    for p, g in enumerate(genomes):
        np.testing.assert_allclose(y[p], naive_forward(g, x[p]), atol=1e-12)
        np.testing.assert_allclose(forward(g, x[p]), y[p], atol=1e-12)


def test_initial_outputs_spread_over_ranges():
    rng = np.random.default_rng(0)
    y = NetworkBatch([initial_genome(rng) for _ in range(100)])(rng.uniform(-1, 1, (100, 36, 4)))
    assert y.shape == (100, 36, 3)
    for k, hi in enumerate((5.0, 30.0, 1.0)):
        col = y[..., k]
        assert col.min() >= 0 and col.max() <= hi
        at_bound = np.mean((col == 0) | (col == hi))
        assert at_bound < 0.5
        assert np.std(col) > 0.2 * hi


def test_shared_inputs_and_bad_shape():
    g = [initial_genome(np.random.default_rng(1)), initial_genome(np.random.default_rng(2))]
    nb = NetworkBatch(g)
    x = np.random.default_rng(0).uniform(-1, 1, (5, 4))
    np.testing.assert_allclose(nb(x), nb(np.stack([x, x])))
    with pytest.raises(ValueError, match="required"):
        nb(np.zeros((3, 5, 4)))


def test_json_round_trip(tmp_path):
    g = grown(3)
    path = save_network(tmp_path / "net.json", g, {"note": "x"})
    g2, doc = load_network(path)
    assert g2 == g
    assert doc["metadata"] == {"note": "x"} and doc["schema_version"] == 1
    assert not list(tmp_path.glob("*.tmp*"))


def test_a_network_file_is_parsed_once_per_process(tmp_path):
    from drake_ca.core import network_io

    g = grown(4)
    path = save_network(tmp_path / "once.json", g, {"note": "x"})
    before = network_io.STATS["parsed"]
    (g1, d1), (g2, d2) = load_network(path), load_network(str(path))
    assert network_io.STATS["parsed"] == before + 1
    assert g1 == g2 == g and d1 == d2 and d1 is not d2  # each caller its own document
    d1["metadata"]["note"] = "changed"
    assert load_network(path)[1]["metadata"] == {"note": "x"}
    save_network(path, g, {"note": "y"})  # a rewritten file is read again
    assert load_network(path)[1]["metadata"] == {"note": "y"}
    assert network_io.STATS["parsed"] == before + 2


def _write(tmp_path, doc):
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(doc) if isinstance(doc, dict) else doc)
    return p


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda d: d.update(schema_version=99), "schema_version"),
        (lambda d: d.update(n_inputs=5), "n_inputs"),
        (lambda d: d["nodes"].pop(0), "input"),
        (lambda d: d["edges"].append(dict(d["edges"][0], to=99, innovation=999)), "dangling"),
        (
            lambda d: d["nodes"].append({"id": 8, "type": "hidden", "activation": "tanh"}),
            "activation",
        ),
        (lambda d: d["edges"][0].update(weight=3.0), "weight"),
        (lambda d: d["edges"].append(dict(d["edges"][0], innovation=999)), "duplicate"),
        (
            lambda d: d["edges"].append(
                dict(d["edges"][0], **{"from": 5, "to": 6, "innovation": 998})
            ),
            "output",
        ),
        (lambda d: d.update(outputs=[]), "output ranges"),
    ],
)
def test_malformed_files_rejected(tmp_path, edit, message):
    doc = network_document(grown(5))
    edit(doc)
    with pytest.raises(ValueError, match=message):
        load_network(_write(tmp_path, doc))


def test_cycle_and_bad_json_rejected(tmp_path):
    g = initial_genome(np.random.default_rng(0))
    doc = network_document(g)
    doc["nodes"] += [
        {"id": 8, "type": "hidden", "activation": "sigmoid"},
        {"id": 9, "type": "hidden", "activation": "sigmoid"},
    ]
    doc["edges"] += [
        {"from": 8, "to": 9, "weight": 0.5, "enabled": True, "innovation": 100},
        {"from": 9, "to": 8, "weight": 0.5, "enabled": False, "innovation": 101},
    ]
    with pytest.raises(ValueError, match="cycle"):
        load_network(_write(tmp_path, doc))
    with pytest.raises(ValueError, match="not valid JSON"):
        load_network(_write(tmp_path, "{nope"))


def test_make_genome_rejects_cycle_via_validation():
    g = initial_genome(np.random.default_rng(0))
    bad = make_genome(
        g.nodes, [*g.edges, EdgeGene(source=5, target=0, weight=0.1, enabled=True, innovation=50)]
    )
    with pytest.raises(ValueError):
        NetworkBatch([bad])
