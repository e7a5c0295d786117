"""Benchmark: realtime factor of a 20 s two-UAV encounter (decision systems + 20 Hz loggers).

Run: ``python benchmarks/bench_simulation.py``. Runs, interleaved in one process, the
"before" configuration (the controller, trajectory source and decision check as first
written, loaded from git commit ``605367c``/numpy law, Drake ``value``/``EvalDerivative``,
per-step plan update, 100 Hz decision check) and the current one, on the same encounter
(90 deg, r = 150 m, DC 30 deg: maneuver t1 = 1 s to t5 = 16.9 s), and prints the best of
``REPEATS`` realtime factors of each (the machine is shared; best-of is the least noisy).
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from pydrake.systems.analysis import Simulator

import drake_ca.systems.uav as uav_module
from drake_ca.policy import DC, FixedManeuver
from drake_ca.systems.encounter_diagram import MakeEncounterDiagram

BEFORE_COMMIT = "605367c"
T_END_S = 20.0
REPEATS = 3
ROOT = Path(__file__).resolve().parents[1]


def _legacy_module(name: str):
    src = subprocess.run(["git", "-C", str(ROOT), "show", f"{BEFORE_COMMIT}:drake_ca/systems/{name}.py"],
                         check=True, capture_output=True, text=True).stdout
    path = Path(tempfile.mkdtemp()) / f"legacy_{name}.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location(f"legacy_{name}", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def run(*, legacy: bool, accuracy: float = 1e-3) -> tuple[float, int]:
    """Realtime factor and step count of one 20 s encounter."""
    saved = uav_module.PdController, uav_module.PlanTrajectorySource
    if legacy:
        uav_module.PdController = LEGACY["controller"].PdController
        uav_module.PlanTrajectorySource = LEGACY["trajectory"].PlanTrajectorySource
    try:
        diagram, h = MakeEncounterDiagram(angle_deg=90.0, range_m=150.0,
                                          policy=FixedManeuver(DC, 30.0),
                                          decision_trigger="periodic" if legacy else "auto")
    finally:
        uav_module.PdController, uav_module.PlanTrajectorySource = saved
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    h.SetInitialState(context)
    simulator.get_mutable_integrator().set_target_accuracy(accuracy)
    context.SetAccuracy(accuracy)
    steps = [0]
    simulator.set_monitor(lambda c: steps.__setitem__(0, steps[0] + 1))
    start = time.perf_counter()
    simulator.AdvanceTo(T_END_S)
    return T_END_S / (time.perf_counter() - start), steps[0]


def main() -> None:
    """Print the before/after realtime factors."""
    results = {"before": [], "after": [], "after, accuracy 1e-2": []}
    for _ in range(REPEATS):
        results["before"].append(run(legacy=True))
        results["after"].append(run(legacy=False))
        results["after, accuracy 1e-2"].append(run(legacy=False, accuracy=1e-2))
    for name, runs in results.items():
        best = max(runs)
        print(f"{name:22s}: {best[0]:6.0f}x realtime ({best[1]} steps for {T_END_S:g} s; "
              f"runs {', '.join(f'{r[0]:.0f}x' for r in runs)})")


LEGACY = {}
if __name__ == "__main__":
    LEGACY["controller"] = _legacy_module("controller")
    sys.modules["drake_ca.systems.controller_legacy"] = LEGACY["controller"]
    LEGACY["trajectory"] = _legacy_module("trajectory")
    main()
