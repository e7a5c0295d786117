"""Drake-flown vs geometric minimum separation (the table in docs/simulation.md).

Run: ``python benchmarks/compare_geometric.py`` (prints a Markdown table).
"""

from __future__ import annotations

from drake_ca.core.config import EncounterConfig
from drake_ca.core.encounter import standard_encounter
from drake_ca.core.maneuvers import decision_context, plan_encounter
from drake_ca.core.policy import DC, SC, FixedManeuver
from drake_ca.core.separation import minimum_separation
from drake_ca.sim.simulation import simulate

CASES = [(angle, s, m, r) for angle in (10.0, 45.0, 90.0, 135.0, 180.0)
         for s, m, r in ((DC, 30.0, 60.0), (SC, 5.0, 60.0))]


def geometric_d_min(angle_deg, range_m, strategy, magnitude, config) -> float:
    enc = standard_encounter(angle_deg, range_m, speed_m_s=config.speed_m_s)
    ctx = decision_context(enc, detection_range_m=range_m, config=config)
    return float(minimum_separation(plan_encounter(ctx, strategy, magnitude)))


def main() -> None:
    config = EncounterConfig()
    print("| angle | strategy | r (m) | geometric d_min (m) | Drake d_min (m) | diff (m) "
          "| max tracking error a / b (m) | collided |")
    print("|---|---|---|---|---|---|---|---|")
    for angle, s, m, r in CASES:
        geo = geometric_d_min(angle, r, s, m, config)
        res = simulate(angle_deg=angle, range_m=r, policy=FixedManeuver(s, m))
        e = res.max_tracking_error_m
        print(f"| {angle:g} | {'DC' if s == DC else 'SC'} {m:g} | {r:g} | {geo:.3f} | "
              f"{res.min_separation_m:.3f} | {res.min_separation_m - geo:+.4f} | "
              f"{e['a']:.3f} / {e['b']:.3f} | {res.collided} |")


if __name__ == "__main__":
    main()
