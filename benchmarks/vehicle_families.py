"""Which maneuver family each vehicle needs: the offline optimum of every family per preset.

Run: ``python benchmarks/vehicle_families.py [--vehicle NAME ...] [--limits DIR] [--json]``
(default: every preset; about 1 min per preset on one core; ``--max-heading-change-deg X`` lifts
the paper's 30 deg cap on the DC heading change). At the seven issue angles, under
the preset's own flyability (its exact rotor predicates, ``--flyability flat``) and encounter
(its cruise speed, d_col, speed headroom):

* ``sc/dc``: the paper's lateral family, :func:`drake_ca.evaluation.offline.grid_optimum` (what
  ``drake-ca offline --angle A --vehicle NAME`` prints);
* ``vc``: the vertical family with the committed model's settings (``VerticalEncounterConfig()``:
  step profile, 8 m band, course rule), its push up to ``min(5 g, thrust/weight - 1)``,
  :func:`drake_ca.evaluation.offline.vertical_optimum`;
* ``sc+dc``: the combined lateral family on its (dV, signed phi) grid,
  :func:`drake_ca.evaluation.combined.combined_optimum`.

``--limits DIR`` reads ``DIR/<preset>_<angle>.json``, the output of ``drake-ca limit --angle A
--vehicle NAME --json`` (the physical limit with the preset's rotor lag), or ``DIR/<preset>.json``,
that of ``drake-ca limit --angles ... --json``, and prints it beside.
Prints docs/vehicles.md's table "Which family each vehicle needs" (markdown: r* in m and the
best maneuver of each family, the limit, the best family's r* over the limit), or ``--json``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from drake_ca.core.config import VerticalEncounterConfig
from drake_ca.core.lateral.flyability import FlatFlyability
from drake_ca.core.vehicle_choice import vehicle_choice
from drake_ca.core.vehicles import PRESETS
from drake_ca.evaluation.combined import combined_optimum
from drake_ca.evaluation.offline import grid_optimum, vertical_optimum
from drake_ca.flyability.spec import load_flyability

ISSUE_ANGLES = (5.0, 30.0, 60.0, 90.0, 120.0, 150.0, 180.0)
FAMILIES = ("sc/dc", "vc", "sc+dc")
NO_RANGE_M = 300.0
"""r* at or above this is reported as no flyable maneuver (the search's cap is 400 m)."""


def vehicle_configs(name: str, max_heading_change_deg: float | None = None) -> dict:
    """The lateral, vertical and combined encounter configurations of a preset (with another
    cap on the DC heading change than the paper's 30 deg if given)."""
    choice = vehicle_choice(name)
    lateral = choice.encounter_config()
    if max_heading_change_deg is not None:
        lateral = replace(lateral, max_heading_change_deg=max_heading_change_deg)
    climb_g = choice.vehicle.thrust_to_weight - 1.0
    vertical = choice.encounter_config(VerticalEncounterConfig())
    vertical = replace(vertical, max_push_g=min(vertical.max_push_g, climb_g))
    return {"sc/dc": lateral, "vc": vertical, "sc+dc": replace(lateral, maneuver_family="sc+dc")}


def family_optima(name: str, angles=ISSUE_ANGLES, max_heading_change_deg: float | None = None) -> dict:
    """Per family, ``r_star_m`` and the maneuver (one entry per angle)."""
    cfg = vehicle_configs(name, max_heading_change_deg)
    out = {}
    lat = grid_optimum(angles, config=cfg["sc/dc"], flyability=load_flyability("flat", encounter=cfg["sc/dc"]))
    out["sc/dc"] = [{"r_star_m": r.r_star_m, "maneuver": f"{r.strategy} {r.magnitude:.3g}"} for r in lat]
    ver = vertical_optimum(angles, config=cfg["vc"], flyability=load_flyability("flat", encounter=cfg["vc"]))
    out["vc"] = [{"r_star_m": r.r_star_m, "maneuver": f"step {r.magnitude:.3g} g"} for r in ver]
    comb = combined_optimum(angles, config=cfg["sc+dc"],
                            flyability=FlatFlyability(cfg["sc+dc"], margin_fraction=0.0))["sc+dc"]
    out["sc+dc"] = [{"r_star_m": float(comb["r_star_m"][i]),
                     "maneuver": f"dV {comb['speed_change_m_s'][i]:.3g}, phi {comb['heading_change_deg'][i]:.3g}"}
                    for i in range(len(angles))]
    return out


def read_limit(folder: Path | None, name: str, angle: float) -> float | None:
    """The ``r_limit_m`` at ``angle`` of ``folder/<name>_<angle>.json`` (``drake-ca limit --angle``)
    or of ``folder/<name>.json`` (``drake-ca limit --angles``, its ``rows``); None: neither."""
    if folder is None:
        return None
    one, many = folder / f"{name}_{angle:g}.json", folder / f"{name}.json"
    if one.is_file():
        return float(json.loads(one.read_text())["r_limit_m"])
    if many.is_file():
        for row in json.loads(many.read_text())["rows"]:
            if row["angle_deg"] == angle:
                return float(row["r_limit_m"])
    return None


def _fmt(r: float) -> str:
    return "none" if r >= NO_RANGE_M or not math.isfinite(r) else f"{r:.3f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicle", nargs="*", default=list(PRESETS), help="presets (default: all)")
    parser.add_argument("--limits", type=Path, default=None, help="folder of drake-ca limit --json outputs")
    parser.add_argument("--max-heading-change-deg", type=float, default=None,
                        help="cap of the DC heading change (default the paper's 30 deg), in (0, 89]")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    try:
        for name in args.vehicle:
            vehicle_configs(name, args.max_heading_change_deg)
    except ValueError as exc:
        print(f"vehicle_families.py: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    rows = {}
    t0 = time.perf_counter()
    with threadpool_limits(limits=1):
        for name in args.vehicle:
            rows[name] = family_optima(name, max_heading_change_deg=args.max_heading_change_deg)
            rows[name]["limit"] = [read_limit(args.limits, name, a) for a in ISSUE_ANGLES]
    if args.json:
        print(json.dumps({"angles_deg": ISSUE_ANGLES, "vehicles": rows, "wall_time_s": time.perf_counter() - t0}))
        return
    head = " | ".join(f"{a:g}" for a in ISSUE_ANGLES)
    print(f"| preset | family | {head} deg |")
    print("|---|---|" + "---|" * len(ISSUE_ANGLES))
    for name, fam in rows.items():
        for f in FAMILIES:
            cells = " | ".join(f"{_fmt(x['r_star_m'])} ({x['maneuver']})" for x in fam[f])
            print(f"| `{name}` | {f} | {cells} |")
        limits = " | ".join("" if x is None else f"{x:.3f}" for x in fam["limit"])
        print(f"| `{name}` | limit (lag) | {limits} |")
        ratios = []
        for i, limit in enumerate(fam["limit"]):
            best = min(fam[f][i]["r_star_m"] for f in FAMILIES)
            ratios.append("" if limit is None or best >= NO_RANGE_M else f"{best / limit:.2f}")
        print(f"| `{name}` | best / limit | {' | '.join(ratios)} |")
    winners_by = {n: [min(FAMILIES, key=lambda f: fam[f][i]["r_star_m"]) for i in range(len(ISSUE_ANGLES))]
                  for n, fam in rows.items()}
    for n, winners in winners_by.items():
        print(f"\n{n}: winners by angle {dict(zip(ISSUE_ANGLES, winners, strict=True))}")
    print(f"\n{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
