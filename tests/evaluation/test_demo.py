"""drake-ca demo end to end in a temporary folder (committed network, else a small one)."""

import ipaddress
import json
import subprocess
import sys
import time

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


@pytest.mark.slow
def test_demo_end_to_end(tmp_path, capsys, policy):
    args = ["demo", "--out", str(tmp_path), "--json"] + ([] if policy is None else ["--policy", policy])
    assert main(args) == 0
    payload = json.loads(capsys.readouterr().out)
    assert [e["angle_deg"] for e in payload["encounters"]] == [10.0, 180.0]
    for e in payload["encounters"]:
        assert set(e) >= {"strategy", "magnitude", "r_star_m", "geometric_d_min_m", "drake_min_sep_m", "collided"}
    for name in ("replay_10deg.html", "replay_180deg.html", "trajectories.png", "fixed_maneuvers.png", "demo.json"):
        assert (tmp_path / name).is_file(), name
    # The demo's speed is a benchmark figure (benchmarks/bench_evaluation.py), not asserted here.
    assert payload["wall_time_s"] > 0.0


def test_demo_missing_policy(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "--policy", str(tmp_path / "none.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "does not exist" in err[0]


def listening_addresses(pid: int) -> set[str]:
    """Local addresses on which the process (and its children) listen for TCP connections."""
    import psutil

    found = set()
    try:
        procs = [psutil.Process(pid), *psutil.Process(pid).children(recursive=True)]
    except psutil.NoSuchProcess:
        return found
    for proc in procs:
        try:
            for conn in proc.net_connections(kind="inet"):
                if conn.status == psutil.CONN_LISTEN:
                    found.add(conn.laddr.ip)
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            pass
    return found


@pytest.mark.slow
def test_demo_is_quiet_and_serves_nothing_to_the_network(tmp_path, policy):
    """stdout is the table and where the files went; stderr is empty; no socket on a
    non-loopback address while it runs (replays are static HTML)."""
    cmd = [sys.executable, "-m", "drake_ca.cli", "demo", "--out", str(tmp_path)]
    cmd += [] if policy is None else ["--policy", policy]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen = set()
    while proc.poll() is None:
        seen |= listening_addresses(proc.pid)
        time.sleep(0.02)
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    assert err == ""
    assert "INFO" not in out and "Warning" not in out and "http://" not in out
    assert out.splitlines()[0].startswith("Model ") and out.splitlines()[-1].startswith("wrote ")
    assert seen, "the replay's Meshcat server was not observed (the probe would miss a leak)"
    assert all(ipaddress.ip_address(a).is_loopback for a in seen), seen
