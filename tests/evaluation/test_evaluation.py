"""drake-ca evaluate: documented keys, offline bound, Drake columns, bad input."""

import json
from pathlib import Path

import pytest

from drake_ca.cli.main import main
from drake_ca.evaluation.generalisation import DEFAULT_POLICY, ROW_KEYS, SUMMARY_KEYS, evaluate

POLICY = DEFAULT_POLICY if DEFAULT_POLICY.is_file() else None


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    if POLICY is None:
        pytest.skip("no committed model")
    out = tmp_path_factory.mktemp("report")
    payload = evaluate(policy=POLICY, angles=[10.0, 90.0, 180.0], fidelity="both", drake_angles=[10.0, 180.0],
                       out_dir=out, workers=2, grid_points=51, progress=False)
    return out, payload


@pytest.mark.slow
def test_keys_and_files(report):
    out, payload = report
    assert set(payload) >= {"summary", "targets", "rows", "files", "orca", "config"}
    assert set(payload["summary"]) >= set(SUMMARY_KEYS)
    assert all(set(r) == set(ROW_KEYS) for r in payload["rows"])
    assert json.loads((out / "evaluation.json").read_text())["summary"]["n_angles"] == 3
    header = (out / "evaluation.csv").read_text().splitlines()[0].split(",")
    assert header == list(ROW_KEYS)
    for name in ("min_separation.png", "r_star_vs_offline.png", "trajectories_10_180.png", "network.png",
                 "replay_10deg.html", "replay_180deg.html", "trajectory_10deg.csv"):
        assert (out / name).is_file(), name
    assert all(Path(f).is_file() for f in payload["files"])


@pytest.mark.slow
def test_offline_never_above_model(report):
    for r in report[1]["rows"]:
        assert r["offline_r_star_m"] <= r["model_r_star_m"] + 2e-3
        assert r["gap_m"] == pytest.approx(r["model_r_star_m"] - r["offline_r_star_m"])


@pytest.mark.slow
def test_drake_columns_only_where_asked(report):
    rows = {r["angle_deg"]: r for r in report[1]["rows"]}
    assert rows[90.0]["drake_min_sep_m"] is None
    for a in (10.0, 180.0):
        assert rows[a]["drake_min_sep_m"] > 0.0 and isinstance(rows[a]["drake_collided"], bool)
        assert rows[a]["drake_min_sep_095_m"] is not None
    assert report[1]["summary"]["drake_angles"] == 2


@pytest.mark.parametrize("spec", ["0:200", "a:b"])
def test_bad_angles_exit_2(capsys, spec):
    assert main(["evaluate", "--angles", spec, "--fidelity", "geometric"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "angle" in err[0]


def test_missing_policy_exit_2(capsys, tmp_path):
    assert main(["evaluate", "--policy", str(tmp_path / "nope.json"), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "does not exist" in err[0] and "nope.json" in err[0]


def test_bad_fidelity():
    with pytest.raises(ValueError, match="fidelity="):
        evaluate(policy=POLICY, fidelity="exact")
