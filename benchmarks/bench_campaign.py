"""Campaign throughput: Drake encounters per second for 1 and 2 workers, with and without noise.

    python benchmarks/bench_campaign.py [--encounters 80] [--workers 1,2]
    python benchmarks/bench_campaign.py --family vc [--vc-model FILE] [--encounters 60] [--workers 1]
    python benchmarks/bench_campaign.py --family protocol [--encounters 60] [--workers 1] [--alert-reports 3]

Each configuration runs a fresh campaign (committed model, cooperative peer, conflicts and
near misses, r = the model's r*(theta)) on a Dask LocalCluster and times the steady state: the
first chunk of every worker (process start, pydrake import, diagram build) is excluded by
timing from the first finished part file to the last. Prints encounters/s and the
extrapolated wall time of 100,000 encounters on 64 workers (linear in workers).

``--family vc`` measures the vertical family at R_req side by side instead: the nominal noise
(sigma_p 0.1 m, sigma_v 0.1 m/s, 50 ms), a random world heading, detection at the model file's
R_req, half of the encounters mirrored, every flight starting before the range crossing (``max_time_to_closest_s`` 600 s),
once with the ``predict`` estimator and the monitor with its hold and early trigger (as
training/campaign_vertical) and once decide-once without an estimator, and prints the ratio. ``--vc-model`` is a vc network file with a ``required_range``
section; without it the committed genome is saved as the vc family of
training/agent_vertical.toml with an R_req of 20 draws at 5-180 deg (about a minute).

``--family protocol`` measures the committed model with the hedge protocol (observed, three
levels, at its any-peer R_req, the monitor watching with an 80 m sensor until it is done:
training/campaign_protocol's nominal case) beside decide-once at its cooperative R_req (no
estimator, no monitor), and prints the ratio (issue 24's target: at least 0.5). Its flights are
bit for bit those of decide-once's own code paths, so the protocol's extra cost is structural:
about 1.44 x the simulated time (1.46 x the integrator steps, its 10-30 ms ticks cutting them)
and 50 sensing ticks per encounter against 19. In instructions (callgrind, 6 of the 40
encounters) the protocol took 562 M per encounter against decide-once's 294 M (0.52) before the
ticks ran without Drake's state copies (``drake_ca.systems.events.run_checks``), 480 M against
285 M (0.59) after; about 66 % of it is then the integration (mostly the Python flatness law),
20 % the pipelines' ticks, 7 % compiling plan segments, the rest setting up and measuring. The
wall-clock ratio on a shared 2-core host swings by +-0.15 between runs; take the median of several.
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


VC_DRAW = {**NOISY, "detection": "r_req", "world_heading": True, "world_mirror": True}  # training/campaign_vertical's
VC_MONITOR = {**VC_DRAW, "estimator": "predict", "monitor": True, "monitor_hold_clear_m": 1.0, "monitor_early_vz_m_s": 0.5}
VC_DECIDE_ONCE = {**VC_DRAW, "estimator": "none", "monitor": False}
HEDGE = {**VC_MONITOR, "monitor_margin_m": 0.3, "sensor_range_m": 80.0, "climb_band_m": 20.0,
         "coordination": "observed", "hedge_push_g": 1.8, "middle_push_g": 3.4}  # training/campaign_protocol's


def vc_model(path: Path) -> Path:
    """The committed genome as training/agent_vertical.toml's vc family, with an R_req table."""
    import numpy as np

    from drake_ca.core.config import EncounterConfig, VerticalEncounterConfig
    from drake_ca.core.network_io import load_network, save_network
    from drake_ca.core.paths import MODELS_DIR, TRAINING_DIR
    from drake_ca.core.required_range import SensorModel, required_ranges
    from drake_ca.sim.simulation import load_policy_file

    try:
        import tomllib
    except ModuleNotFoundError:  # pragma: no cover
        import tomli as tomllib
    settings = tomllib.loads((TRAINING_DIR / "agent_vertical.toml").read_text())["encounter"]
    genome, _ = load_network(MODELS_DIR / "agent_best.json")
    save_network(path, genome, encounter=VerticalEncounterConfig(**settings))  # the file states every setting
    batch, cfg = load_policy_file(path, EncounterConfig(), adopt_maneuver=True)
    table = required_ranges(batch, np.arange(5.0, 180.1, 5.0), config=cfg, sensor=SensorModel(draws=20))
    doc = json.loads(path.read_text())
    doc["required_range"] = table.as_dict()
    path.write_text(json.dumps(doc))
    return path


