"""Flyability samples and classifiers: determinism, ground truth vs model, safe loading, CLI."""

from __future__ import annotations

import json
import shutil
import warnings
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import skops.io as sio

from drake_ca.cli import classifier as clf_cli
from drake_ca.cli.main import main as cli_main
from drake_ca.flyability import classifier as clf
from drake_ca.flyability.samples import (
    COLUMNS,
    DEFAULT_DATA_DIR,
    draw_parameters,
    generate,
    read_csv,
    simulate_sample,
)

MODELS = clf.DEFAULT_MODELS_DIR
FLATNESS_DATA = DEFAULT_DATA_DIR / "flatness"
"""Samples flown by the flatness controller: the data of the committed (top-level) models."""
MODEL_SETS = [(MODELS, FLATNESS_DATA), (MODELS / "pd", DEFAULT_DATA_DIR)]
"""(models folder, the samples it was fitted on): the default controller's and pd's."""


def _short_params(strategy, n, seed):
    """Parameters as generate() draws them, but only short maneuvers (for speed)."""
    return [p for p in draw_parameters(strategy, 40, np.random.default_rng(seed)) if p["tau_s"] < 0.6][:n]


@pytest.mark.slow
def test_generation_is_deterministic_and_independent_of_workers(tmp_path, monkeypatch):
    # Use short maneuvers only: patch the tau range of the sampler.
    import drake_ca.flyability.samples as fd

    monkeypatch.setattr(fd, "TAU_RANGE_S", (0.05, 0.4))
    a = generate("both", 2, seed=11, workers=2, out=tmp_path / "a", progress=False)
    with ThreadPoolExecutor(max_workers=1) as ex:
        b = generate("both", 2, seed=11, executor=ex, out=tmp_path / "b", progress=False)
    assert a == b
    assert [r["index"] for r in a["sc"]] == [0, 1]
    for name in ("dc", "sc"):
        fa = (tmp_path / "a" / f"flyability_{name}.csv").read_bytes()
        assert fa == (tmp_path / "b" / f"flyability_{name}.csv").read_bytes()
        rows = read_csv(tmp_path / "a" / f"flyability_{name}.csv")
        assert set(rows) == set(COLUMNS)
        assert np.all(rows["seed"] == 11)
    assert {r["role"] for r in a["dc"]} == {0}
    assert all(r["role"] in (-1, 1) for r in a["sc"])
    c = generate("dc", 2, seed=12, workers=1, out=False, progress=False)
    assert c["dc"] != a["dc"]


