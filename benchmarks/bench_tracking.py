"""Benchmark: realtime factor of one UAV tracking a 20 s reference, and DC tracking errors.

Run: ``python benchmarks/bench_tracking.py [--skip-speed]``.

Part 1 prints the realtime factor of a straight 20 s flight and of a 20 s run containing one
DC maneuver, for each controller. Part 2 is a table of min-snap DC maneuvers of decreasing
tau: planned peak acceleration, the flatness predicate (closed-form rotor thrusts inside
[0, u_max], without and with the yaw moment that holds the Euler yaw), and the max tracking
error of ``pd`` and ``flatness`` side by side with their ratio ("(div)": the run stopped at
divergence, e.g. a tilt beyond 90 deg, and the error shown is the one up to there; no ratio).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from drake_ca.core.airframe import yaw_reference_for_heading
from drake_ca.core.config import VehicleConfig
from drake_ca.core.flat_inverse import flat_rotor_thrusts, thrusts_within_limits
from drake_ca.sim.tracking import dc_test_maneuver, simulate_tracking, straight_trajectory

CONTROLLERS = ("pd", "flatness")
CASES = ((30.0, 3.0), (30.0, 2.0), (30.0, 1.75), (30.0, 1.6), (30.0, 1.5), (30.0, 1.3),
         (30.0, 1.2), (30.0, 1.0), (30.0, 0.7), (5.0, 1.0), (5.0, 0.45), (20.0, 0.7))
"""(phi_deg, tau_s) of the DC maneuvers: DC 30 deg with decreasing tau, and the issue's cases."""
PHI_DEG = 30.0
MANEUVER_SPAN_S = 20.0


def planned(trajectory, vehicle: VehicleConfig):
    """Peak planned acceleration [m/s^2] and the predicate (no yaw moment, with yaw moment)."""
    times = np.linspace(trajectory.start_time(), trajectory.end_time(), 400)
    derivs = [np.c_[np.array([trajectory.EvalDerivative(t, k)[:, 0] for t in times]),
                    np.zeros(len(times))] for k in (2, 3, 4)]
    peak = float(np.max(np.linalg.norm(derivs[0], axis=1)))
    yaw = yaw_reference_for_heading(0.0)
    ok = [thrusts_within_limits(flat_rotor_thrusts(*derivs, yaw_rad=yaw, vehicle=vehicle,
                                                   include_yaw_moment=yaw_moment), vehicle=vehicle)
          for yaw_moment in (False, True)]
    return peak, ok


def speed(vehicle: VehicleConfig) -> None:
    """Realtime factors of 20 s runs, each controller."""
    v = vehicle.cruise_speed_m_s
    tau = (MANEUVER_SPAN_S - 1.0 - 0.1) / 3.0
    for controller in CONTROLLERS:
        s = simulate_tracking(straight_trajectory(speed_m_s=v, duration_s=19.0),
                              controller=controller)
        m = simulate_tracking(dc_test_maneuver(phi_deg=PHI_DEG, tau_s=tau, speed_m_s=v),
                              controller=controller)
        print(f"{controller:8s} straight 20 s: error {s.max_error_m:.2e} m, "
              f"{s.realtime_factor:.0f}x realtime | DC {PHI_DEG:g} deg tau {tau:.2f} s (20 s): "
              f"error {m.max_error_m:.2e} m, {m.realtime_factor:.0f}x realtime")


def table(vehicle: VehicleConfig) -> None:
    """Tracking error pd vs flatness against the planned peak acceleration."""
    print("| DC phi | tau s | planned peak g | feasible (no yaw M / with) | pd error m | "
          "flatness error m | pd / flatness | flatness saturated % | flatness tilt deg |")
    print("|---|---|---|---|---|---|---|---|---|")
    for phi, tau in CASES:
        trajectory = dc_test_maneuver(phi_deg=phi, tau_s=tau, speed_m_s=vehicle.cruise_speed_m_s)
        peak, ok = planned(trajectory, vehicle)
        r = {c: simulate_tracking(trajectory, vehicle=vehicle, controller=c) for c in CONTROLLERS}
        pd, fl = r["pd"], r["flatness"]
        ratio = (pd.max_error_m / fl.max_error_m if fl.max_error_m > 0 else math.inf)
        ratio_text = "-" if (pd.diverged or fl.diverged) else f"{ratio:.3g}"
        print(f"| {phi:g} | {tau:g} | {peak / vehicle.gravity_m_s2:.2f} | "
              f"{'yes' if ok[0] else 'no'} / {'yes' if ok[1] else 'no'} | "
              f"{pd.max_error_m:.3g}{' (div)' if pd.diverged else ''} | "
              f"{fl.max_error_m:.3g}{' (div)' if fl.diverged else ''} | {ratio_text} | "
              f"{100 * fl.saturated_time_fraction:.0f} | {fl.max_tilt_deg:.0f} |", flush=True)


def main(argv=None) -> None:
    """Print the speed lines and the pd vs flatness table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-speed", action="store_true", help="only the error table")
    args = parser.parse_args(argv)
    vehicle = VehicleConfig()
    if not args.skip_speed:
        speed(vehicle)
    table(vehicle)


if __name__ == "__main__":
    main()
