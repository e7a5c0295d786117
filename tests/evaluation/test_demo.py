"""drake-ca demo end to end in a temporary folder (committed network, else a small one), its
two figures (what the model flies; its ranges beside the limit and ORCA) and the committed
numbers the range figure copies."""

import ipaddress
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from drake_ca.cli.main import main
from drake_ca.core.paths import REPO_ROOT, TRAINING_DIR
from drake_ca.evaluation import demo, demo_ranges
from drake_ca.evaluation.demo_ranges import COMPARISON_ANGLES_DEG, ORCA_M, PHYSICAL_LIMIT_M
from drake_ca.evaluation.figures import plot_trajectories, read_trajectory
from drake_ca.evaluation.generalisation import DEFAULT_POLICY


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    if DEFAULT_POLICY.is_file():
        return None  # the committed one
    from drake_ca.learning.training import train

    out = tmp_path_factory.mktemp("net")
    train(out_dir=out, population=8, generations=1, progress=False)
    return str(out / "best.json")


def _capture_figures(monkeypatch) -> dict:
    """Record what each figure the demo saves draws: file name -> per axis its labels, limits
    and lines (label, x, y)."""
    drawn = {}

    def capture(real):
        def save(fig, path, **kwargs):
            drawn[Path(path).name] = [
                {"xlabel": ax.get_xlabel(), "ylabel": ax.get_ylabel(), "ylim": ax.get_ylim(),
                 "lines": [(line.get_label(), np.asarray(line.get_xdata(), dtype=float),
                            np.asarray(line.get_ydata(), dtype=float)) for line in ax.get_lines()],
                 "legend": ax.get_legend() is not None}
                for ax in fig.axes]
            return real(fig, path, **kwargs)
        return save

    monkeypatch.setattr(demo, "savefig_atomic", capture(demo.savefig_atomic))
    monkeypatch.setattr(demo_ranges, "savefig_atomic", capture(demo_ranges.savefig_atomic))
    return drawn


@pytest.mark.slow
def test_demo_end_to_end(tmp_path, capsys, policy, monkeypatch):
    drawn = _capture_figures(monkeypatch)
    args = ["demo", "--out", str(tmp_path), "--json"] + ([] if policy is None else ["--policy", policy])
    assert main(args) == 0
    payload = json.loads(capsys.readouterr().out)
    assert [e["angle_deg"] for e in payload["encounters"]] == [10.0, 180.0]
    for e in payload["encounters"]:
        assert set(e) >= {"strategy", "magnitude", "r_star_m", "geometric_d_min_m", "drake_min_sep_m", "collided"}
    for name in ("replay_10deg.html", "replay_180deg.html", "trajectories.png", "ranges.png", "demo.json"):
        assert (tmp_path / name).is_file(), name
    assert [r["angle_deg"] for r in payload["ranges"]] == list(COMPARISON_ANGLES_DEG)
    assert [r["limit_m"] for r in payload["ranges"]] == [PHYSICAL_LIMIT_M[a] for a in COMPARISON_ANGLES_DEG]
    # The demo's speed is a benchmark figure (benchmarks/bench_evaluation.py), not asserted here.
    assert payload["wall_time_s"] > 0.0

    (ranges,) = drawn["ranges.png"]
    assert (ranges["xlabel"], ranges["ylabel"]) == ("approach angle (deg)", "detection range (m)")
    lines = {label: (x, y) for label, x, y in ranges["lines"]}
    r_star = next(v for k, v in lines.items() if k.startswith("model r*"))
    assert r_star[1][r_star[0] == 180.0][0] == pytest.approx(payload["ranges"][-1]["r_star_m"])
    limit = next(v for k, v in lines.items() if k.startswith("physical limit"))
    assert limit[1].tolist() == [PHYSICAL_LIMIT_M[a] for a in COMPARISON_ANGLES_DEG]
    assert sum(k.startswith("ORCA") for k in lines) == 2 and ranges["legend"]
    if policy is None:  # the committed model: the vertical family, with R_req
        readme = (REPO_ROOT / "README.md").read_text()
        printed = re.search(r"```text\n(.*?)```", readme, re.S).group(1).splitlines()
        assert printed == demo.format_encounters(payload["encounters"])  # the README shows what it prints
        table = {line.split("|")[1].strip(): line.split("|")[2:-1] for line in readme.splitlines()
                 if line.startswith("| ") and line.count("|") == 9}
        for row, key, digits in (("r* (model)", "r_star_m", 3), ("R_req (advertised)", "r_req_m", 2),
                                 ("physical limit", "limit_m", 3), ("r* / limit", "r_star_over_limit", 2),
                                 ("R_req / limit", "r_req_over_limit", 2),
                                 ("R_req, any peer, observed", "r_req_any_peer_observed_m", 2),
                                 ("R_req, any peer, observed / limit", "r_req_any_peer_observed_over_limit", 2),
                                 ("R_req, any peer, broadcast ID", "r_req_any_peer_broadcast_id_m", 2),
                                 ("R_req, any peer, broadcast ID / limit",
                                  "r_req_any_peer_broadcast_id_over_limit", 2)):
            assert [float(c) for c in table[row]] == [round(r[key], digits) for r in payload["ranges"]], row
        tr = read_trajectory(tmp_path / "trajectory_180deg.csv")
        assert tr["za"].max() == pytest.approx(18.0, abs=0.005) and tr["zb"].min() == pytest.approx(8.56, abs=0.005)
        _assert_is_a_side_view(drawn["trajectories.png"])
        r_req = next(v for k, v in lines.items() if k.startswith("model R_req"))
        # R_req >= r* from 2 deg on; at 1 deg the file's R_req (1.717 m) is below r* (1.744 m):
        # 88 of its 200 draws are excluded there (docs/safety.md, "R_req").
        assert np.all((r_req[1] >= r_star[1])[r_star[0] >= 2.0])
        assert payload["ranges"][-1]["r_req_m"] == pytest.approx(13.67, abs=0.005)
        # the any-peer tables: a straight peer costs range (the lower role climbs alone), and the
        # broadcast identity's two levels cost less than the observed three
        for r in payload["ranges"]:
            assert r["r_req_m"] < r["r_req_any_peer_broadcast_id_m"] < r["r_req_any_peer_observed_m"]
        assert sum(k.startswith("model R_req, any peer") for k in lines) == 2


