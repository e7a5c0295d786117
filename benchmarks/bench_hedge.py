"""The tables of docs/protocol.md: the hedge protocol's closed-form timelines
(:mod:`drake_ca.evaluation.hedge_design`), printed as markdown, with the run time.

    python benchmarks/bench_hedge.py
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from drake_ca.core.paths import REPO_ROOT
from drake_ca.evaluation.campaign.config import load_campaign_config, model_encounter_config
from drake_ca.evaluation.hedge_design import (
    ANGLES_DEG,
    Protocol,
    Timing,
    design_table,
    sweep_levels,
)
from drake_ca.evaluation.required_range import load_required_range

CFG = model_encounter_config(load_campaign_config(REPO_ROOT / "training/campaign_vertical/config.toml"))
RR = load_required_range(REPO_ROOT / "training/models/agent_best.json")
CONVENTIONS = {
    "design (R_req: 10 m/s, lag 30 ms, band 8 m below / 20 m above)": dict(band_m=(8.0, 20.0)),
    "the committed band (+-8 m)": dict(band_m=8.0),
    "monitor at every report (lag 10 ms)": dict(band_m=(8.0, 20.0), timing=Timing(monitor_lag_s=0.01)),
    "ideal monitor (lag 0)": dict(band_m=(8.0, 20.0), timing=Timing(monitor_lag_s=0.0)),
    "two-sided 5 sigma test (threshold 1.0 m/s)": dict(band_m=(8.0, 20.0), timing=Timing(threshold_m_s=1.0)),
    "nominal speed 16.67 m/s": dict(band_m=(8.0, 20.0), speed_m_s=16.67),
    "the issue's (16.67 m/s, no band, lag 0)": dict(band_m=math.inf, speed_m_s=16.67, timing=Timing(monitor_lag_s=0.0)),
}
MAIN = next(iter(CONVENTIONS.values()))
PROTOCOLS = {
    "committed (5 g / -0.9 g), observed": Protocol(kind="committed", source="observed"),
    "two-level hedge 5 / 2.5 g, broadcast_id": Protocol(lower_g=2.5),
    "two-level hedge 5 / 2.5 g, observed": Protocol(lower_g=2.5, source="observed"),
    "three-level 5 / 3.4 / 1.8 g, observed": Protocol(kind="three_level", source="observed", middle_g=3.4, lower_g=1.8),
    "three-level 5 / 3.3 / 1.7 g, observed (the issue's)": Protocol(kind="three_level", source="observed", middle_g=3.3,
                                                                       lower_g=1.7),
    "two-level, never descend (5 / 0.75 g), broadcast_id": Protocol(lower_g=0.75, on_peer_above="keep"),
}
HEAD = "| " + " | ".join(f"{a:g}" for a in ANGLES_DEG) + " |"


def _row(label, values, fmt="{:.2f}"):
    return f"| {label} | " + " | ".join(fmt.format(v) for v in values) + " |"


def _header(first):
    print(f"| {first} {HEAD}")
    print("|---" * (len(ANGLES_DEG) + 1) + "|")


def main() -> None:
    start = time.time()
    print("## The recommended protocols per case: t_req (s, decision to closest approach) / R_req (m) / ratio\n")
    for name in ("two-level hedge 5 / 2.5 g, broadcast_id", "three-level 5 / 3.4 / 1.8 g, observed"):
        for conv in (list(CONVENTIONS)[0], list(CONVENTIONS)[6]):
            tab = design_table(PROTOCOLS[name], config=CFG, **CONVENTIONS[conv])
            print(f"**{name}, {conv}** (worst: the common cases)\n")
            _header("case")
            for case, row in tab.items():
                cells = [f"{t - 0.06:.3f} / {r:.2f} / {q:.2f}"
                         for t, r, q in zip(row["time_to_go_s"], row["r_req_m"], row["ratio"], strict=True)]
                print(f"| {case} | " + " | ".join(cells) + " |")
            print()
    print("## Cases (time to go s / R_req over the limit), main convention; worst: every case, the rare included\n")
    for name, prot in PROTOCOLS.items():
        tab = design_table(prot, config=CFG, include_rare=True, **MAIN)
        print(f"**{name}**\n")
        _header("case")
        for case, row in tab.items():
            cells = [f"{t:.3f} / {r:.2f}" for t, r in zip(row["time_to_go_s"], row["ratio"], strict=True)]
            print(f"| {case} | " + " | ".join(cells) + " |")
        print()
    print("## Worst ratio over the common cases (rare ones: twin_both_*, unheard_twin, left out)\n")
    for conv, kw in CONVENTIONS.items():
        print(f"**{conv}**\n")
        _header("protocol")
        for name, prot in PROTOCOLS.items():
            print(_row(name, design_table(prot, config=CFG, **kw)["worst"]["ratio"]))
        print()
    print("## Predicted R_req / limit: the committed model's measured ratio x (protocol / committed twin), main\n")
    measured = np.interp(ANGLES_DEG, RR.angles_deg, RR.r_req_nominal_m) / np.array(design_table(
        PROTOCOLS["committed (5 g / -0.9 g), observed"], config=CFG, **MAIN)["twin"]["r_req_m"])
    _header("protocol")
    for name, prot in PROTOCOLS.items():
        print(_row(name, measured * design_table(prot, config=CFG, **MAIN)["worst"]["ratio"]))
    print("\n## The hedge level h of the two-level hedge (worst ratio per h)\n")
    levels = np.round(np.concatenate([[1.5], np.arange(2.0, 3.01, 0.05), [3.5]]), 2)
    shown = [i for i, v in enumerate(levels) if v in (1.5, 2.0, 2.5, 3.0, 3.5)]
    for label, src in (("broadcast_id", "broadcast_id"), ("observed", "observed")):
        for conv in (list(CONVENTIONS)[i] for i in (0, 1, 5, 6)):
            s = sweep_levels(Protocol(source=src), levels, config=CFG, **CONVENTIONS[conv])
            print(f"**{label}, {conv}**: best constant h = {s['best_constant']:g} g, worst {s['best_constant_ratio'].max():.3f}\n")
            _header("h (g)")
            for v, ratio in zip(levels[shown], s["ratio"][shown], strict=True):
                print(_row(f"{v:g}", ratio, "{:.3f}"))
            print(_row("best constant", s["best_constant_ratio"], "{:.3f}"))
            print(_row("best per angle (h)", s["best_per_angle"], "{:g}"))
            print(_row("best per angle", s["best_per_angle_ratio"], "{:.3f}"))
            print()
    print("## Three-level grid (middle, bottom), worst ratio over the angles\n")
    for conv in (list(CONVENTIONS)[0], list(CONVENTIONS)[6]):
        grid = [(m, b) for m in np.round(np.arange(2.8, 4.01, 0.1), 2) for b in np.round(np.arange(1.2, 2.41, 0.1), 2)]
        ratios = np.array([design_table(Protocol(kind="three_level", source="observed", middle_g=m, lower_g=b),
                                        config=CFG, **CONVENTIONS[conv])["worst"]["ratio"] for m, b in grid])
        k = int(np.argmin(ratios.max(axis=1)))
        j = np.argmin(ratios, axis=0)
        print(f"**{conv}**: best (middle, bottom) = {grid[k][0]:g}, {grid[k][1]:g} g, worst {ratios[k].max():.3f}\n")
        _header("")
        print(_row("best constant", ratios[k], "{:.3f}"))
        print(_row("best per angle", ratios[j, np.arange(len(ANGLES_DEG))], "{:.3f}"))
        print("| best per angle (m, b) | " + " | ".join(f"{grid[i][0]:g}, {grid[i][1]:g}" for i in j) + " |\n")
    print("## Other free parameters, design convention (worst ratio)\n")
    _header("variant")
    for up in (4.0, 4.5):
        print(_row(f"upper push {up:g} g (lower 2.5 g)", design_table(Protocol(upper_g=up), config=CFG, **MAIN)["worst"]["ratio"]))
    for band in (8.0, 10.0, 12.0, 14.0, 16.0, math.inf):
        print(_row(f"band 8 m below / {band:g} m above", design_table(Protocol(), config=CFG, band_m=(8.0, band))["worst"]["ratio"]))
    big = replace(CFG, max_push_g=6.0, brake_ratio=7.0)
    for h in (2.75, 3.0, 3.25):
        print(_row(f"max push 6 g, brake ratio 7, lower {h:g} g", design_table(Protocol(upper_g=6.0, lower_g=h), config=big,
                                                                              **MAIN)["worst"]["ratio"]))
    print("\n## Best hedge level per closing speed (broadcast_id), angles 30, 90, 180 deg\n")
    print("| band | speed (m/s) | best h at 30 / 90 / 180 deg |\n|---|---|---|")
    for band in ((8.0, 20.0), 8.0):
        for speed in (10.0, 13.0, 16.67):
            s = sweep_levels(Protocol(), np.round(np.arange(2.0, 3.01, 0.05), 2), angles_deg=(30.0, 90.0, 180.0),
                             limit_m=(3.110, 7.091, 10.096), config=CFG, band_m=band, speed_m_s=speed)
            print(f"| {band} | {speed:g} | " + " / ".join(f"{v:g}" for v in s["best_per_angle"]) + " |")
    print(f"\n({time.time() - start:.0f} s)")


if __name__ == "__main__":
    main()
