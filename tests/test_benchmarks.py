"""benchmarks/bench_simulation.py: the baseline runs on its snapshot alone, or is refused.

Under the editable install, setuptools' finder serves any ``drake_ca`` submodule a snapshot
lacks from the checkout; the benchmark's workers hide it and check where every module came
from, so a baseline from before the layered package (1ffb156 has no ``drake_ca.sim``) is
refused with exit status 2 instead of running half on the working tree.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BENCH = ROOT / "benchmarks" / "bench_simulation.py"


def _bench(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(BENCH), *args], capture_output=True, text=True,
                          timeout=600)


def _has_commit(commit: str) -> bool:
    return subprocess.run(["git", "-C", str(ROOT), "cat-file", "-e", f"{commit}^{{commit}}"],
                          capture_output=True).returncode == 0


def test_unknown_baseline_is_refused_in_one_line():
    proc = _bench("--before", "0000000", "--quick")
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "--before 0000000 refused" in proc.stderr
    assert proc.stdout == ""


@pytest.mark.slow
def test_baseline_before_the_layered_package_is_refused_in_one_line():
    if not _has_commit("1ffb156"):
        pytest.skip("1ffb156 is not in this clone (shallow)")
    proc = _bench("--before", "1ffb156", "--quick")
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1
    assert "--before 1ffb156 refused" in proc.stderr and "drake_ca.sim" in proc.stderr


def _default_before() -> str:
    spec = importlib.util.spec_from_file_location("bench_simulation", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # stdlib only: nothing is run at import
    return module.DEFAULT_BEFORE


@pytest.mark.slow
def test_default_baseline_runs_on_its_snapshot():
    before = _default_before()
    if not _has_commit(before):
        pytest.skip(f"{before} is not in this clone (shallow)")
    proc = _bench("--quick")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert len(lines) == 2
    assert lines[0].startswith(f"before ({before})") and lines[1].startswith("after, default")
    assert all("x realtime" in line for line in lines)


TRAFFIC = ROOT / "benchmarks" / "bench_traffic.py"


@pytest.mark.slow  # about 2 s
def test_bench_traffic_prints_the_circle_table_beside_the_two_uav_encounter():
    proc = subprocess.run([sys.executable, str(TRAFFIC), "--uavs", "2,3", "--no-orca"], capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    rows = [line for line in proc.stdout.splitlines() if line.startswith("| ")]
    assert rows[1].startswith("| two-UAV encounter (simulate) | 2 | 13.671 | 0 |")
    assert rows[2].startswith("| circle model | 2 | 13.671 | 0 |") and rows[3].startswith("| circle levels | 2 | 13.671 | 0 |")
    # three UAVs: deciding once two share a role and meet; the levels separate them at the model's
    # range and at the design's
    assert rows[5].startswith("| circle model | 3 | 13.671 | 1 |")
    assert rows[6].startswith("| circle levels | 3 | 13.671 | 0 |") and rows[7].startswith("| circle levels | 3 | 12.536 | 0 |")


def test_kinematic_orca_keeps_a_head_on_pair_at_the_combined_radius():
    from drake_ca.core.traffic import circle

    spec = importlib.util.spec_from_file_location("bench_traffic", TRAFFIC)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    d = module.kinematic_orca(circle(2, 60.0, speed_m_s=16.67, collision_distance_m=1.42), 13.67)
    assert d == pytest.approx(1.1 * 1.42, abs=2e-3)


FAMILIES = ROOT / "benchmarks" / "vehicle_families.py"


def test_vehicle_families_refuses_an_unknown_preset_in_one_line():
    proc = subprocess.run([sys.executable, str(FAMILIES), "--vehicle", "nope"], capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "'nope'" in proc.stderr and "crazyflie" in proc.stderr
    assert proc.stdout == ""


def test_vehicle_families_caps_the_vertical_push_at_what_the_vehicle_can_climb():
    spec = importlib.util.spec_from_file_location("vehicle_families", FAMILIES)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # nothing is run at import
    paper, crazyflie = module.vehicle_configs("paper"), module.vehicle_configs("crazyflie")
    assert paper["vc"].max_push_g == 5.0  # the committed model's push
    assert crazyflie["vc"].max_push_g == pytest.approx(0.1302 * 4 / (0.027 * 9.81) - 1.0, rel=1e-3)
    assert crazyflie["sc/dc"].max_speed_change_m_s == pytest.approx(0.5)  # 1.0 - 0.5 m/s headroom
    assert crazyflie["sc+dc"].maneuver_family == "sc+dc" and crazyflie["vc"].vertical_profile == "step"
    assert {c.vehicle for c in crazyflie.values()} == {crazyflie["sc/dc"].vehicle}
