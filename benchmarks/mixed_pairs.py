"""Different UAVs in one encounter: every pairing of the presets, flown in Drake at the pair's R_req.

Run: ``python benchmarks/mixed_pairs.py [--angles 30 90 180] [--rule RULE] [--world-heading DEG]
[--range-scale K] [--boundary] [--draws N [--seed S] [--monitor] [--peer straight] [--plan-for-peer]] [--json]``
(about 0.3 s per flight; 21 pairings x 3 angles, both role assignments of a pairing of two
presets, 108 flights, under a minute). Each UAV is its preset flying its own committed model
at its own cruise speed, on the flatness controller, with perfect sensing
(:func:`drake_ca.evaluation.mixed_pairs.fly_mixed`); the detection range is ``--rule``'s
(:data:`drake_ca.evaluation.mixed_pairs.RANGE_RULES`: ``pair`` the larger of both R_req tables at
the pair's closing speed, ``any`` every preset's, ``own`` each UAV its own table, and the two on
each preset's any-peer table, ``pair_any_peer`` and ``any_any_peer``). ``--peer straight``: UAV b
flies straight (docs/vehicles.md, "A straight peer").

UAV b (course = the approach angle) climbs under the course rule; a pairing of two presets is
flown both ways round, so each preset is once the climber. Per pairing and angle the table prints
the two ranges, the pair's d_col (the sum of both diameters), the smaller closest pass of the two
flights, who climbed in it and when the pass was (from t3, the straight-line closest approach,
when both reach the crossing), the vertical split at t3 that the two plans give in closed form
beside the one Drake flew, and whether it collided.

``--range-scale K`` flies both UAVs at K times the larger of the rule's ranges; ``--boundary``
adds, per pairing and angle, the smallest such K found collision-free (both ways round) by a
7-step bisection in [0.25, 1] (0.26: it holds at the bisection's floor). ``--world-heading 45``
keeps every course away from the course rule's 0/360 wrap (A's course is 0 at heading 0).

The closed form (:func:`planned_split_m`), from each UAV's decision record and its own model's
settings: UAV i decides at t1_i, pushes from t2_i = t1_i + t_r (0.1 s) at a_i (the climber its
magnitude x g, the descender min(magnitude, descent_push_g) x g) for the push fraction
f_i = min(1, sqrt(2 band / ((1 + kappa) a_c,i tau_i^2))) of tau_i = t3 - t2_i (t3 the straight-line
closest approach), then brakes at a_i / kappa; its offset at t3 is a_i tau_i^2 p_i with
p_i = f^2 / 2 + f b - b^2 / (2 kappa), b = min(1 - f, kappa f). A lagging rotor costs the plan
nothing to first order: the controller leads the feedforward by tau (docs/simulation.md).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

from drake_ca.core.errors import InputError, check_range
from drake_ca.evaluation.mixed_pairs import (
    PEERS,
    RANGE_RULES,
    detection_ranges_m,
    fly_mixed,
    pair_model,
    pair_required_range_m,
    pairings,
)
from drake_ca.systems.world import DEFAULT_LEAD_TIME_S

NEAREST = 10
"""``--draws`` reports this many flights with the smallest closest pass / d_col (``nearest``)."""


def planned_split_m(flight, t3_s: float) -> float:
    """|z_a - z_b| at ``t3_s`` of the two UAVs' step plans in closed form (module docstring)."""
    z = {}
    for key, name in (("a", flight.a), ("b", flight.b)):
        record, cfg = flight.flight.decisions[key], pair_model(name).config
        g, kappa = cfg.vehicle.gravity_m_s2, cfg.brake_ratio
        a_c = record.magnitude * g
        a_i = a_c if record.role > 0 else min(record.magnitude, cfg.descent_push_g) * g
        tau = t3_s - (record.time_s + cfg.reaction_time_s)
        f = min(1.0, math.sqrt(2.0 * cfg.altitude_band_m / ((1.0 + kappa) * a_c * tau * tau)))
        b = min(1.0 - f, kappa * f)
        z[key] = record.role * a_i * tau * tau * (0.5 * f * f + f * b - b * b / (2.0 * kappa))
    return abs(z["a"] - z["b"])


