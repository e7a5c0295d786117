"""Two courses at the course rule's 0/360 deg wrap: the three-level protocol's middle against a middle.

Run: ``python benchmarks/wrap_middles.py [--encounters 120] [--window-deg 5.9] [--json]`` (near
parallel flights are long: about 3.5 s each on one core of this host, 7 min for 120).

The protocol campaign (training/campaign_protocol/config.toml) draws a uniform world heading, so
both courses lie within ``wrap_deg`` (2.9 deg) of the wrap in only about 3 of 10,000 nominal
encounters. This script draws the nominal observed case's encounters (its seed, from sample
1,000,001 on), keeps the conflicts below 5.8 deg of approach angle (2 x wrap_deg: where both courses
can lie at the wrap) and turns each so that the mean of its two courses lies uniformly within
``--window-deg`` of the wrap: both courses at the wrap (two middles), one (a middle and a top or a
bottom) or, at the window's edge, none. Everything else is the campaign's: the model at the
observed source's any-peer R_req, sigma_p 0.1 m, sigma_v 0.1 m/s, 50 ms, the flatness controller
and the monitor.

It prints, for all the flights and for those with both courses at the wrap, the collisions with a
95 % Clopper-Pearson interval and the smallest separation (docs/safety.md, "Failures left").
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys

import numpy as np

from drake_ca.core.encounter import general_encounter
from drake_ca.core.errors import InputError, check_range
from drake_ca.core.paths import REPO_ROOT
from drake_ca.evaluation.campaign.config import load_campaign_config, required_range_of
from drake_ca.evaluation.campaign.runner import campaign_settings
from drake_ca.evaluation.campaign.sampler import encounter_spec
from drake_ca.evaluation.campaign.stats import clopper_pearson, json_safe
from drake_ca.sim.campaign import fly_encounter
from drake_ca.sim.campaign_rows import result_row

CONFIG = REPO_ROOT / "training" / "campaign_protocol" / "config.toml"
WRAP_DEG = 2.9
"""The protocol's ``wrap_deg``: a course this near 0/360 takes the middle level."""


def _at_wrap(course_deg: float) -> bool:
    return min(course_deg, 360.0 - course_deg) < WRAP_DEG


def _courses_deg(spec) -> tuple[float, float]:
    """The two world courses of a drawn encounter before its heading's turn."""
    e = general_encounter(spec.angle_deg, 100.0, speed_a_m_s=spec.speed_a_m_s, speed_b_m_s=spec.speed_b_m_s,
                          miss_distance_m=spec.miss_distance_m, miss_side=spec.miss_side).mirrored(spec.world_mirror)
    return (math.degrees(math.atan2(e.v_a[1], e.v_a[0])), math.degrees(math.atan2(e.v_b[1], e.v_b[0])))


def run(encounters: int, window_deg: float, progress: bool = True) -> dict:
    cfg = load_campaign_config(CONFIG)
    enc = cfg.model_file.encounter
    case = next(c for c in cfg.cases() if c.name == "nominal_observed")
    table = required_range_of(cfg, case.factors)
    settings = campaign_settings(cfg, "model", cfg.controller)
    rng = np.random.default_rng(20261224)
    rows, i = [], 1_000_000
    while len(rows) < encounters:
        i += 1
        spec = encounter_spec(cfg, case, i, enc, None, None, policy="model", required_range=table)
        if spec.angle_deg >= 2.0 * WRAP_DEG or not spec.conflict:
            continue
        ca, cb = _courses_deg(spec)
        mid = ca + 0.5 * (((cb - ca + 180.0) % 360.0) - 180.0)
        heading = (-mid + rng.uniform(-window_deg, window_deg)) % 360.0
        spec = dataclasses.replace(spec, world_heading_deg=heading)
        row = result_row(spec, fly_encounter(spec, settings))
        course_a, course_b = (ca + heading) % 360.0, (cb + heading) % 360.0
        rows.append({"sample": i, "angle_deg": spec.angle_deg, "course_a_deg": course_a, "course_b_deg": course_b,
                     "both_at_wrap": _at_wrap(course_a) and _at_wrap(course_b),
                     "roles": [int(row["role_a"]), int(row["role_b"])], "collided": bool(row["collided"]),
                     "min_separation_m": float(row["min_separation_m"]), "miss_distance_m": spec.miss_distance_m})
        if progress:
            print(f"{len(rows)}/{encounters} {rows[-1]}", file=sys.stderr, flush=True)

    def summary(sub):
        k, n = sum(r["collided"] for r in sub), len(sub)
        lo, hi = clopper_pearson(k, n) if n else (math.nan, math.nan)
        return {"flights": n, "collisions": k, "p_ci95": [lo, hi],
                "min_separation_m": min((r["min_separation_m"] for r in sub), default=math.nan)}

    return {"config": str(CONFIG.relative_to(REPO_ROOT)), "window_deg": window_deg,
            "all": summary(rows), "both_at_wrap": summary([r for r in rows if r["both_at_wrap"]]), "rows": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--encounters", type=int, default=120)
    ap.add_argument("--window-deg", type=float, default=5.9)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    try:
        check_range("encounters", args.encounters, 1, 100_000)
        check_range("window_deg", args.window_deg, 0.0, 180.0)
    except InputError as err:
        print(err, file=sys.stderr)
        return 2
    out = run(args.encounters, args.window_deg)
    if args.json:
        print(json.dumps(json_safe({k: v for k, v in out.items() if k != "rows"})))
    else:
        for name in ("all", "both_at_wrap"):
            s = out[name]
            print(f"{name}: {s['collisions']} collisions in {s['flights']} flights, "
                  f"P in [{s['p_ci95'][0]:.3f}, {s['p_ci95'][1]:.3f}], closest pass {s['min_separation_m']:.2f} m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
