"""Geometric model timings: d_min, one r* search, one policy x 36 angles, one generation.

Run: ``python benchmarks/bench_geometry.py [--repeats N] [--threads K]`` (BLAS threads, 1 by
default). Prints seconds (wall and CPU of
this process) and the extrapolated 30 generations. Target: one generation of 100 policies x
36 angles in <= 1.5 s on one core. Compare figures from one run only (noisy machines).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from drake_ca.core.config import TRAINING_ANGLES_DEG, EncounterConfig
from drake_ca.core.detection import detection_ranges
from drake_ca.core.encounter import standard_encounter
from drake_ca.core.maneuvers import decision_context, plan_encounter
from drake_ca.core.network import NetworkBatch, random_initial_genome
from drake_ca.core.policy import DC, FixedManeuver
from drake_ca.core.separation import minimum_separation


def timed(fn, repeats):
    best_wall, best_cpu = np.inf, np.inf
    for _ in range(repeats):
        w, c = time.perf_counter(), time.process_time()
        fn()
        best_wall = min(best_wall, time.perf_counter() - w)
        best_cpu = min(best_cpu, time.process_time() - c)
    return best_wall, best_cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1, help="BLAS threads (the target is per core)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=args.threads):
        run(args)


def run(args) -> None:
    cfg = EncounterConfig()
    rng = np.random.default_rng(0)
    n = 3600
    angles = rng.uniform(1, 180, n)
    ranges = rng.uniform(2, 200, n)
    strat = rng.integers(0, 2, n)
    mag = np.where(strat == DC, rng.uniform(0, 30, n), rng.uniform(0, 5, n))
    enc = standard_encounter(angles, ranges, speed_m_s=cfg.speed_m_s)
    plan = plan_encounter(decision_context(enc, detection_range_m=ranges, config=cfg), strat, mag)
    w, c = timed(lambda: minimum_separation(plan), args.repeats)
    results = {"d_min_us": 1e6 * w / n, "d_min_cpu_us": 1e6 * c / n}
    w, c = timed(lambda: detection_ranges(FixedManeuver(DC, 20.0), [90.0]), args.repeats)
    results.update(search_one_ms=1e3 * w, search_one_cpu_ms=1e3 * c)
    w, c = timed(lambda: detection_ranges(FixedManeuver(DC, 20.0), TRAINING_ANGLES_DEG), args.repeats)
    results.update(policy_36_ms=1e3 * w, policy_36_cpu_ms=1e3 * c)
    population = NetworkBatch([random_initial_genome(s) for s in range(100)])
    w, c = timed(lambda: detection_ranges(population, TRAINING_ANGLES_DEG), args.repeats)
    results.update(generation_s=w, generation_cpu_s=c, thirty_generations_s=30 * w, target_generation_s=1.5)
    if args.json:
        print(json.dumps(results))
        return
    print(f"d_min                      {results['d_min_us']:8.2f} us  (cpu {results['d_min_cpu_us']:.2f} us), batch {n}")
    print(f"r* search, 1 angle         {results['search_one_ms']:8.2f} ms  (cpu {results['search_one_cpu_ms']:.2f} ms)")
    print(f"1 policy x 36 angles       {results['policy_36_ms']:8.2f} ms  (cpu {results['policy_36_cpu_ms']:.2f} ms)")
    print(f"generation 100 x 36        {results['generation_s']:8.3f} s   (cpu {results['generation_cpu_s']:.3f} s), target 1.5 s, ratio {results['generation_s'] / 1.5:.2f}")
    print(f"30 generations (extrap.)   {results['thirty_generations_s']:8.2f} s")


if __name__ == "__main__":
    main()