def measure(a: str, b: str, angle: float, rule: str, heading: float, scale: float = 1.0) -> dict:
    """One flight of ``a`` (UAV a) against ``b`` and what the table prints of it (``scale``: at
    that fraction of the rule's range, one range for both)."""
    r = None if scale == 1.0 else scale * max(detection_ranges_m(angle, a, b, rule).values())
    m = fly_mixed(a, b, angle, r, rule=rule, world_heading_deg=heading)
    t3 = DEFAULT_LEAD_TIME_S + m.range_m / m.closing_speed_m_s  # both reach the crossing then
    d = m.flight.decisions
    climber = next((name for key, name in (("a", a), ("b", b)) if d[key] is not None and d[key].role > 0), "-")
    return {"a": a, "b": b, "angle_deg": angle, "ranges_m": m.ranges_m, "closing_speed_m_s": m.closing_speed_m_s,
            "min_separation_m": m.min_separation_m, "collision_distance_m": m.collision_distance_m,
            "collided": m.collided, "climber": climber, "roles": {k: d[k].role for k in d},
            "t3_s": t3, "t_closest_s": m.flight.t_closest_s,
            "split_planned_m": planned_split_m(m, t3), "split_flown_m": m.vertical_separation_m(t3),
            "max_tracking_error_m": m.flight.max_tracking_error_m}


def boundary_scale(a: str, b: str, angle: float, rule: str, heading: float, steps: int = 7) -> float:
    """The smallest fraction of the rule's range (both UAVs at it) found collision-free by bisection
    in [0.25, 1], both ways round (1: R_req itself collides or only just holds)."""
    lo, hi = 0.25, 1.0  # lo collides (assumed), hi holds (checked by the table)
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        if any(measure(x, y, angle, rule, heading, mid)["collided"] for x, y in {(a, b), (b, a)}):
            lo = mid
        else:
            hi = mid
    return hi


