"""Campaign throughput: Drake encounters per second for 1 and 2 workers, with and without noise.

    python benchmarks/bench_campaign.py [--encounters 80] [--workers 1,2]

Each configuration runs a fresh campaign (committed model, cooperative peer, conflicts and
near misses, r = the model's r*(theta)) on a Dask LocalCluster and times the steady state: the
first chunk of every worker (process start, pydrake import, diagram build) is excluded by
timing from the first finished part file to the last. Prints encounters/s and the
extrapolated wall time of 100,000 encounters on 64 workers (linear in workers).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from drake_ca.evaluation.campaign.config import config_from_dict
from drake_ca.evaluation.campaign.runner import read_results, run_campaign

NOISY = {"position_noise_std_m": 0.1, "velocity_noise_std_m_s": 0.1, "latency_s": 0.05}
QUIET = {"position_noise_std_m": 0.0, "velocity_noise_std_m_s": 0.0, "latency_s": 0.0}


def measure(noise: dict, workers: int, encounters: int) -> dict:
    cfg = config_from_dict({"campaign": {"name": "bench", "seed": 11, "chunk_size": 10},
                            "nominal": noise,
                            "sweep": [{"name": "bench", "samples": encounters, "policies": ["model"]}]})
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        t0 = time.perf_counter()
        summary = run_campaign(cfg, out, workers=workers, progress=False)
        total = time.perf_counter() - t0
        parts = sorted(out.rglob("part-*.parquet"), key=lambda p: p.stat().st_mtime)
        table = read_results(out)
        sim = sum(table.column("wall_time_s").to_pylist())
        # steady state: encounters finished after the first part, over the time they took
        first, last = parts[0].stat().st_mtime, parts[-1].stat().st_mtime
        n_first = read_results(out).num_rows // len(parts)
        steady = (summary["encounters"] - n_first) / (last - first) if last > first else float("nan")
    return {"noise": bool(noise["position_noise_std_m"]), "workers": workers, "encounters": encounters,
            "wall_total_s": total, "encounters_per_s_total": encounters / total,
            "encounters_per_s_steady": steady, "per_encounter_cpu_s": sim / encounters}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--encounters", type=int, default=80)
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rows = []
    for noise in (QUIET, NOISY):
        for w in (int(x) for x in args.workers.split(",")):
            rows.append(measure(noise, w, args.encounters))
    for r in rows:
        per_worker = r["encounters_per_s_steady"] / r["workers"]
        r["extrapolated_100k_on_64_workers_min"] = 100_000 / (per_worker * 64) / 60
    if args.json:
        print(json.dumps(rows))
        return
    print(f"{'noise':>5} {'workers':>7} {'enc':>5} {'enc/s steady':>12} {'enc/s total':>11} "
          f"{'s/enc (worker)':>14} {'100k on 64 w (min)':>18}")
    for r in rows:
        print(f"{str(r['noise']):>5} {r['workers']:>7} {r['encounters']:>5} {r['encounters_per_s_steady']:>12.1f} "
              f"{r['encounters_per_s_total']:>11.1f} {r['per_encounter_cpu_s']:>14.3f} "
              f"{r['extrapolated_100k_on_64_workers_min']:>18.1f}")


if __name__ == "__main__":
    main()
