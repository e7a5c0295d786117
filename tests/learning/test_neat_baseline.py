"""NEAT baseline (neat-python 2.0): tiny runs, the batch adapter, input validation."""

from __future__ import annotations

import csv
import json
import math
import random

import numpy as np
import pytest

neat = pytest.importorskip("neat")

from drake_ca.core.network import OUTPUT_RANGES  # noqa: E402
from drake_ca.learning.neat_baseline import (  # noqa: E402
    NeatBatch,
    NeatRminFitness,
    compile_genome,
    load_neat_config,
    reference_outputs,
    train_neat,
)
from drake_ca.learning.training import RminTieBreakFitness  # noqa: E402


def _population(n=8, seed=3, mutations=4):
    """A small neat population, mutated a few times so it has hidden nodes."""
    config, _ = load_neat_config(population=n)
    random.seed(seed)
    pop = neat.Population(config, seed=seed)
    genomes = list(pop.population.values())
    for g in genomes:
        for _ in range(mutations):
            g.mutate_add_node(config.genome_config)
            g.mutate(config.genome_config)
    return config, genomes


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("neat")
    return out, train_neat(
        out_dir=out,
        seed=0,
        population=10,
        generations=2,
        flyability="none",
        figures=False,
        log_stream=False,
    )


@pytest.mark.slow
def test_tiny_run_returns_finite_r_min_and_writes_files(tiny_run):
    out, summary = tiny_run
    assert math.isfinite(summary["r_min_m"]) and summary["r_min_m"] > 0
    assert summary["generations"] == 2 and summary["population"] == 10 and summary["seed"] == 0
    for name in ("history.csv", "best.json", "run.json", "neat.cfg"):
        assert (out / name).is_file(), name
    with open(out / "history.csv", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["generation"]) for r in rows] == [0, 1]
    assert {"generation", "best", "mean"} <= set(rows[0])
    assert min(float(r["best"]) for r in rows) == pytest.approx(summary["r_min_m"])
    best = json.loads((out / "best.json").read_text())
    assert best["input_keys"] == [-1, -2, -3, -4] and best["output_keys"] == [0, 1, 2]
    assert all({"in", "out", "weight", "enabled"} <= set(c) for c in best["connections"])
    assert [n["activation"] for n in best["nodes"] if n["type"] == "output"] == ["identity"] * 3
    assert best["metadata"]["r_min_m"] == pytest.approx(summary["r_min_m"])
    assert json.loads((out / "run.json").read_text())["r_min_m"] == pytest.approx(
        summary["r_min_m"]
    )


@pytest.mark.slow
def test_best_json_reproduces_r_min(tiny_run):
    out, summary = tiny_run
    net = json.loads((out / "best.json").read_text())["network"]
    r = NeatRminFitness(RminTieBreakFitness(flyability="none"))([net])
    assert r[0] == pytest.approx(summary["r_min_m"])


@pytest.mark.slow
def test_same_seed_same_run(tiny_run, tmp_path):
    _, summary = tiny_run
    state = random.getstate()
    again = train_neat(
        out_dir=tmp_path,
        seed=0,
        population=10,
        generations=2,
        flyability="none",
        figures=False,
        log_stream=False,
    )
    assert again["r_min_m"] == summary["r_min_m"]
    assert random.getstate() == state  # the caller's random state is restored


def test_adapter_outputs_in_ranges_and_match_neat_activate():
    config, genomes = _population()
    assert any(len(g.nodes) > 3 for g in genomes)
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (len(genomes), 25, 4))
    x[:, :5] *= 50  # far outside [-1, 1]: outputs still clipped to their ranges
    batch = NeatBatch([compile_genome(g, config) for g in genomes])
    out = batch(x)
    assert out.shape == (len(genomes), 25, 3) and batch.n_policies == len(genomes)
    for k, (lo, hi) in enumerate(OUTPUT_RANGES):
        assert np.all((out[..., k] >= lo) & (out[..., k] <= hi))
    for p, g in enumerate(genomes):
        np.testing.assert_allclose(
            out[p], reference_outputs(g, config, x[p]), rtol=1e-12, atol=1e-12
        )


def test_adapter_rejects_bad_shapes():
    config, genomes = _population(n=2, mutations=0)
    batch = NeatBatch([compile_genome(g, config) for g in genomes])
    with pytest.raises(ValueError, match="inputs have shape"):
        batch(np.zeros((3, 4, 4)))
    with pytest.raises(ValueError, match="at least one"):
        NeatBatch([])


@pytest.mark.parametrize("population", [0, -5])
def test_bad_population_names_value(tmp_path, population):
    with pytest.raises(ValueError, match=rf"population={population}"):
        train_neat(out_dir=tmp_path, population=population, generations=1, flyability="none")


def test_bad_generations_names_value(tmp_path):
    with pytest.raises(ValueError, match=r"generations=0"):
        train_neat(out_dir=tmp_path, population=10, generations=0, flyability="none")


@pytest.mark.slow
def test_mean_range_weight_objective(tmp_path):
    s = train_neat(
        out_dir=tmp_path,
        seed=2,
        population=6,
        generations=1,
        flyability="none",
        mean_range_weight=0.01,
        figures=False,
        log_stream=False,
    )
    assert s["mean_range_weight"] == 0.01
    assert s["fitness"] == pytest.approx(s["r_min_m"] + 0.01 * s["mean_r_star_m"])
    with pytest.raises(ValueError, match=r"mean_range_weight=2"):
        train_neat(out_dir=tmp_path, population=6, generations=1, mean_range_weight=2.0)