def _assert_is_a_side_view(axes):
    """Each panel plots altitude (m) against along-track distance (m), spanning metres: the
    climber's 8 m band, not a top view of two straight lines (whose y axis spans 1e-14 m)."""
    assert len(axes) == 2
    for ax in axes:
        assert ax["ylabel"] == "altitude z (m)" and "along-track distance" in ax["xlabel"] and ax["legend"]
        assert 5.0 < ax["ylim"][1] - ax["ylim"][0] < 30.0
        flown = [y for label, _, y in ax["lines"] if "flown" in label]
        assert len(flown) == 2
        assert 15.0 < max(y.max() for y in flown) < 19.0 and 7.0 < min(y.min() for y in flown) < 10.0


def _straight_vertical_flight(n=400):
    """A head-on vc-like log: straight horizontal lines (y of 1e-15 m noise), A climbs 8 m."""
    t = np.linspace(0.0, 6.0, n)
    x = -25.0 + 16.67 * t
    bump = 8.0 * np.exp(-((t - 2.5) ** 2))
    noise = 1e-15 * np.sin(t)
    return {"t": t, "a": np.stack([x, noise], axis=1), "b": np.stack([-x, -noise], axis=1),
            "va": np.tile([16.67, 0.0], (n, 1)), "vb": np.tile([-16.67, 0.0], (n, 1)),
            "za": 10.0 + bump, "zb": 10.0 - bump / 6}


def test_vertical_trajectory_figure_is_altitude_in_metres():
    import matplotlib.pyplot as plt

    tr = _straight_vertical_flight()
    for vertical in (True, None):  # said, or found from the altitude
        (ax,) = plot_trajectories({180.0: tr}, vertical=vertical)
        assert ax.get_ylabel() == "altitude z (m)"
        lo, hi = ax.get_ylim()
        assert 8.0 < hi - lo < 12.0
        plt.close(ax.figure)


def test_top_view_of_straight_lines_is_not_scaled_to_noise():
    import matplotlib.pyplot as plt

    (ax,) = plot_trajectories({180.0: _straight_vertical_flight()}, vertical=False)
    assert ax.get_ylabel() == "y (m)"
    lo, hi = ax.get_ylim()
    assert hi - lo >= 2.0
    plt.close(ax.figure)


def test_the_limit_copied_into_the_demo_is_the_committed_limit():
    """5-150 deg: training/report/limit.json; 90 and 180 deg: docs/limit.md's solves with the
    four start families, which are lower than limit.json's two-family rows."""
    rows = {r["angle_deg"]: r["r_limit_m"] for r in json.loads((TRAINING_DIR / "report" / "limit.json").read_text())["rows"]}
    text = (REPO_ROOT / "docs" / "limit.md").read_text()
    for a in COMPARISON_ANGLES_DEG:
        if a in (90.0, 180.0):
            four = float(re.search(rf"^\| {a:g} \| none \| \*\*([0-9.]+)\*\*", text, re.M).group(1))
            assert PHYSICAL_LIMIT_M[a] == four < rows[a]
        else:
            assert PHYSICAL_LIMIT_M[a] == round(rows[a], 3)


@pytest.mark.parametrize("controller,report", [("flatness", "report-lateral"), ("pd", "report-pd")])
def test_the_orca_ranges_copied_into_the_demo_are_the_committed_reports(controller, report):
    orca = json.loads((TRAINING_DIR / report / "evaluation.json").read_text())["orca"]
    assert {o["angle_deg"]: round(o["required_range_m"], 3) for o in orca} == ORCA_M[controller]
    assert {o["controller"] for o in orca} == {controller}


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