def measure(noise: dict, workers: int, encounters: int, model: str = "", window_s: float | None = None,
            watch_s: float | None = None) -> dict:
    campaign = {"name": "bench", "seed": 11, "chunk_size": 10, "model": model, "schema_version": 2}
    if watch_s is not None:
        campaign["monitor_watch_s"] = watch_s
    if window_s is not None:  # every flight starts before the range crossing (the vc campaign's)
        campaign["max_time_to_closest_s"] = window_s
    cfg = config_from_dict({"campaign": campaign,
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
    return {"noise": bool(noise["position_noise_std_m"]), "variant": noise.get("variant", ""),
            "workers": workers, "encounters": encounters,
            "wall_total_s": total, "encounters_per_s_total": encounters / total,
            "encounters_per_s_steady": steady, "per_encounter_cpu_s": sim / encounters}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--encounters", type=int, default=80)
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--family", choices=("sc/dc", "vc", "protocol"), default="sc/dc")
    ap.add_argument("--vc-model", default=None, help="vc network file with a required_range section")
    ap.add_argument("--alert-reports", type=int, default=1,
                    help="protocol: the alert confirmation's report count (training/campaign_alert: 3)")
    args = ap.parse_args()
    rows = []
    if args.family == "vc":
        with tempfile.TemporaryDirectory() as tmp:
            model = args.vc_model or str(vc_model(Path(tmp) / "vc.json"))
            for w in (int(x) for x in args.workers.split(",")):
                for name, noise in (("vc predict+monitor", VC_MONITOR), ("vc decide-once, no estimator", VC_DECIDE_ONCE)):
                    rows.append(measure(noise, w, args.encounters, model, window_s=600.0) | {"variant": name})
    elif args.family == "protocol":
        for w in (int(x) for x in args.workers.split(",")):
            hedge = HEDGE | ({"alert_reports": args.alert_reports} if args.alert_reports > 1 else {})
            rows.append(measure(hedge, w, args.encounters, "", window_s=600.0, watch_s=300.0)
                        | {"variant": "hedge protocol, observed"})
            rows.append(measure(VC_DECIDE_ONCE, w, args.encounters, "", window_s=600.0)
                        | {"variant": "vc decide-once, no estimator"})
    else:
        for noise in (QUIET, NOISY):
            for w in (int(x) for x in args.workers.split(",")):
                rows.append(measure(noise, w, args.encounters))
    for r in rows:
        per_worker = r["encounters_per_s_steady"] / r["workers"]
        r["extrapolated_100k_on_64_workers_min"] = 100_000 / (per_worker * 64) / 60
    if args.json:
        print(json.dumps(rows))
        return
    print(f"{'variant':>28} {'noise':>5} {'workers':>7} {'enc':>5} {'enc/s steady':>12} {'enc/s total':>11} "
          f"{'s/enc (worker)':>14} {'100k on 64 w (min)':>18}")
    for r in rows:
        print(f"{r['variant']:>28} {str(r['noise']):>5} {r['workers']:>7} {r['encounters']:>5} "
              f"{r['encounters_per_s_steady']:>12.2f} "
              f"{r['encounters_per_s_total']:>11.2f} {r['per_encounter_cpu_s']:>14.3f} "
              f"{r['extrapolated_100k_on_64_workers_min']:>18.1f}")
    if args.family in ("vc", "protocol"):
        for a, b in zip(rows[::2], rows[1::2], strict=True):
            print(f"workers {a['workers']}: {a['variant']} / decide-once throughput: steady "
                  f"{a['encounters_per_s_steady'] / b['encounters_per_s_steady']:.2f}, per encounter in the "
                  f"worker {b['per_encounter_cpu_s'] / a['per_encounter_cpu_s']:.2f}")


if __name__ == "__main__":
    main()
