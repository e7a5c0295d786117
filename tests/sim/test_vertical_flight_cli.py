"""``drake-ca simulate --family vc``: the vertical strategy from the command line."""

from __future__ import annotations

import json

import pytest

from drake_ca.cli.main import main
from drake_ca.core.network_io import load_network, save_network
from drake_ca.core.paths import MODELS_DIR
from tests.legacy_vc import legacy_vc

BASE = ["simulate", "--angle", "180", "--range", "25.7"]


def _json(capsys, *args) -> dict:
    assert main([*BASE, *args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_simulate_family_vc_reports_the_band_and_the_excursion(capsys):
    s = _json(capsys, "--family", "vc", "--vertical-profile", "bump", "--magnitude", "0.81")
    assert s["altitude_band_m"] == 5.0  # the CLI's default band (the config's 10 m reaches the ground)
    assert not s["collided"] and s["min_separation_m"] >= 1.42
    assert [d["strategy"] for d in s["decisions"].values()] == ["vc", "vc"]
    assert sorted(d["role"] for d in s["decisions"].values()) == [-1, 1]
    for key in ("a", "b"):
        ex = s["max_altitude_excursion_m"][key]
        assert abs(ex - 0.81) <= s["max_tracking_error_m"][key] + 1e-6 and ex <= 5.0


def test_simulate_family_vc_step_profile_and_band(capsys):
    s = _json(capsys, "--family", "vc", "--vertical-profile", "step", "--magnitude", "5", "--altitude-band", "4")
    assert s["altitude_band_m"] == 4.0 and not s["collided"]
    assert max(s["max_altitude_excursion_m"].values()) <= 4.0 + max(s["max_tracking_error_m"].values())
    assert max(s["max_altitude_excursion_m"].values()) > 3.9  # the step climbs to the band head-on
    assert all(len(d["breaks_s"]) == 6 for d in s["decisions"].values())  # 5 segments


@pytest.fixture(scope="module")
def vc_model(tmp_path_factory):
    """The previous (lateral) network saved as a vc step model (8 m band): the file records its family."""
    genome, _ = load_network(MODELS_DIR / "lateral" / "agent_best.json")
    path = tmp_path_factory.mktemp("vc_model") / "vc.json"
    save_network(path, genome, encounter=legacy_vc(vertical_profile="step", altitude_band_m=8.0))
    return path


def test_simulate_takes_the_model_files_family_and_settings(capsys, vc_model):
    s = _json(capsys, "--policy", str(vc_model))  # no --family: the model's (vc, step, 8 m)
    assert s["altitude_band_m"] == 8.0
    assert [d["strategy"] for d in s["decisions"].values()] == ["vc", "vc"]
    assert all(len(d["breaks_s"]) == 6 for d in s["decisions"].values())  # the step profile
    mags = [d["magnitude"] for d in s["decisions"].values()]
    assert mags[0] == mags[1] and 0.0 <= mags[0] <= 5.0
    assert max(s["max_altitude_excursion_m"].values()) <= 8.0 + max(s["max_tracking_error_m"].values())
    assert _json(capsys, "--family", "vc", "--policy", str(vc_model)) | {"wall_time_s": 0} == s | {"wall_time_s": 0}


def test_a_model_files_family_must_match_family(capsys, vc_model):
    for args, message in (
        (["--family", "sc/dc", "--policy", str(vc_model)], "--family sc/dc does not match the model file's "
                                                             "maneuver_family 'vc'"),
        (["--family", "vc", "--policy", str(MODELS_DIR / "lateral" / "agent_best.json")],
         "does not match the model file's maneuver_family 'sc/dc'"),
        (["--policy", str(vc_model), "--altitude-band", "3"], "--altitude-band is not used with --policy"),
    ):
        assert main([*BASE, *args]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1


def test_lateral_runs_keep_their_summary(capsys):
    plain = _json(capsys, "--strategy", "dc", "--magnitude", "30")
    family = _json(capsys, "--family", "sc/dc", "--strategy", "dc", "--magnitude", "30")
    assert "altitude_band_m" not in plain and "max_altitude_excursion_m" not in plain
    plain.pop("wall_time_s"), family.pop("wall_time_s")
    assert plain == family


@pytest.mark.parametrize(("args", "message"), [
    (["--family", "vc", "--vertical-profile", "bump", "--magnitude", "7"],
     "magnitude (vertical, m)=7 is outside the allowed range [0, 5]"),
    (["--family", "vc", "--magnitude", "7"], "magnitude (vertical push, g)=7 is outside the allowed range [0, 5]"),
    (["--family", "vc", "--magnitude", "1", "--altitude-band", "10"],
     "altitude_band_m=10 is outside the allowed range (0, 10)"),
    (["--family", "vc", "--magnitude", "1", "--altitude-band", "0"],
     "altitude_band_m=0 is outside the allowed range (0, inf)"),
    (["--family", "vc", "--vertical-profile", "step", "--magnitude", "6"],
     "magnitude (vertical push, g)=6 is outside the allowed range [0, 5]"),
    (["--family", "vc", "--magnitude", "1", "--push-fraction", "2"], "push_fraction=2 is outside the allowed range (0, 1]"),
    (["--family", "vc", "--strategy", "sc", "--magnitude", "1"], "--strategy is not used with --family vc"),
    (["--family", "vc"], "a policy is required"),
    (["--family", "vc", "--magnitude", "nan"], "magnitude=nan is not finite"),
    (["--strategy", "sc", "--magnitude", "1", "--altitude-band", "3"], "--altitude-band is only used with --family vc"),
    (["--strategy", "sc", "--magnitude", "1", "--vertical-profile", "step"],
     "--vertical-profile is only used with --family vc"),
    (["--family", "sc+dc", "--strategy", "sc", "--magnitude", "1"], "--family sc+dc takes --policy FILE"),
])
def test_bad_vertical_options_give_one_line_errors(capsys, args, message):
    assert main([*BASE, *args]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and message in captured.err and len(captured.err.strip().splitlines()) == 1


def test_unknown_family_is_refused(capsys):
    with pytest.raises(SystemExit) as exc:
        main([*BASE, "--family", "vertical", "--magnitude", "1"])
    assert exc.value.code == 2 and "--family" in capsys.readouterr().err


def test_simulate_refuses_a_model_of_another_family_for_an_explicit_config(vc_model):
    from drake_ca.core.config import EncounterConfig
    from drake_ca.sim.simulation import simulate

    with pytest.raises(ValueError, match=r"is a maneuver_family='vc' model; the encounter's maneuver_family is 'sc/dc'"):
        simulate(angle_deg=90.0, range_m=20.0, policy=str(vc_model), encounter_config=EncounterConfig())
