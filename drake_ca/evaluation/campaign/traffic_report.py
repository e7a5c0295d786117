"""The traffic campaign's metrics and report (``drake-ca campaign report DIR`` on a traffic folder).

Per case (a driver and an equipage at one density), over its flights:

* ``p_collision_per_conflict_pair``: counted conflict pairs that collided, with the 95 %
  Clopper-Pearson interval. The pairs of one flight share the traffic, so they are not strictly
  independent; the interval treats them as independent trials (stated in the report);
* ``collisions_per_flight_hour``: every counted collision (conflict pairs and induced) per UAV
  flight hour, with the exact (Garwood) Poisson interval;
* ``conflicts_per_uav_minute``: measured (every straight-line conflict, counted or not, twice:
  one per UAV) beside the closed form of an unbounded plane (:func:`conflict_rate_per_uav_hz`);
* the near-miss distribution of the counted conflict pairs (quantiles of their minimum
  separation, the shares below 2, 3 and 5 m), the alert rate (equipped UAVs that maneuvered per
  UAV flight hour), the mean extra path, the highest climb and deepest descent;
* the flights with a collision, worst first, with their seeds.

Delay is not reported: the model's maneuvers are vertical and keep each UAV's along-track
schedule (no delay by construction); ORCA's is in its extra path.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from drake_ca.core.atomic import write_json_atomic, write_text_atomic
from drake_ca.core.traffic import conflict_rate_per_uav_hz
from drake_ca.evaluation.campaign.runner import read_results
from drake_ca.evaluation.campaign.stats import clopper_pearson, json_safe, poisson_rate
from drake_ca.evaluation.campaign.traffic import TRAFFIC_COLUMNS
from drake_ca.evaluation.campaign.traffic_config import case_protocol

NEAR_MISS_M = (2.0, 3.0, 5.0)
SENSOR_DEFAULTS = {"position_noise_std_m": 0.0, "velocity_noise_std_m_s": 0.0, "latency_s": 0.0, "estimator": "none"}
"""A row's sensor columns, and their values in a folder written before they existed (perfect sensing)."""
TARGET_PER_PAIR = 1e-3
TARGET_MIXED_PER_PAIR = 1e-2


def case_metrics(rows: list[dict], protocol: str = "") -> dict:
    """The metrics of one case's flight rows (module docstring); ``protocol`` is recorded."""
    r0 = rows[0]
    hours = sum(r["uavs"] * r["flight_time_s"] for r in rows) / 3600.0
    n = sum(r["conflict_pairs"] for r in rows)
    k = sum(r["conflict_collisions"] for r in rows)
    induced = sum(r["induced_collisions"] for r in rows)
    lo, hi = clopper_pearson(k, n)
    seps = np.array(sorted(s for r in rows for s in json.loads(r["conflict_separations_m"])), dtype=float)
    all_conflicts = sum(r["conflict_pairs"] + r["unequipped_conflict_pairs"] + r["inside_range_conflict_pairs"]
                        for r in rows)
    d_col = r0["collision_distance_m"]
    failures = sorted((r for r in rows if r["conflict_collisions"] + r["induced_collisions"] > 0),
                      key=lambda r: r["min_conflict_separation_m"] if r["min_conflict_separation_m"] is not None else 0.0)
    return {
        "case": r0["case"], "family": r0["family"], "driver": r0["driver"], "protocol": protocol,
        "density_per_km2": r0["density_per_km2"],
        "sensor": {k: r0.get(k, d) for k, d in SENSOR_DEFAULTS.items()},
        "uavs": r0["uavs"], "straight_uavs": r0["straight_uavs"], "flights": len(rows), "uav_flight_hours": hours,
        "box_side_m": r0["box_side_m"], "detection_range_m": r0["detection_range_m"],
        "conflict_pairs": n, "conflict_collisions": k,
        "p_collision_per_conflict_pair": {"n": n, "k": k, "p": k / n if n else None, "ci95": [lo, hi]},
        "induced_collisions": induced,
        "collisions_per_flight_hour": poisson_rate(k + induced, hours),
        "unequipped_conflict_pairs": sum(r["unequipped_conflict_pairs"] for r in rows),
        "unequipped_collisions": sum(r["unequipped_collisions"] for r in rows),
        "inside_range_conflict_pairs": sum(r["inside_range_conflict_pairs"] for r in rows),
        "inside_range_collisions": sum(r["inside_range_collisions"] for r in rows),
        "conflicts_per_uav_minute": 2.0 * all_conflicts / (60.0 * hours) if hours else None,
        "conflicts_per_uav_minute_closed_form": 60.0 * conflict_rate_per_uav_hz(
            r0["density_per_km2"], collision_distance_m=d_col, speed_m_s=r0["speed_m_s"]),
        "near_miss": {
            "min_m": float(seps[0]) if seps.size else None,
            "quantiles_m": {q: float(np.quantile(seps, float(q))) for q in ("0.01", "0.05", "0.5")} if seps.size else {},
            "share_below_m": {f"{x:g}": float(np.mean(seps < x)) for x in NEAR_MISS_M} if seps.size else {},
        },
        "alerts_per_uav_hour": sum(r["maneuvers"] for r in rows) / hours if hours else None,
        "extra_path_m": float(np.mean([r["extra_path_m"] for r in rows])),
        "max_climb_m": float(max(r["max_climb_m"] for r in rows)),
        "max_descent_m": float(max(r["max_descent_m"] for r in rows)),
        "diverged": sum(bool(r["diverged"]) for r in rows),
        "wall_time_s_per_flight": float(np.mean([r["wall_time_s"] for r in rows])),
        "failures": [{"seed": r["seed"], "sample": r["sample"], "conflict_collisions": r["conflict_collisions"],
                      "induced_collisions": r["induced_collisions"], "min_conflict_separation_m": r["min_conflict_separation_m"],
                      "worst_pair": r["worst_pair"]} for r in failures[:10]],
    }


