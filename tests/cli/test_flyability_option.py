"""``--flyability``: every subcommand takes the same names, and refuses others in one line."""

from __future__ import annotations

import json

import pytest

import drake_ca as dc
from drake_ca.cli.main import main
from drake_ca.flyability.store import DEFAULT_MODELS_DIR

ALLOWED = ("default", "flat", "classifier", "model", "none", "models folder")
COMMANDS = {  # a subcommand whose flyability check runs before any work, with the needed options
    "range": ["range", "--angle", "180", "--strategy", "dc", "--magnitude", "30"],
    "offline": ["offline", "--angle", "90"],
    "evaluate": ["evaluate", "--angles", "90", "--fidelity", "geometric"],
    "train": ["train", "--population", "2", "--generations", "1"],
}


def _run(capsys, argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("command", sorted(COMMANDS))
@pytest.mark.parametrize("bad", ["bogus", "Default", "", "classifiers"])
def test_bad_names_exit_2_naming_the_allowed_values(capsys, tmp_path, command, bad):
    argv = [*COMMANDS[command], "--flyability", bad]
    if command in ("evaluate", "train"):
        argv += ["--out", tmp_path / "out"]
    code, out, err = _run(capsys, argv)
    assert code == 2 and out == "", err
    assert err.count("\n") == 1 and err.startswith(f"drake-ca {command}: error: --flyability="), err
    for name in ALLOWED:
        assert name in err, err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("sub", ["predict", "plot"])
@pytest.mark.parametrize("bad", ["flat", "default", "none"])
def test_classifier_models_option_refuses_names_without_classifiers(capsys, tmp_path, sub, bad):
    argv = ["classifier", sub, "--models", bad]
    argv += (["--strategy", "dc", "--speed", "16.67", "--magnitude", "30", "--tau", "1"] if sub == "predict"
             else ["--out", tmp_path / "b.png"])
    code, _, err = _run(capsys, argv)
    assert code == 2 and err.count("\n") == 1 and f"--models='{bad}' names no classifiers" in err, err


def _range_r_star(capsys, flyability):
    code, out, err = _run(capsys, [*COMMANDS["range"], "--json", "--flyability", flyability])
    assert code == 0, err
    return json.loads(out)["r_star_m"]


def _api_r_star(flyability):
    res = dc.detection_ranges(dc.FixedManeuver(dc.DC, 30.0), [180.0], flyability=dc.load_flyability(flyability))
    return float(res.r_star_m[0, 0])


def test_range_takes_the_shared_names(capsys):
    """The rotor predicate vetoes phi = 30 deg at short range, so the veto shows in r*."""
    none = _range_r_star(capsys, "none")
    assert none == _api_r_star("none")
    assert _range_r_star(capsys, "flat") == _range_r_star(capsys, "default") > none + 1.0


@pytest.mark.slow  # loads the classifiers (about 9 s)
def test_range_flyability_model_is_the_committed_classifier(capsys):
    """The README's ``drake-ca range ... --flyability model`` vetoes with the classifiers."""
    expected = _api_r_star(str(DEFAULT_MODELS_DIR))
    assert _range_r_star(capsys, "model") == _range_r_star(capsys, "classifier") == expected
    assert expected != _api_r_star("none")
