"""Benchmark: realtime factor of one UAV tracking a 20 s reference, and DC tracking errors.

Run: ``python benchmarks/bench_tracking.py`` (prints one line per case).
"""

from __future__ import annotations

from drake_ca.core.config import VehicleConfig
from drake_ca.sim.tracking import dc_test_maneuver, simulate_tracking, straight_trajectory

TAUS_S = (3.0, 2.0, 1.75, 1.6, 1.5, 1.0, 0.5, 0.1)
PHI_DEG = 30.0
MANEUVER_SPAN_S = 20.0


def main() -> None:
    """Print tracking error, saturation and realtime factor per case."""
    speed = VehicleConfig().cruise_speed_m_s
    straight = simulate_tracking(straight_trajectory(speed_m_s=speed, duration_s=19.0))
    print(f"straight 20 s: error {straight.max_error_m:.2e} m, "
          f"realtime factor {straight.realtime_factor:.0f}x")
    # A 20 s run containing one maneuver: tau = (20 - 1 - 0.1) / 3 with 1 s settle.
    tau = (MANEUVER_SPAN_S - 1.0 - 0.1) / 3.0
    long = simulate_tracking(dc_test_maneuver(phi_deg=PHI_DEG, tau_s=tau, speed_m_s=speed))
    print(f"DC {PHI_DEG:g} deg tau {tau:.2f} s (20 s run): error {long.max_error_m:.4f} m, "
          f"realtime factor {long.realtime_factor:.0f}x, {long.num_samples} samples")
    for tau in TAUS_S:
        r = simulate_tracking(dc_test_maneuver(phi_deg=PHI_DEG, tau_s=tau, speed_m_s=speed))
        print(f"DC {PHI_DEG:g} deg tau {tau:5.2f} s: error {r.max_error_m:8.4f} m "
              f"(unflyable {r.diverged or r.max_error_m > 0.355}), peak rotor "
              f"{r.peak_rotor_fraction:.2f} u_max, saturated {100 * r.saturated_time_fraction:.1f}%"
              f" of time, tilt {r.max_tilt_deg:.0f} deg, {r.realtime_factor:.0f}x realtime")


if __name__ == "__main__":
    main()
