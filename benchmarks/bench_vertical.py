"""The vertical strategy's offline optimum beside the committed family's and the physical limit.

Run: ``python benchmarks/bench_vertical.py [--angles 5,30,...] [--json PATH]`` (about 2 min on
one core). At each angle, the best fixed vertical maneuver (the grid of
:func:`drake_ca.evaluation.offline.vertical_optimum`, the exact rotor-thrust veto of vertical
plans) for the paper's timing and for each early-push / slow-return timing (push_fraction f,
return_factor k), for the roles climb/descend and climb/level; beside them the committed
family's offline optimum (SC/DC grid, the committed veto), the committed model's r*, and the
two columns of issue 16 (the limit and the constant-thrust climb 7 g / descend 1 g).
Writes the markdown table of docs/vertical.md to stdout.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from drake_ca.core.config import VerticalEncounterConfig
from drake_ca.evaluation.offline import grid_optimum, vertical_optimum

PAPER_BUMP = dict(altitude_band_m=10.0, vertical_profile="bump", role_rule="reference", course_rule_min_deg=10.0,
                  conflict_margin_m=0.0)
"""The paper-timed bump this benchmark measures (the settings whose defaults became the committed
model's step)."""

ISSUE_ANGLES = (5.0, 30.0, 60.0, 90.0, 120.0, 150.0, 180.0)
LIMIT_M = (1.74, 3.11, 5.21, 7.19, 8.70, 9.82, 10.14)
"""docs/limit.md's physical limit (lateral roll, SNOPT), as issue 16 quotes it."""
CLIMB_DESCEND_M = (1.76, 3.39, 5.52, 7.44, 8.94, 9.90, 10.22)
"""Issue 16's constant-thrust split: one climbs at 7 g, the other descends at 1 g."""
TIMINGS = ((0.05, 3.0), (0.05, 4.0), (0.1, 4.0), (0.25, 3.0), (0.25, 4.0), (0.4, 3.0), (0.6, 3.0))


def best_over_timings(angles, roles, timings, points, refine):
    """Per angle: the best (r*, magnitude, f, k) over the timings."""
    best = [(np.inf, 0.0, 1.0, 1.0)] * len(angles)
    for f, k in timings:
        cfg = VerticalEncounterConfig(**PAPER_BUMP, vertical_roles=roles, push_fraction=f, return_factor=k)
        for i, res in enumerate(vertical_optimum(angles, points=points, refine_points=refine, config=cfg)):
            if res.r_star_m < best[i][0]:
                best[i] = (res.r_star_m, res.magnitude, f, k)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--angles", default=",".join(f"{a:g}" for a in ISSUE_ANGLES))
    parser.add_argument("--points", type=int, default=201, help="vertical magnitudes on the coarse grid")
    parser.add_argument("--refine", type=int, default=21, help="vertical magnitudes around the best one")
    parser.add_argument("--json", help="also write the numbers to this file")
    args = parser.parse_args()
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        run(args)


def run(args) -> None:
    import drake_ca as dc

    angles = [float(a) for a in args.angles.split(",")]
    t0 = time.perf_counter()
    paper = vertical_optimum(angles, points=args.points, refine_points=args.refine)
    split = best_over_timings(angles, "climb/descend", TIMINGS, args.points, args.refine)
    alone = best_over_timings(angles, "climb/level", ((1.0, 1.0), *TIMINGS), args.points, args.refine)
    lateral = grid_optimum(angles, flyability="default")
    policy, config = dc.load_policy()
    model = dc.detection_ranges(policy, angles, config=config, flyability=dc.load_flyability()).r_star_m[0]
    wall = time.perf_counter() - t0
    issue = dict(zip(ISSUE_ANGLES, zip(LIMIT_M, CLIMB_DESCEND_M, strict=True), strict=True))
    print("| angle (deg) | limit | climb 7 g / descend 1 g | committed model | SC/DC offline optimum "
          "| vc, paper timing (m) | vc, best early push (m, f, k) | vc climb/level (m, f, k) "
          "| best vc / limit |")
    print("|---|---|---|---|---|---|---|---|---|")
    rows = []
    for i, a in enumerate(angles):
        lim, cd = issue.get(a, (np.nan, np.nan))
        best_vc = min(paper[i].r_star_m, split[i][0])
        row = {"angle_deg": a, "limit_m": lim, "climb_descend_m": cd, "model_m": float(model[i]),
               "sc_dc_offline_m": lateral[i].r_star_m, "sc_dc_offline": f"{lateral[i].strategy} "
               f"{lateral[i].magnitude:.3f}", "vc_paper_m": paper[i].r_star_m,
               "vc_paper_magnitude_m": paper[i].magnitude, "vc_early_m": split[i][0],
               "vc_early_magnitude_m": split[i][1], "vc_early_f_k": split[i][2:],
               "vc_level_m": alone[i][0], "vc_level_magnitude_m": alone[i][1], "vc_level_f_k": alone[i][2:],
               "best_vc_over_limit": best_vc / lim}
        rows.append(row)
        print(f"| {a:g} | {lim:.2f} | {cd:.2f} | {model[i]:.2f} | {lateral[i].r_star_m:.2f} "
              f"({row['sc_dc_offline']}) | {paper[i].r_star_m:.2f} ({paper[i].magnitude:.2f} m) "
              f"| {split[i][0]:.2f} ({split[i][1]:.2f} m, {split[i][2]:g}, {split[i][3]:g}) "
              f"| {alone[i][0]:.2f} ({alone[i][1]:.2f} m, {alone[i][2]:g}, {alone[i][3]:g}) "
              f"| {best_vc / lim:.2f} |")
    print(f"\n{wall:.0f} s")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"rows": rows, "timings": TIMINGS, "wall_time_s": wall}, fh, indent=1)


if __name__ == "__main__":
    main()