def traffic_metrics(out) -> dict:
    """Every case's metrics of a traffic campaign folder, in the config's order."""
    out = Path(out)
    doc = json.loads((out / "campaign.json").read_text())
    rows = read_results(out, columns=TRAFFIC_COLUMNS).to_pylist()
    by_case: dict = {}
    for r in rows:
        by_case.setdefault(r["case"], []).append(r)
    cfg = doc["config"]
    protocol = {c["name"]: case_protocol(c, levels=cfg["levels"]) for c in cfg["cases_in_file"]}
    order = [(c["name"], f"{c['name']}@{d:g}") for c in cfg["cases_in_file"] for d in cfg["densities_per_km2"]]
    cases = [case_metrics(sorted(by_case[name], key=lambda r: r["sample"]), protocol[family])
             for family, name in order if name in by_case]
    return {"kind": "traffic", "config": doc["config"], "provenance": doc["provenance"], "runs": doc["runs"],
            "flights": len(rows), "cases": cases}


def _ci(m: dict) -> str:
    p = m["p_collision_per_conflict_pair"]
    if not p["n"]:
        return "no conflict pair"
    return f"{p['k']} in {p['n']:,}: {p['p']:.4f} [{p['ci95'][0]:.4f}, {p['ci95'][1]:.4f}]"


def _rate(m: dict) -> str:
    r = m["collisions_per_flight_hour"]
    return f"{r['k']} in {r['exposure']:.2f} h: {r['rate']:.3g} [{r['ci95'][0]:.3g}, {r['ci95'][1]:.3g}]"


def sensor_text(sensor: dict) -> str:
    """A case's sensor in a few words: ``perfect``, or its noise stds, latency and estimator."""
    if not (sensor["position_noise_std_m"] or sensor["velocity_noise_std_m_s"] or sensor["latency_s"]):
        return "perfect"
    return (f"σp {sensor['position_noise_std_m']:g} m, σv {sensor['velocity_noise_std_m_s']:g} m/s, "
            f"{1000.0 * sensor['latency_s']:g} ms, {sensor['estimator']}")


