"""Evaluation timings: model r* over 180 angles, offline grid (batched vs one angle at a time),
the three offline methods on one angle, and Drake encounters (1 vs 2 workers).

Run: ``python benchmarks/bench_evaluation.py [--points N] [--json]``. Prints wall seconds.
Compare figures from one run only (the machine is shared).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from drake_ca.core.config import TEST_ANGLES_DEG
from drake_ca.core.detection import detection_ranges
from drake_ca.evaluation.generalisation import DEFAULT_POLICY, load_policy, run_jobs
from drake_ca.evaluation.offline import grid_optimum, nlopt_optimum, pso_optimum
from drake_ca.flyability.spec import load_flyability


def wall(fn):
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=101, help="grid magnitudes per strategy")
    ap.add_argument("--policy", default=str(DEFAULT_POLICY))
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    fly = load_flyability("default")
    batch, _, _, config, path = load_policy(args.policy)
    res = {}
    res["model_r_star_180_angles_s"], _ = wall(lambda: detection_ranges(batch, TEST_ANGLES_DEG, config=config, flyability=fly))
    angles = TEST_ANGLES_DEG[::10]
    res["grid_batched_18_angles_s"], _ = wall(lambda: grid_optimum(angles, points=args.points, flyability=fly))
    res["grid_per_angle_18_angles_s"], _ = wall(lambda: [grid_optimum([a], points=args.points, flyability=fly) for a in angles])
    res["grid_points"] = args.points
    res["pso_90deg_s"], _ = wall(lambda: pso_optimum(90.0, flyability=fly))
    res["nlopt_90deg_s"], _ = wall(lambda: nlopt_optimum(90.0, flyability=fly))
    model = detection_ranges(batch, np.array([30.0, 60.0, 120.0, 150.0]), config=config, flyability=fly)
    jobs = [{"angle_deg": float(a), "range_m": float(r), "policy": str(path), "config": config}
            for a, r in zip(model.angles_deg, model.r_star_m[0], strict=True)]
    res["drake_4_encounters_1_worker_s"], _ = wall(lambda: run_jobs(jobs, workers=1, progress=False))
    res["drake_4_encounters_2_workers_s"], _ = wall(lambda: run_jobs(jobs, workers=2, progress=False))
    if args.json:
        print(json.dumps(res))
    else:
        for k, v in res.items():
            print(f"{k:36s} {v:10.3f}" if isinstance(v, float) else f"{k:36s} {v}")
    return res


if __name__ == "__main__":
    main()
