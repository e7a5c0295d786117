"""``drake-ca simulate --family vc``: the vertical strategy from the command line."""

from __future__ import annotations

import json

import pytest

from drake_ca.cli.main import main
from drake_ca.core.paths import MODELS_DIR

BASE = ["simulate", "--angle", "180", "--range", "25.7"]


def _json(capsys, *args) -> dict:
    assert main([*BASE, *args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_simulate_family_vc_reports_the_band_and_the_excursion(capsys):
    s = _json(capsys, "--family", "vc", "--magnitude", "0.81")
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


def test_simulate_family_vc_with_a_network_reads_output_0_in_metres(capsys):
    s = _json(capsys, "--family", "vc", "--policy", str(MODELS_DIR / "agent_best.json"))
    mags = [d["magnitude"] for d in s["decisions"].values()]
    assert mags[0] == mags[1] and 0.0 <= mags[0] <= 5.0
    assert max(s["max_altitude_excursion_m"].values()) <= 5.0 + max(s["max_tracking_error_m"].values())


def test_lateral_runs_keep_their_summary(capsys):
    plain = _json(capsys, "--strategy", "dc", "--magnitude", "30")
    family = _json(capsys, "--family", "sc/dc", "--strategy", "dc", "--magnitude", "30")
    assert "altitude_band_m" not in plain and "max_altitude_excursion_m" not in plain
    plain.pop("wall_time_s"), family.pop("wall_time_s")
    assert plain == family


@pytest.mark.parametrize(("args", "message"), [
    (["--family", "vc", "--magnitude", "7"], "magnitude (vertical, m)=7 is outside the allowed range [0, 5]"),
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