@pytest.mark.slow
def test_cli_generate_through_dask_scheduler_matches_local(tmp_path, monkeypatch, capsys):
    distributed = pytest.importorskip("distributed")
    import drake_ca.flyability.samples as fd

    monkeypatch.setattr(fd, "TAU_RANGE_S", (0.05, 0.4))
    local = generate("sc", 3, seed=4, workers=1, out=tmp_path / "local.csv", progress=False)
    with distributed.LocalCluster(processes=False, n_workers=2, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        rc = cli_main(["classifier", "generate", "--strategy", "sc", "--samples", "3", "--seed", "4",
                       "--dask-scheduler", cluster.scheduler_address, "--out",
                       str(tmp_path / "dask.csv"), "--no-progress"])
    assert rc == 0
    assert "sc: 3 samples" in capsys.readouterr().out
    assert (tmp_path / "dask.csv").read_bytes() == (tmp_path / "local.csv").read_bytes()
    assert len(local["sc"]) == 3


def test_sampling_ranges():
    rng = np.random.default_rng(0)
    dc, sc = draw_parameters("dc", 2000, rng), draw_parameters("sc", 2000, rng)
    for rows, hi in ((dc, 30.0), (sc, 5.0)):
        v = np.array([r["v1_m_s"] for r in rows])
        m = np.array([r["magnitude"] for r in rows])
        t = np.array([r["tau_s"] for r in rows])
        assert 5 <= v.min() and v.max() <= 25
        assert 0 <= m.min() and m.max() <= hi and m.max() > 0.95 * hi
        assert 0.05 <= t.min() < 0.06 and 9.0 < t.max() <= 9.9
    assert {r["role"] for r in sc} == {-1, 1}


def test_committed_data_matches_contract():
    for name in ("dc", "sc"):
        d = read_csv(DEFAULT_DATA_DIR / f"flyability_{name}.csv")
        assert d["index"].tolist() == list(range(1000))
        assert np.all(d["strategy"] == name)
        labels = (d["max_tracking_error_m"] > 0.355).astype(int)
        # divergence stops the run early; every such run is above the threshold too
        assert np.array_equal(labels, d["label"])
        assert 0.2 < d["label"].mean() < 0.8


@pytest.mark.parametrize(
    ("phi", "tau", "unflyable"),
    [(5.0, 3.0, 0), (30.0, 0.1, 1)],
)
def test_clear_cases_agree_between_simulation_and_classifier(phi, tau, unflyable):
    row = simulate_sample({"index": 0, "strategy": "dc", "v1_m_s": 16.67, "magnitude": phi,
                           "tau_s": tau, "role": 0}, seed=0)
    assert row["label"] == unflyable
    fm = clf.committed_classifier()
    assert bool(fm(1, 16.67, phi, tau, 0)) == (not unflyable)
    assert bool(fm("dc", 16.67, phi, tau, 0)) == (not unflyable)


def test_predictor_is_vectorised_and_matches_sklearn():
    fm = clf.committed_classifier()
    rng = np.random.default_rng(3)
    n = 5000
    v, t = rng.uniform(5, 25, n), np.exp(rng.uniform(np.log(0.05), np.log(9.9), n))
    for name, code, hi in (("dc", 1, 30.0), ("sc", 0, 5.0)):
        m = rng.uniform(0, hi, n)
        role = np.zeros(n) if name == "dc" else rng.choice([-1.0, 1.0], n)
        got = fm(np.full(n, code), v, m, t, role)
        assert got.dtype == bool and got.shape == (n,)
        assert np.array_equal(~got, fm.sklearn_unflyable(name, v, m, t, role))
        assert np.array_equal(got, fm.score(code, v, m, t, role) <= 0)
    # mixed strategies and broadcasting, 2-D shape
    s = np.array([[0, 1], [1, 0]])
    out = fm(s, 16.67, np.array([[1.0, 5.0], [30.0, 4.0]]), np.array([[3.0], [0.1]]),
             np.array([[1, 0], [0, -1]]))
    assert out.shape == (2, 2) and out.dtype == bool
    assert out[0, 1] and not out[1, 0]


def test_fast_decision_matches_sklearn_predict():
    d = read_csv(DEFAULT_DATA_DIR / "flyability_dc.csv")
    for name, kind, model in clf._candidates("dc", 0):
        if name not in ("svm_cubic", "svm_rbf", "logistic"):
            continue
        x = clf.features(kind, "dc", d["v1_m_s"], d["magnitude"], d["tau_s"], d["role"])
        model.fit(x, d["label"])
        fast = clf._fast_decision(model)
        assert fast is not None
        xq = x + np.random.default_rng(1).normal(0, 0.05, x.shape)
        np.testing.assert_allclose(fast(xq), model.decision_function(xq), rtol=1e-9, atol=1e-9)
        assert np.array_equal(fast(xq) > 0, model.predict(xq) == 1)


@pytest.mark.parametrize(("models", "data"), MODEL_SETS)
def test_committed_models_only_use_pinned_types(models, data):
    for name in ("dc", "sc"):
        path = models / f"flyability_{name}.skops"
        assert set(sio.get_untrusted_types(file=path)) <= set(clf.TRUSTED_TYPES)
        assert clf._schema_types(path) <= set(clf.ALLOWED_TYPES)
        meta = json.loads((models / f"flyability_{name}.json").read_text())
        assert meta["model_sha256"] == clf.sha256_file(path)
        assert meta["training_csv_sha256"] == clf.sha256_file(data / f"flyability_{name}.csv")
        assert set(meta["trusted_types"]) <= set(clf.TRUSTED_TYPES)


@pytest.mark.slow
def test_pinned_type_lists_are_exactly_what_the_candidates_need(tmp_path):
    """Derived, not restated: fit every candidate family of both strategies on a small sample,
    save it with skops and collect the types its file names. The allowed list must be exactly
    that union (nothing missing: a refit could not load; nothing extra: the list would admit
    types no model needs), and the trusted list exactly the types skops does not trust."""
    from drake_ca.flyability.features import features, single_thread
    from drake_ca.flyability.fit import _candidates

    rng = np.random.default_rng(0)
    n = 80
    named, untrusted = set(), set()
    for strategy in ("dc", "sc"):
        lo, hi = (2.0, 30.0) if strategy == "dc" else (0.5, 5.0)
        v1, mag, tau = rng.uniform(10, 20, n), rng.uniform(lo, hi, n), rng.uniform(0.3, 3.0, n)
        role = rng.choice([-1.0, 1.0], n) if strategy == "sc" else np.zeros(n)
        y = (mag / tau > np.median(mag / tau)).astype(int)
        for i, (_name, kind, model) in enumerate(_candidates(strategy, 0)):
            with single_thread():
                model.fit(features(kind, strategy, v1, mag, tau, role), y)
            path = tmp_path / f"{strategy}_{i}.skops"
            sio.dump(model, path)
            named |= clf._schema_types(path)
            untrusted |= set(sio.get_untrusted_types(file=path))
    assert named == set(clf.ALLOWED_TYPES), (sorted(named - set(clf.ALLOWED_TYPES)),
                                             sorted(set(clf.ALLOWED_TYPES) - named))
    assert untrusted == set(clf.TRUSTED_TYPES)
    assert len(set(clf.ALLOWED_TYPES)) == len(clf.ALLOWED_TYPES)


def test_load_rejects_unexpected_type(tmp_path):
    from sklearn.pipeline import Pipeline
    from sklearn.preprocessing import FunctionTransformer
    from sklearn.svm import SVC

    x = np.random.default_rng(0).normal(size=(40, 2))
    y = (x[:, 0] > 0).astype(int)
    model = Pipeline([("f", FunctionTransformer(np.sin)), ("svc", SVC())]).fit(x, y)
    path = tmp_path / "evil.skops"
    sio.dump(model, path)
    with pytest.raises(clf.ModelFileError, match="outside the allowed list"):
        clf.load_model_file(path)
    # with matching metadata (hash ok) it is still refused
    meta = {"model_sha256": clf.sha256_file(path), "versions": clf._versions()}
    with pytest.raises(clf.ModelFileError, match="FunctionTransformer"):
        clf.load_model_file(path, meta)


def test_load_rejects_tampered_file_and_version_mismatch(tmp_path):
    models = tmp_path / "models"
    shutil.copytree(MODELS, models)
    assert clf.FlyabilityModel.load(models)(1, 16.67, 5.0, 3.0, 0)
    # tamper: rewrite one member of the zip
    path = models / "flyability_sc.skops"
    with zipfile.ZipFile(path) as zf:
        members = {n: zf.read(n) for n in zf.namelist()}
    victim = max((n for n in members if n.endswith(".npy")), key=lambda n: len(members[n]))
    data = bytearray(members[victim])
    data[-1] ^= 0x01  # one bit of one fitted array
    members[victim] = bytes(data)
    with zipfile.ZipFile(path, "w") as zf:
        for n, b in members.items():
            zf.writestr(n, b)
    with pytest.raises(clf.ModelFileError, match="SHA-256"):
        clf.FlyabilityModel.load(models)
    shutil.copy(MODELS / "flyability_sc.skops", path)
    clf.FlyabilityModel.load(models)
    # scikit-learn version mismatch
    meta_path = models / "flyability_dc.json"
    meta = json.loads(meta_path.read_text())
    meta["versions"]["scikit-learn"] = "0.0.1"
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(clf.ModelFileError, match="scikit-learn 0.0.1"):
        clf.FlyabilityModel.load(models)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        clf.FlyabilityModel.load(models, allow_version_mismatch=True)
    assert any("scikit-learn 0.0.1" in str(w.message) for w in caught)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((1, -1.0, 10.0, 1.0, 0), r"v1_m_s \(speed\)=-1 is outside"),
        ((1, 16.0, 31.0, 1.0, 0), r"phi, deg\)=31 is outside the allowed range \[0, 30\]"),
        ((0, 16.0, 6.0, 1.0, 1), r"dV, m/s\)=6 is outside the allowed range \[0, 5\]"),
        ((1, 16.0, 10.0, 0.0, 0), r"tau_s=0 is outside the allowed range \(0, inf\)"),
        ((1, 16.0, 10.0, np.nan, 0), r"tau_s=nan is not finite"),
        ((2, 16.0, 10.0, 1.0, 0), r"strategy=2 is not allowed"),
        (("xx", 16.0, 10.0, 1.0, 0), r"strategy='xx' is not allowed"),
        ((0, 16.0, 1.0, 1.0, 0), r"role=0 is not allowed for SC"),
    ],
)
def test_bad_predictor_input(args, match):
    with pytest.raises(ValueError, match=match):
        clf.committed_classifier()(*args)


