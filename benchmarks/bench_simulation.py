"""Benchmark: realtime factor of a 20 s two-UAV encounter run by ``simulate()``.

Run: ``python benchmarks/bench_simulation.py [--before COMMIT] [--repeats N]``.

The encounter is 90 deg, r = 150 m, DC 30 deg (maneuver t1 = 1 s to t5 = 16.9 s), both
decision systems, logging and the tracking-error measurement exactly as ``simulate()`` does
them (``wall_time_s`` times ``AdvanceTo`` only). Each configuration runs in a fresh
subprocess, the "before" one on the package as it was at ``--before`` (default ``1ffb156``,
extracted with ``git archive``), the others on the working tree; the runs are interleaved
(before, after, before, after, ...) and the best of ``--repeats`` is printed (the machine is
shared; best-of is the least noisy; the CPU-time factor, simulated time over the process's
CPU time, is less sensitive to other jobs). Each line also gives the integrator steps and
derivative evaluations and the results (d_min, max tracking error), so a speed-up that
changes the answer is visible.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tarfile
import tempfile
from io import BytesIO
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_BEFORE = "1ffb156"
T_END_S = 20.0

WORKER = r"""
import json, sys, time
from pydrake.systems.analysis import Simulator
import drake_ca.sim.simulation as sim_module
from drake_ca.core.policy import DC, FixedManeuver

stats = {}
class CountingSimulator(Simulator):
    def AdvanceTo(self, t):
        t0, cpu = self.get_context().get_time(), time.process_time()
        out = super().AdvanceTo(t)
        cpu = time.process_time() - cpu
        it = self.get_integrator()
        stats.update(steps=it.get_num_steps_taken(), derivs=it.get_num_derivative_evaluations(),
                     cpu_rt=(t - t0) / cpu if cpu > 0 else 0.0)
        return out

sim_module.Simulator = CountingSimulator
kwargs = json.loads(sys.argv[1])
r = sim_module.simulate(angle_deg=90.0, range_m=150.0, policy=FixedManeuver(DC, 30.0),
                        t_end_s=float(sys.argv[2]), **kwargs)
print(json.dumps(dict(rt=r.realtime_factor, d_min=r.min_separation_m,
                      err=max(r.max_tracking_error_m.values()), **stats)))
"""


def snapshot(commit: str) -> Path:
    """The package at ``commit`` in a temporary directory (``git archive``)."""
    data = subprocess.run(["git", "-C", str(ROOT), "archive", commit, "drake_ca"],
                          check=True, capture_output=True).stdout
    out = Path(tempfile.mkdtemp(prefix=f"drake_ca_{commit}_"))
    with tarfile.open(fileobj=BytesIO(data)) as tar:
        tar.extractall(out, filter="data")
    return out


def run_once(package_root: Path, kwargs: dict) -> dict:
    """One encounter in a fresh interpreter importing ``drake_ca`` from ``package_root``."""
    env = dict(os.environ, PYTHONPATH=str(package_root))
    proc = subprocess.run([sys.executable, "-c", WORKER, json.dumps(kwargs), repr(T_END_S)], cwd=package_root,
                          env=env, check=True, capture_output=True, text=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None) -> None:
    """Print the before/after realtime factors."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", default=DEFAULT_BEFORE, help="git commit of the baseline")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    before = snapshot(args.before)
    configs = {
        f"before ({args.before}), accuracy 1e-3": (before, {"accuracy": 1e-3}),
        "after, default (flatness)": (ROOT, {}),
        "after, pd controller": (ROOT, {"controller": "pd"}),
        "after, accuracy 1e-3": (ROOT, {"accuracy": 1e-3}),
        "after, accuracy 1e-2": (ROOT, {"accuracy": 1e-2}),
    }
    results = {name: [] for name in configs}
    for _ in range(args.repeats):
        for name, (root, kwargs) in configs.items():
            results[name].append(run_once(root, kwargs))
    for name, runs in results.items():
        best = max(runs, key=lambda r: r["rt"])
        factors = ", ".join(f"{r['rt']:.0f}x" for r in runs)
        cpu = max(r["cpu_rt"] for r in runs)
        print(f"{name:34s}: {best['rt']:6.0f}x realtime (CPU time: {cpu:.0f}x; {best['steps']} steps, "
              f"{best['derivs']} derivative evaluations for {T_END_S:g} s; "
              f"d_min {best['d_min']:.5f} m, max tracking error {best['err']:.5f} m; "
              f"runs {factors})")


if __name__ == "__main__":
    main()
