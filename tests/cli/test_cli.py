"""The drake-ca CLI: JSON contract and one-line errors with status 2."""

import json
import subprocess
import sys

import pytest

from drake_ca.cli.main import main
from drake_ca.cli.util import parse_angles


def run_cli(*args):
    proc = subprocess.run([sys.executable, "-m", "drake_ca.cli", *args], capture_output=True, text=True, timeout=300)
    return proc.returncode, proc.stdout, proc.stderr


def test_range_json_single(capsys):
    assert main(["range", "--angle", "180", "--strategy", "dc", "--magnitude", "30", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= {"angle_deg", "strategy", "magnitude", "r_star_m", "iterations", "d_min_m", "peak_accel_m_s2"}
    assert 1.42 < out["r_star_m"] < 200.0
    assert out["d_min_m"] >= 1.42


def test_range_json_table(capsys):
    assert main(["range", "--angles", "5:180:5", "--strategy", "sc", "--magnitude", "5", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    assert [r["angle_deg"] for r in rows] == [float(a) for a in range(5, 181, 5)]
    assert rows[-1]["r_star_m"] == 400.0  # SC cannot resolve a head-on encounter


@pytest.mark.parametrize(
    "args,needle",
    [
        (["range", "--angle", "0", "--strategy", "dc", "--magnitude", "3"], "angle_deg=0"),
        (["range", "--angle", "90", "--strategy", "dc", "--magnitude", "31"], "[0, 30]"),
        (["range", "--angle", "90", "--strategy", "sc", "--magnitude", "-1"], "[0, 5]"),
        (["range", "--angle", "nan", "--strategy", "sc", "--magnitude", "1"], "not"),
        (["range", "--angle", "90", "--strategy", "xx", "--magnitude", "1"], "strategy"),
        (["range", "--angles", "0:200", "--strategy", "dc", "--magnitude", "1"], "angle_deg"),
        (["range", "--angles", "a:b", "--strategy", "dc", "--magnitude", "1"], "a:b"),
        (["range", "--angle", "abc", "--strategy", "dc", "--magnitude", "1"], "abc"),
        (["simulate", "--angle", "ninety", "--range", "10"], "ninety"),
        (["nosuchcommand"], "nosuchcommand"),
    ],
)
@pytest.mark.slow
def test_bad_input_one_line_status_2(args, needle):
    code, out, err = run_cli(*args)
    assert code == 2
    assert out == ""
    assert len(err.strip().splitlines()) == 1 and needle in err
    assert "Traceback" not in err


def test_parse_angles():
    assert list(parse_angles("1:5")) == [1, 2, 3, 4, 5]
    assert list(parse_angles("10,20")) == [10, 20]
    with pytest.raises(ValueError, match="not a valid spec"):
        parse_angles("5:1")
