"""Benchmark: realtime factor of a 20 s two-UAV encounter run by ``simulate()``.

Run: ``python benchmarks/bench_simulation.py [--before COMMIT] [--repeats N] [--quick] [--lag TAU]``.

The encounter is 90 deg, r = 150 m, DC 30 deg (maneuver t1 = 1 s to t5 = 16.9 s), both
decision systems, logging and the tracking-error measurement exactly as ``simulate()`` does
them (``wall_time_s`` times ``AdvanceTo`` only). Each configuration runs in a fresh
subprocess, the "before" one on the package as it was at ``--before`` (default ``58ab02c``,
extracted with ``git archive``), the others on the working tree; the runs are interleaved
(before, after, before, after, ...) and the best of ``--repeats`` is printed (the machine is
shared; best-of is the least noisy; the CPU-time factor, simulated time over the process's
CPU time, is less sensitive to other jobs). Each line also gives the integrator steps and
derivative evaluations and the results (d_min, max tracking error), so a speed-up that
changes the answer is visible.

Isolation: under an editable install, setuptools' finder (``__editable___drake_ca_*_finder``,
on ``sys.meta_path``) resolves any immediate submodule of ``drake_ca`` that the snapshot lacks
from the checkout, so a snapshot could silently run half on the working tree. Each worker
therefore drops that finder and its path hook, puts its package root first on ``sys.path``,
and checks that every ``drake_ca`` module it loaded lives under that root. A baseline that
cannot run this way (a commit before the layered package, 8534ea6, has no
``drake_ca.sim.simulation``) is refused in one line with exit status 2.

``--quick`` (for tests): one repeat of the baseline and the default configuration, 2 s of
flight instead of 20 s.

Rotor lag: a full run also flies the paper's vehicle with rotors that lag by ``--lag`` seconds
(default 0.05, the PX4 SIH and Crazyflie Brushless value; ``VehicleConfig.motor_time_constant_s``)
and prints the lag / no-lag realtime ratio of that one run (issue 25's target: at least 0.5).
``--lag-only`` flies just those two, interleaved, with no baseline.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
from io import BytesIO
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_BEFORE = "58ab02c"
"""The last commit before this round's refactoring; any commit from 8534ea6 (the layered
package) on can run the worker."""
DEFAULT_LAG_S = 0.05
"""Rotor time constant of the lag variant (s)."""
T_END_S = 20.0
QUICK_T_END_S = 2.0
ISOLATION_EXIT = 3
"""Worker exit status when the package cannot be imported from its root alone."""

WORKER = r"""
import importlib, json, os, sys, time
root = os.path.realpath(sys.argv[3])
# Hide the editable install: its meta-path finder would serve any drake_ca submodule the
# package root lacks from the checkout. Any other sys.path entry holding a drake_ca goes too.
sys.meta_path[:] = [f for f in sys.meta_path
                    if not getattr(f, "__module__", "").startswith("__editable__")]
sys.path[:] = [root] + [p for p in sys.path if "__editable__" not in p
                        and not os.path.isdir(os.path.join(p or ".", "drake_ca"))]
sys.path_importer_cache.clear()
importlib.invalidate_caches()
try:
    from pydrake.systems.analysis import Simulator
    import drake_ca.sim.simulation as sim_module
    from drake_ca.core.policy import DC, FixedManeuver
except ImportError as exc:
    print(f"cannot import the benchmark's modules from {root}: {exc}", file=sys.stderr)
    sys.exit(3)
for name, mod in list(sys.modules.items()):
    if name == "drake_ca" or name.startswith("drake_ca."):
        files = [getattr(mod, "__file__", None)] + list(getattr(mod, "__path__", []) or [])
        outside = [f for f in files if f and not os.path.realpath(f).startswith(root + os.sep)]
        if outside:
            print(f"{name} was imported from {outside[0]}, outside {root}", file=sys.stderr)
            sys.exit(3)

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

# simulate() builds its Simulator where it flies (sim/flight.py since the one fly function;
# sim/simulation.py before): count there
for module_name in ("drake_ca.sim.flight", "drake_ca.sim.simulation"):
    module = sys.modules.get(module_name)
    if module is not None and hasattr(module, "Simulator"):
        module.Simulator = CountingSimulator
kwargs = json.loads(sys.argv[1])
if "motor_time_constant_s" in kwargs:  # the paper's vehicle with lagging rotors
    from drake_ca.core.config import VehicleConfig
    kwargs["vehicle"] = VehicleConfig(motor_time_constant_s=kwargs.pop("motor_time_constant_s"))
r = sim_module.simulate(angle_deg=90.0, range_m=150.0, policy=FixedManeuver(DC, 30.0),
                        t_end_s=float(sys.argv[2]), **kwargs)
print(json.dumps(dict(rt=r.realtime_factor, d_min=r.min_separation_m,
                      err=max(r.max_tracking_error_m.values()), **stats)))
