"""The report's section on cases of two vehicle presets (``vehicle_a`` / ``vehicle_b``).

:func:`pairing_metrics` breaks one group (a case and a policy) down by the unordered pairing of
presets its encounters drew: conflicts, collisions among them with a 95 % Clopper-Pearson
interval, and the closest pass as a fraction of the pair's d_col (each pair its own, from both
airframes). :func:`vehicles_section` is the markdown of every group that has vehicles.
"""

from __future__ import annotations

import numpy as np

from drake_ca.evaluation.campaign.stats import clopper_pearson


def pairing_metrics(cols: dict, mask: np.ndarray) -> list[dict] | None:
    """Per pairing of the group ``mask`` (None: the campaign has no vehicle columns, or the group
    names no vehicles), in the order the pairings first appear."""
    if "vehicle_a" not in cols or not any(cols["vehicle_a"][mask]):
        return None
    a, b = cols["vehicle_a"][mask], cols["vehicle_b"][mask]
    keys = np.array([" + ".join(sorted((x, y))) for x, y in zip(a, b, strict=True)])
    conflict = cols["conflict"][mask].astype(bool)
    collided = cols["collided"][mask].astype(bool)
    ratio = cols["min_separation_m"][mask].astype(float) / cols["collision_distance_m"][mask].astype(float)
    out = []
    for key in dict.fromkeys(keys.tolist()):
        here = keys == key
        n, k = int(np.sum(here & conflict)), int(np.sum(here & conflict & collided))
        lo, hi = clopper_pearson(k, n) if n else (float("nan"), float("nan"))
        out.append({"pairing": key, "encounters": int(here.sum()), "conflicts": n, "collisions": k,
                    "p_ci95": [lo, hi], "closest_over_d_col": float(np.min(ratio[here]))})
    return out


def vehicles_section(groups: list[dict]) -> list[str]:
    """Markdown: per group with vehicles, its pairings (the fewest-conflict pairings last)."""
    with_vehicles = [g for g in groups if g.get("pairings")]
    if not with_vehicles:
        return []
    lines = ["", "## Vehicles", "",
             "Cases of two presets, each flying its own model; the pair collides below the mean of the two "
             "airframes' d_col. Per pairing: collisions among conflicts [95% CP], and the closest pass over the "
             "pair's d_col.", ""]
    for g in with_vehicles:
        f = g["factors"]
        lines += [f"**{g['case']}, {g['policy']}** (vehicle_a `{f.get('vehicle_a')}`, vehicle_b "
                  f"`{f.get('vehicle_b')}`, ranges `{f.get('vehicle_range')}`, peer `{f.get('peer')}`"
                  + (f", speed order {f['speed_order_ratio']:g}x" if f.get("speed_order_ratio") else "") + "):", "",
                  "| pairing | encounters | collisions in conflicts [95% CP] | closest pass / d_col |",
                  "|---|---|---|---|"]
        for p in sorted(g["pairings"], key=lambda p: -p["conflicts"]):
            lo, hi = p["p_ci95"]  # None (JSON's NaN) for a pairing without conflicts
            ci = "" if lo is None else f" [{lo:.4f}, {hi:.4f}]"
            lines.append(f"| {p['pairing']} | {p['encounters']} | {p['collisions']} in {p['conflicts']}{ci} "
                         f"| {p['closest_over_d_col']:.3f} |")
        lines.append("")
    return lines


__all__ = ["pairing_metrics", "vehicles_section"]
