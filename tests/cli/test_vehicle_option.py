"""``--vehicle NAME|FILE.toml`` on range, simulate and limit (issue 25, items 1 and 5)."""

from __future__ import annotations

import json

import pytest

from drake_ca.cli.main import main
from drake_ca.core.vehicles import PRESETS

COMMANDS = {
    "range": ["range", "--angle", "180", "--strategy", "dc", "--magnitude", "20"],
    "simulate": ["simulate", "--angle", "180", "--range", "1", "--strategy", "dc", "--magnitude", "20"],
    "limit": ["limit", "--angle", "180"],
}


def _run(capsys, argv):
    status = main(argv)
    out, err = capsys.readouterr()
    return status, out, err


@pytest.mark.parametrize("command", sorted(COMMANDS))
@pytest.mark.parametrize(("vehicle", "needle"), [
    ("nope", "vehicle='nope' is not allowed; use one of " + ", ".join(PRESETS)),
    ("missing.toml", "is not a file; a TOML file with a [vehicle] table is required"),
])
def test_bad_vehicle_is_one_line_exit_2(capsys, command, vehicle, needle):
    status, out, err = _run(capsys, [*COMMANDS[command], "--vehicle", vehicle])
    assert status == 2 and out == ""
    assert err.count("\n") == 1 and needle in err


@pytest.mark.parametrize(("text", "needle"), [
    ("thrust_to_weight = 1.0", "cannot hover"),
    ("diameter_m = 0", "diameter_m=0 is outside the allowed range (0, inf)"),
])
def test_bad_vehicle_file_is_one_line_exit_2(capsys, tmp_path, text, needle):
    path = tmp_path / "v.toml"
    path.write_text(f"[vehicle]\n{text}\n")
    status, out, err = _run(capsys, [*COMMANDS["range"], "--vehicle", str(path)])
    assert status == 2 and err.count("\n") == 1 and needle in err


def test_range_flies_the_vehicle(capsys):
    rows = {}
    for name in ("paper", "crazyflie"):
        status, out, _ = _run(capsys, [*COMMANDS["range"], "--vehicle", name, "--json"])
        assert status == 0
        rows[name] = json.loads(out)
    status, out, _ = _run(capsys, [*COMMANDS["range"], "--json"])
    assert json.loads(out) == rows["paper"]  # the default is the paper's vehicle
    assert rows["crazyflie"]["d_min_m"] == pytest.approx(2 * 0.0792 + 0.1, abs=1e-3)  # its d_col + margin
    assert rows["crazyflie"]["r_star_m"] < rows["paper"]["r_star_m"] / 5  # 0.5 m/s, not 16.67 m/s
    # the SC speed change stays inside the Crazyflie's speeds (cruise 0.5, max 1.0 m/s)
    status, _, err = _run(capsys, ["range", "--angle", "180", "--strategy", "sc", "--magnitude", "1",
                                   "--vehicle", "crazyflie"])
    assert status == 2 and "magnitude (dV, m/s)=1 is outside the allowed range [0, 0.5]" in err


def test_simulate_flies_the_vehicle_at_its_cruise_speed(capsys, tmp_path):
    log = tmp_path / "log.csv"
    argv = ["simulate", "--angle", "180", "--range", "1", "--family", "vc", "--vertical-profile", "step",
            "--magnitude", "0.5", "--vehicle", "crazyflie", "--json", "--log", str(log)]
    status, out, _ = _run(capsys, argv)
    assert status == 0
    summary = json.loads(out)
    assert not summary["collided"] and summary["min_separation_m"] > 0.5
    first = log.read_text().splitlines()[1].split(",")
    assert abs(float(first[4])) == pytest.approx(0.5, abs=1e-9)  # a_vx at t = 0


def test_classifiers_are_refused_for_another_vehicle(capsys):
    status, _, err = _run(capsys, [*COMMANDS["range"], "--vehicle", "x500", "--flyability", "classifier"])
    assert status == 2 and "fitted on the paper's vehicle" in err


def test_limit_solves_for_the_vehicle(capsys, monkeypatch):
    import drake_ca.cli.limit as cli_limit
    seen = []

    def fake(angles, *, config=None, max_tilt_deg=None):
        seen.append(config)
        return []

    monkeypatch.setattr(cli_limit, "physical_limits", fake)
    for name in ("paper", "crazyflie"):
        assert _run(capsys, ["limit", "--angles", "90,180", "--vehicle", name, "--json"])[0] == 0
    assert seen[0] is None  # the paper's: the limit's own default configuration
    assert seen[1].vehicle == PRESETS["crazyflie"].vehicle_config()
    assert seen[1].vehicle.motor_time_constant_s == 0.072  # the collocation gets the rotor states


def test_offline_searches_the_vehicles_maneuvers(capsys):
    status, out, _ = _run(capsys, ["offline", "--angle", "90", "--points", "21", "--vehicle", "crazyflie", "--json"])
    assert status == 0
    res = json.loads(out)
    assert res["r_star_m"] < 1.0  # the paper's is 16.9 m
    assert res["strategy"] != "sc" or res["magnitude"] <= 0.5  # dV up to its speed headroom


def test_required_range_flies_the_vehicle_or_refuses_what_it_cannot_fly(capsys):
    base = ["required-range", "--angles", "180", "--draws", "5", "--no-progress"]
    status, _, err = _run(capsys, [*base, "--vehicle", "crazyflie"])
    assert status == 2 and err.count("\n") == 1 and "climbs at most (thrust_to_weight - 1) = 0.966 g" in err
    status, _, err = _run(capsys, [*base, "--vehicle", "racing", "--write"])
    assert status == 2 and "drop --write" in err
    ranges = {}
    for name in ("paper", "racing"):
        status, out, _ = _run(capsys, [*base, "--vehicle", name, "--json"])
        assert status == 0
        ranges[name] = json.loads(out)["r_req_nominal_m"][0]
    assert ranges["racing"] < ranges["paper"]  # 10 m/s and d_col 0.23 m against 16.67 m/s and 1.42 m
