"""drake-ca demo end to end in a temporary folder (committed network, else a small one)."""

import json

import pytest

from drake_ca.cli.main import main
from drake_ca.evaluation.generalisation import DEFAULT_POLICY


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    if DEFAULT_POLICY.is_file():
        return None  # the committed one
    from drake_ca.learning.training import train

    out = tmp_path_factory.mktemp("net")
    train(out_dir=out, population=8, generations=1, progress=False)
    return str(out / "best.json")


def test_demo_end_to_end(tmp_path, capsys, policy):
    args = ["demo", "--out", str(tmp_path), "--json"] + ([] if policy is None else ["--policy", policy])
    assert main(args) == 0
    payload = json.loads(capsys.readouterr().out)
    assert [e["angle_deg"] for e in payload["encounters"]] == [10.0, 180.0]
    for e in payload["encounters"]:
        assert set(e) >= {"strategy", "magnitude", "r_star_m", "geometric_d_min_m", "drake_min_sep_m", "collided"}
    for name in ("replay_10deg.html", "replay_180deg.html", "trajectories.png", "fixed_maneuvers.png", "demo.json"):
        assert (tmp_path / name).is_file(), name
    assert payload["wall_time_s"] < 60.0


def test_demo_missing_policy(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "--policy", str(tmp_path / "none.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "does not exist" in err[0]