def monte_carlo(draws: int, seed: int, rule: str, as_json: bool, monitor: bool = False, first: int = 0,
                peer: str = "cooperative", plan_for_peer: bool = False) -> int:
    """``draws`` flights, each of an ordered pairing of the presets (uniform: each preset once UAV a,
    once b), an approach angle uniform over (0, 180] deg and a world heading uniform over [0, 360)
    deg, on a collision course (miss 0) with perfect sensing, at ``rule``'s ranges; the collisions
    with a 95 % Clopper-Pearson interval, and the flights that collided. ``monitor``: each UAV runs
    the protocol campaign's nominal monitor (:data:`drake_ca.evaluation.campaign.traffic.HEDGE_MONITOR`:
    0.3 m margin, held until 1 m clear, the early trigger at 0.5 m/s). ``first``: fly draws
    ``first`` .. ``first + draws - 1`` of the seed's sequence (the earlier ones drawn, not flown)."""
    import numpy as np

    from drake_ca.evaluation.campaign.stats import clopper_pearson
    from drake_ca.evaluation.campaign.traffic import HEDGE_MONITOR
    from drake_ca.evaluation.mixed_pairs import PAIR_PRESETS

    rng = np.random.default_rng(seed)
    names = list(PAIR_PRESETS)
    start, hits, closest, nearest = time.perf_counter(), [], math.inf, []
    for i in range(first + draws):
        a, b = names[int(rng.integers(len(names)))], names[int(rng.integers(len(names)))]
        angle = float(180.0 - 180.0 * rng.random())  # (0, 180]
        heading = float(360.0 * rng.random())
        if i < first:
            continue
        m = fly_mixed(a, b, angle, rule=rule, world_heading_deg=heading, monitor=HEDGE_MONITOR if monitor else None,
                      peer=peer, plan_for_peer=plan_for_peer)
        closest = min(closest, m.min_separation_m / m.collision_distance_m)
        row = {"draw": i, "a": a, "b": b, "angle_deg": angle, "world_heading_deg": heading,
               "min_separation_m": m.min_separation_m, "collision_distance_m": m.collision_distance_m}
        nearest = sorted(nearest + [row], key=lambda r: r["min_separation_m"] / r["collision_distance_m"])[:NEAREST]
        if m.collided:
            hits.append(row)
    lo, hi = clopper_pearson(len(hits), draws)
    out = {"draws": draws, "from_draw": first, "seed": seed, "rule": rule, "monitor": monitor, "peer": peer,
           "collisions": len(hits), "p_ci95": [lo, hi],
           "closest_over_d_col": closest, "collided": hits, "nearest": nearest, "wall_s": time.perf_counter() - start}
    if as_json:
        print(json.dumps(out))
    else:
        print(f"{len(hits)} collisions in {draws} flights (seed {seed}, rule {rule}, peer {peer}): P in [{lo:.5f}, {hi:.5f}]; "
              f"closest pass {closest:.3f} x d_col; {out['wall_s']:.0f} s")
        for h in hits:
            print(f"  draw {h['draw']}: {h['a']} + {h['b']}, {h['angle_deg']:.2f} deg, heading "
                  f"{h['world_heading_deg']:.2f} deg, {h['min_separation_m']:.3f} of {h['collision_distance_m']:.3f} m")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--angles", type=float, nargs="+", default=[30.0, 90.0, 180.0])
    parser.add_argument("--rule", choices=RANGE_RULES, default="pair")
    parser.add_argument("--world-heading", type=float, default=0.0, help="turn the whole encounter (deg)")
    parser.add_argument("--range-scale", type=float, default=1.0,
                        help="fly at this fraction of the rule's range (both UAVs at the larger)")
    parser.add_argument("--boundary", action="store_true",
                        help="also bisect the smallest collision-free fraction of the range (7 steps)")
    parser.add_argument("--draws", type=int, default=0,
                        help="instead of the table: this many flights, each of a pairing, angle and heading drawn")
    parser.add_argument("--seed", type=int, default=20261224, help="the draws' seed")
    parser.add_argument("--from-draw", type=int, default=0,
                        help="with --draws: fly draws K .. K + N - 1 of the seed's sequence (a share of a longer run)")
    parser.add_argument("--monitor", action="store_true",
                        help="with --draws: each UAV runs the protocol campaign's nominal monitor")
    parser.add_argument("--peer", choices=PEERS, default="cooperative",
                        help="with --draws: UAV b flies its model (cooperative) or straight")
    parser.add_argument("--plan-for-peer", action="store_true",
                        help="with --draws: each UAV plans against the peer airframe the rule assumes (the campaign's way)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    if args.draws:
        try:
            check_range("draws", args.draws, 1, 1_000_000)
            check_range("from_draw", args.from_draw, 0, 1_000_000)
        except InputError as err:
            print(err, file=sys.stderr)
            return 2
        return monte_carlo(args.draws, args.seed, args.rule, args.json, args.monitor, args.from_draw, args.peer,
                           args.plan_for_peer)
    start, rows = time.perf_counter(), []
    for x, y in pairings():
        for angle in args.angles:
            flights = [measure(x, y, angle, args.rule, args.world_heading, args.range_scale)]
            if x != y:
                flights.append(measure(y, x, angle, args.rule, args.world_heading, args.range_scale))
            worst = min(flights, key=lambda f: f["min_separation_m"] - f["collision_distance_m"])
            rows.append({"pairing": f"{x} + {y}", "angle_deg": angle,
                         "r_req_m": pair_required_range_m(angle, x, y),
                         "r_req_any_class_m": pair_required_range_m(angle, x, y, known_class=False),
                         "own_ranges_m": detection_ranges_m(angle, x, y, "own"),
                         "worst": worst, "flights": flights,
                         "collisions": sum(f["collided"] for f in flights)})
            if args.boundary:
                rows[-1]["boundary_scale"] = boundary_scale(x, y, angle, args.rule, args.world_heading)
    wall = time.perf_counter() - start
    if args.json:
        json.dump({"rule": args.rule, "world_heading_deg": args.world_heading, "rows": rows, "wall_s": wall},
                  sys.stdout, indent=1)
        print()
        return 0
    print(f"rule {args.rule}, world heading {args.world_heading:g} deg, range x {args.range_scale:g}; m")
    print("| pairing | angle | R_req | R_req, class unknown | d_col | min sep (climber) | pass - t3 (s) "
          "| split at t3, plan / Drake | collided |" + (" holds down to |" if args.boundary else ""))
    print("|---|---|---|---|---|---|---|---|---|" + ("---|" if args.boundary else ""))
    for r in rows:
        w = r["worst"]
        print(f"| {r['pairing']} | {r['angle_deg']:g} | {r['r_req_m']:.3f} | {r['r_req_any_class_m']:.3f} | "
              f"{w['collision_distance_m']:.3f} | {w['min_separation_m']:.3f} ({w['climber']}) | "
              f"{w['t_closest_s'] - w['t3_s']:+.2f} | "
              f"{w['split_planned_m']:.3f} / {w['split_flown_m']:.3f} | "
              f"{'yes' if r['collisions'] else 'no'} ({r['collisions']} of {len(r['flights'])}) |"
              + (f" {r['boundary_scale']:.2f} R_req |" if args.boundary else ""))
    n = sum(len(r["flights"]) for r in rows)
    print(f"\n{sum(r['collisions'] for r in rows)} collisions in {n} flights; {wall:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