def test_bad_generation_input():
    with pytest.raises(ValueError, match=r"samples \(N\)=0 is outside the allowed range \[1, inf\)"):
        generate("dc", 0, seed=0, out=False, progress=False)
    with pytest.raises(ValueError, match="strategy='xc' is not allowed"):
        generate("xc", 3, seed=0, out=False, progress=False)


def test_cli_predict_and_errors(capsys):
    assert cli_main(["classifier", "predict", "--strategy", "dc", "--speed", "16.67",
                     "--magnitude", "30", "--tau", "0.2", "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)
    assert rec["label"] == 1 and rec["prediction"] == "unflyable" and rec["score"] > 0
    assert cli_main(["classifier", "predict", "--strategy", "sc", "--speed", "16.67", "--magnitude", "1",
                     "--tau", "3", "--role", "-1"]) == 0
    assert capsys.readouterr().out.startswith("flyable (label 0)")
    for argv, match in (
        (["predict", "--strategy", "dc", "--speed", "-3", "--magnitude", "5", "--tau", "1"], "v1_m_s"),
        (["predict", "--strategy", "dc", "--speed", "16", "--magnitude", "45", "--tau", "1"], "phi"),
        (["predict", "--strategy", "dc", "--speed", "16", "--magnitude", "5", "--tau", "0"], "tau_s"),
        (["predict", "--strategy", "zz", "--speed", "16", "--magnitude", "5", "--tau", "1"], "strategy"),
        (["generate", "--strategy", "dc", "--samples", "0", "--no-progress"], "samples"),
    ):
        assert cli_main(["classifier", *argv]) == 2
        err = capsys.readouterr().err
        assert match in err and err.count("\n") == 1


def test_add_classifier_subcommands_registers_handlers():
    import argparse

    parser = argparse.ArgumentParser()
    clf_cli.add_classifier_subcommands(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["classifier", "fit", "--seed", "3", "--json"])
    assert args.func is clf_cli._cmd_fit and args.seed == 3 and args.json
    args = parser.parse_args(["classifier", "generate", "--strategy", "sc", "--samples", "5",
                              "--dask-scheduler", "tcp://127.0.0.1:8786"])
    assert args.dask_scheduler == "tcp://127.0.0.1:8786" and args.samples == 5


@pytest.mark.slow
@pytest.mark.parametrize(("models", "data"), MODEL_SETS)
def test_fit_reproduces_committed_metrics(tmp_path, models, data):
    metrics = clf.fit(data, tmp_path, seed=0)
    committed = json.loads((models / "metrics.json").read_text())
    assert metrics == committed
    assert (tmp_path / "metrics.json").read_text() == (models / "metrics.json").read_text()
    for name in ("dc", "sc"):
        a = json.loads((tmp_path / f"flyability_{name}.json").read_text())
        b = json.loads((models / f"flyability_{name}.json").read_text())
        a.pop("model_sha256"), b.pop("model_sha256")  # zip timestamps differ
        assert a == b
        best = metrics["strategies"][name]["best_full_features"]["misclassification"]
        assert best <= 0.03
    # the refitted models predict exactly as the committed ones
    new, old = clf.FlyabilityModel.load(tmp_path), clf.FlyabilityModel.load(models)
    rng = np.random.default_rng(5)
    n = 20000
    v, t = rng.uniform(5, 25, n), np.exp(rng.uniform(np.log(0.05), np.log(9.9), n))
    for code, hi, role in ((1, 30.0, 0), (0, 5.0, 1), (0, 5.0, -1)):
        m = rng.uniform(0, hi, n)
        assert np.array_equal(new(code, v, m, t, role), old(code, v, m, t, role))


@pytest.mark.parametrize(("models", "doc"), [(MODELS, "agile.md"), (MODELS / "pd", "classifier.md")])
def test_docs_state_the_committed_metrics(models, doc):
    text = (Path(__file__).resolve().parents[2] / "docs" / doc).read_text()
    committed = json.loads((models / "metrics.json").read_text())
    for s in committed["strategies"].values():
        for r in s["candidates"]:
            assert f"{100 * r['misclassification']:.1f} %" in text