"""


def snapshot(commit: str) -> Path:
    """The package at ``commit`` in a temporary directory (``git archive``).

    Raises:
        BaselineError: ``commit`` is not a commit of this clone.
    """
    proc = subprocess.run(["git", "-C", str(ROOT), "archive", commit, "drake_ca"], capture_output=True)
    if proc.returncode != 0:
        raise BaselineError(f"{commit} is not a commit of this clone (a shallow clone? git fetch --unshallow)")
    data = proc.stdout
    out = Path(tempfile.mkdtemp(prefix=f"drake_ca_{commit}_"))
    with tarfile.open(fileobj=BytesIO(data)) as tar:
        tar.extractall(out, filter="data")
    return out


class BaselineError(RuntimeError):
    """The package at a commit cannot run the worker on its own."""


def run_once(package_root: Path, kwargs: dict, t_end_s: float = T_END_S) -> dict:
    """One encounter in a fresh interpreter importing ``drake_ca`` from ``package_root`` only.

    Raises:
        BaselineError: the worker cannot import its modules from ``package_root`` alone.
    """
    env = dict(os.environ, PYTHONPATH=str(package_root))
    proc = subprocess.run([sys.executable, "-c", WORKER, json.dumps(kwargs), repr(t_end_s), str(package_root)],
                          cwd=package_root, env=env, capture_output=True, text=True)
    if proc.returncode == ISOLATION_EXIT:
        raise BaselineError(proc.stderr.strip().splitlines()[-1])
    if proc.returncode != 0:
        raise subprocess.CalledProcessError(proc.returncode, "bench_simulation worker", proc.stdout, proc.stderr)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    """Print the before/after realtime factors; return the exit status (2: baseline refused)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", default=DEFAULT_BEFORE, help=f"git commit of the baseline (default {DEFAULT_BEFORE})")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="one repeat, baseline and default only, 2 s flights")
    parser.add_argument("--lag", type=float, default=DEFAULT_LAG_S,
                        help=f"rotor time constant (s) of the lag variant, in (0, 1] (default {DEFAULT_LAG_S:g})")
    parser.add_argument("--lag-only", action="store_true", help="fly only the default and its lag variant")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error(f"--repeats={args.repeats}: must be at least 1")
    if not 0.0 < args.lag <= 1.0:
        parser.error(f"--lag={args.lag}: must be in (0, 1] s")
    t_end = QUICK_T_END_S if args.quick else T_END_S
    lag_name = f"after, rotor lag tau = {args.lag:g} s"
    if args.lag_only:
        before = None
        configs = {"after, default (flatness)": (ROOT, {}), lag_name: (ROOT, {"motor_time_constant_s": args.lag})}
    else:
        try:
            before = snapshot(args.before)
        except BaselineError as exc:
            print(f"bench_simulation: --before {args.before} refused: {exc}", file=sys.stderr)
            return 2
        configs = {
            f"before ({args.before}), accuracy 1e-3": (before, {"accuracy": 1e-3}),
            "after, default (flatness)": (ROOT, {}),
            "after, pd controller": (ROOT, {"controller": "pd"}),
            "after, accuracy 1e-3": (ROOT, {"accuracy": 1e-3}),
            "after, accuracy 1e-2": (ROOT, {"accuracy": 1e-2}),
            lag_name: (ROOT, {"motor_time_constant_s": args.lag}),
        }
    if args.quick:
        configs = dict(list(configs.items())[:2])
    results = {name: [] for name in configs}
    try:
        for _ in range(1 if args.quick else args.repeats):
            for name, (root, kwargs) in configs.items():
                try:
                    results[name].append(run_once(root, kwargs, t_end))
                except BaselineError as exc:
                    if root != before:
                        raise  # the working tree itself does not import cleanly: a bug, not a refusal
                    print(f"bench_simulation: --before {args.before} refused: {exc}", file=sys.stderr)
                    return 2
    finally:
        if before is not None:
            shutil.rmtree(before, ignore_errors=True)
    for name, runs in results.items():
        best = max(runs, key=lambda r: r["rt"])
        factors = ", ".join(f"{r['rt']:.0f}x" for r in runs)
        cpu = max(r["cpu_rt"] for r in runs)
        print(f"{name:34s}: {best['rt']:6.0f}x realtime (CPU time: {cpu:.0f}x; {best['steps']} steps, "
              f"{best['derivs']} derivative evaluations for {t_end:g} s; "
              f"d_min {best['d_min']:.5f} m, max tracking error {best['err']:.5f} m; "
              f"runs {factors})")
    if lag_name in results:
        def best_of(name):
            return max(results[name], key=lambda r: r["rt"])
        lag, plain = best_of(lag_name), best_of("after, default (flatness)")
        print(f"rotor lag / no lag: {lag['rt'] / plain['rt']:.2f} of the realtime factor, "
              f"{lag['cpu_rt'] / plain['cpu_rt']:.2f} of the CPU-time factor (target >= 0.5)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
