"""``drake-ca vehicles [--json]``: the presets as one JSON object, or a table; bad arguments are
one line and exit status 2 (docs/cli.md, docs/vehicles.md)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from drake_ca.cli.main import main
from drake_ca.core.vehicles import PRESETS

ROOT = Path(__file__).resolve().parents[2]
KEYS = {"name", "mass_kg", "thrust_to_weight", "motor_time_constant_s", "diameter_m",
        "collision_distance_m", "cruise_speed_m_s", "max_speed_m_s", "max_tilt_deg", "source"}


def test_json_is_one_object_with_every_preset(capsys):
    assert main(["vehicles", "--json"]) == 0
    out, err = capsys.readouterr()
    assert err == "" and out.count("\n") == 1
    doc = json.loads(out)
    assert list(doc) == ["vehicles"]
    assert [v["name"] for v in doc["vehicles"]] == list(PRESETS)
    for entry in doc["vehicles"]:
        assert KEYS <= set(entry), KEYS - set(entry)
        p = PRESETS[entry["name"]]
        for key in KEYS:
            assert entry[key] == getattr(p, key), key
        assert entry["collision_distance_m"] == 2.0 * entry["diameter_m"]
        assert set(entry["published"]) | set(entry["chosen"]) >= KEYS - {"name", "source"}


def test_json_from_a_real_process():
    proc = subprocess.run([sys.executable, "-m", "drake_ca.cli.main", "vehicles", "--json"], cwd=ROOT,
                          capture_output=True, text=True, timeout=120, env={"PYTHONPATH": str(ROOT)})
    assert proc.returncode == 0, proc.stderr
    assert len(proc.stdout.splitlines()) == 1
    assert len(json.loads(proc.stdout)["vehicles"]) == len(PRESETS)


def test_table_has_a_row_per_preset_and_marks_chosen_values(capsys):
    assert main(["vehicles"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[:3] == ["name", "mass_kg", "T/W"] and lines[0].endswith("source")
    rows = lines[1:-1]
    assert [r.split()[0] for r in rows] == list(PRESETS)
    for row, p in zip(rows, PRESETS.values(), strict=True):
        assert row.endswith(p.source)
        assert ("*" in row) == bool({"mass_kg", "thrust_to_weight", "motor_time_constant_s", "diameter_m",
                                     "collision_distance_m", "cruise_speed_m_s", "max_speed_m_s",
                                     "max_tilt_deg"} & set(p.chosen))
    assert lines[-1].startswith("* chosen, not published")


@pytest.mark.parametrize("argv", [["vehicles", "--bogus"], ["vehicles", "paper"], ["vehicles", "--json=1"]])
def test_bad_arguments_are_one_line_and_exit_2(capsys, argv):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and err.startswith("drake-ca") and "error:" in err