def markdown(metrics: dict) -> str:
    """The report's text: one table of every case, the near misses, the failures with seeds."""
    c = metrics["config"]
    lines = [f"# Traffic campaign `{c['name']}`", "",
             f"Random traffic (`drake_ca.core.traffic.random_traffic`): {c['uavs']} UAVs per flight, each flying "
             f"{c['flight_time_s']:g} s at the cruise speed, origins and destinations in a box of uavs / density; "
             "the model's protocol and detection range per case (levels and decide-once at the model's largest R_req, "
             "the hedge at its any-peer R_req; hedge_traffic is the hedge with the threats after the first), "
             "each case's sensor of every peer (perfect unless the table says; noise per axis, altitude and climb "
             "rate too, checked at its 10 ms reports); ORCA n-body on pd with perfect sensing, its neighbour "
             "distance the levels' range. "
             f"Flights: {metrics['flights']:,}; code {metrics['provenance']['code_version']}. "
             "A conflict pair (straight lines closer than d_col) is counted when it starts outside the detection range "
             "and one of its UAVs is equipped. Intervals: 95 % Clopper-Pearson per conflict pair (the pairs of one "
             "flight taken as independent), Garwood per UAV flight hour.", "",
             "| case | protocol (range, m; sensor) | density (UAVs/km²) | straight UAVs | flights | UAV h | conflicts per UAV-min (closed form) | "
             "P(collision) per conflict pair | collisions per UAV flight hour | induced | alerts per UAV h | "
             "extra path (m) | climb / descent (m) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for m in metrics["cases"]:
        lines.append(
            f"| {m['family']} ({m['driver']}) | {m['protocol']} ({m['detection_range_m']:.4g}; {sensor_text(m['sensor'])}) | {m['density_per_km2']:g} | {m['straight_uavs']} | {m['flights']} | "
            f"{m['uav_flight_hours']:.2f} | {m['conflicts_per_uav_minute']:.2f} ({m['conflicts_per_uav_minute_closed_form']:.2f}) | "
            f"{_ci(m)} | {_rate(m)} | {m['induced_collisions']} | {m['alerts_per_uav_hour']:.0f} | "
            f"{m['extra_path_m']:.2f} | {m['max_climb_m']:.1f} / {m['max_descent_m']:.1f} |")
    lines += ["", "## Near misses (counted conflict pairs)", "",
              "| case | density | min (m) | 1 % / 5 % / 50 % quantile (m) | share below 2 / 3 / 5 m | "
              "unequipped conflicts (collided) | started inside range (collided) |", "|---|---|---|---|---|---|---|"]
    for m in metrics["cases"]:
        nm = m["near_miss"]
        q = nm["quantiles_m"]
        s = nm["share_below_m"]
        lines.append(
            f"| {m['family']} | {m['density_per_km2']:g} | {nm['min_m'] if nm['min_m'] is None else round(nm['min_m'], 3)} | "
            + (f"{q['0.01']:.2f} / {q['0.05']:.2f} / {q['0.5']:.2f} | {s['2']:.3f} / {s['3']:.3f} / {s['5']:.3f}" if q else "- | -")
            + f" | {m['unequipped_conflict_pairs']} ({m['unequipped_collisions']}) | "
              f"{m['inside_range_conflict_pairs']} ({m['inside_range_collisions']}) |")
    lines += ["", "## Flights with a collision (worst first, up to ten per case)", ""]
    any_failure = False
    for m in metrics["cases"]:
        for f in m["failures"]:
            any_failure = True
            lines.append(f"- {m['case']}: seed `{f['seed']}` (sample {f['sample']}), {f['conflict_collisions']} conflict "
                         f"and {f['induced_collisions']} induced collisions, closest conflict pair "
                         f"{f['min_conflict_separation_m'] if f['min_conflict_separation_m'] is None else round(f['min_conflict_separation_m'], 3)} m, worst pair {f['worst_pair']}")
    if not any_failure:
        lines.append("None.")
    return "\n".join(lines) + "\n"


def write_traffic_report(out, *, report_dir=None) -> dict:
    """Write ``report.json`` and ``report.md`` of a traffic campaign into ``report_dir`` (default ``out``)."""
    out = Path(out)
    dest = Path(report_dir) if report_dir is not None else out
    metrics = json_safe(traffic_metrics(out))
    write_json_atomic(dest / "report.json", metrics)
    write_text_atomic(dest / "report.md", markdown(metrics))
    return {"report": str(dest / "report.json"), "markdown": str(dest / "report.md"), "figures": [],
            "kind": "traffic", "flights": metrics["flights"], "groups": len(metrics["cases"])}


__all__ = ["SENSOR_DEFAULTS", "case_metrics", "markdown", "sensor_text", "traffic_metrics", "write_traffic_report"]
