"""Does a lateral DC heading change help the vertical step? The sampled offline optimum.

Run: ``python benchmarks/bench_combined_vertical.py`` (no options; about 4 min on one core).
At each issue angle, :func:`drake_ca.evaluation.combined_vertical.combined_vertical_optimum` on
the grid push 0, 0.5, ..., 5 g x heading change 0, 2.5, ..., 30 deg (the step profile, +-8 m
band), then the 5 g push with small heading changes (0.1 to 1 deg). Prints the markdown table of
docs/vertical.md, "Combined lateral and vertical offsets (measured)".
"""

from __future__ import annotations

import time

import numpy as np
from threadpoolctl import threadpool_limits

from drake_ca.evaluation.combined_vertical import combined_vertical_optimum

ISSUE_ANGLES = (5.0, 30.0, 60.0, 90.0, 120.0, 150.0, 180.0)
LIMIT_M = (1.74, 3.11, 5.21, 7.19, 8.70, 9.82, 10.14)
"""docs/limit.md's physical limit, as issue 16 quotes it."""
SMALL_DC_DEG = (0.1, 0.25, 0.5, 1.0)


def main() -> None:
    t0 = time.perf_counter()
    with threadpool_limits(limits=1):
        grid = combined_vertical_optimum(ISSUE_ANGLES)
        small = combined_vertical_optimum(ISSUE_ANGLES, push_g=[5.0], dc_deg=SMALL_DC_DEG)
    wall = time.perf_counter() - t0
    v, lat, c = grid["vertical"], grid["lateral"], grid["combined"]
    print("| angle (deg) | limit | vertical only (m, push g) | lateral only (m, dc deg) "
          "| best combined (m) | its push (g), dc (deg) | combined / limit | 5 g push with dc "
          + ", ".join(f"{d:g}" for d in SMALL_DC_DEG) + " deg (m) |")
    print("|---|---|---|---|---|---|---|---|")
    for i, a in enumerate(ISSUE_ANGLES):
        smalls = " / ".join(f"{x:.2f}" for x in small["r_m"][i, 0])
        print(f"| {a:g} | {LIMIT_M[i]:.2f} | {v['r_star_m'][i]:.2f} ({v['push_g'][i]:g}) "
              f"| {lat['r_star_m'][i]:.2f} ({lat['dc_deg'][i]:g}) | {c['r_star_m'][i]:.2f} "
              f"| {c['push_g'][i]:g}, {c['dc_deg'][i]:g} | {c['r_star_m'][i] / LIMIT_M[i]:.2f} | {smalls} |")
    helped = np.flatnonzero(c["r_star_m"] < v["r_star_m"])
    print(f"\ncombined below vertical only at: {[ISSUE_ANGLES[k] for k in helped] or 'no angle'}")
    print(f"{wall:.0f} s")


if __name__ == "__main__":
    main()
