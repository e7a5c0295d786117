"""Campaign metrics, figures and the report (``drake-ca campaign report DIR``).

Per (case, policy), over the case's encounters (weighted by the stored importance weights
when any is not 1):

* ``p_collision`` with its 95 % Clopper-Pearson interval (``scipy.stats.binomtest(k, n)
  .proportion_ci(method="exact")``; with 0 collisions the upper end is the exact bound). With
  weights: the weighted proportion, and the interval of the Kish effective sample size
  n_eff = (sum w)^2 / sum w^2 with k = p n_eff (both rounded; an approximation, stated);
* the same over conflicts and over near-miss non-conflicts (collisions induced by maneuvers);
* ``risk_ratio`` = P(collision) / P(collision, no avoidance) over the same samples, with a
  paired percentile bootstrap interval (2000 resamples of the sample indices, seed 0) and the
  ratio of the Clopper-Pearson upper end to the unmitigated P;
* ``incoherent_rate``: cooperative encounters with a decision on either UAV whose decisions
  were not coherent (no complementary roles, different strategies, or one UAV did not decide);
  its parts ``one_decided_rate`` (of the same encounters, one UAV decided and the other did
  not) and ``role_disagreement_rate`` (of the encounters where both decided and maneuvered,
  the decisions were not complementary: the roles disagree); and split by the encounter,
  ``incoherent_conflict_rate`` (the same over conflicts only) and ``incoherent_near_miss_rate``
  (the same over near-miss non-conflicts);
* ``unnecessary_maneuver_rate``: non-conflicts on which a UAV maneuvered;
* ``no_decision_rate``: conflicts on which neither UAV decided;
* minimum-separation quantiles;
* with the monitor (column ``monitor_actions_a``/``_b``; files written before it lack it):
  ``monitor_action_rate``, encounters on which either UAV's monitor commanded an escape, and
  ``monitor_actions``, their total count.

R_req (``detection = "r_req"``): the report says which cases use the model file's R_req and
adds a section with, per such case and policy, P(collision) [95 % CP], the effective n with
importance weights, the rates above and the mean detection range (the R_req flown).

Range needed: in every sweep that varies ``range_multiple``, per setting of its other varied
factors (the noise level), the smallest tested multiple from which on the upper end of
P(collision) of the model stays <= 1e-3 (None when no tested multiple reaches it).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from drake_ca.core.atomic import savefig_atomic, write_json_atomic, write_text_atomic
from drake_ca.evaluation.campaign.runner import code_version, read_results
from drake_ca.evaluation.campaign.stats import clopper_pearson, json_safe, proportion
from drake_ca.evaluation.campaign.vehicle_report import pairing_metrics, vehicles_section

TARGET_P = 1e-3
BOOTSTRAP = 2000


def _columns(table) -> dict:
    return {name: np.array(table.column(name).to_pylist(), dtype=object) for name in table.column_names}


def _f(x) -> np.ndarray:
    return np.array([math.nan if v is None else v for v in x], dtype=float)


def _b(x) -> np.ndarray:
    return np.array([bool(v) for v in x], dtype=bool)


def risk_ratio(coll: np.ndarray, base: np.ndarray, weights: np.ndarray, seed: int = 0) -> dict:
    """P(coll) / P(coll | no avoidance), paired bootstrap over the samples."""
    w = weights

    def ratio(c, b, ww):
        pb = np.sum(ww * b) / np.sum(ww)
        return np.nan if pb == 0 else (np.sum(ww * c) / np.sum(ww)) / pb

    rr = ratio(coll, base, w)
    rng = np.random.default_rng(seed)
    n = coll.size
    boots = np.empty(BOOTSTRAP)
    for i in range(BOOTSTRAP):
        j = rng.integers(0, n, n)
        boots[i] = ratio(coll[j], base[j], w[j])
    boots = boots[np.isfinite(boots)]
    p_base = float(np.sum(w * base) / np.sum(w))
    upper = proportion(coll, w)["ci95"][1]
    return {"risk_ratio": None if not np.isfinite(rr) else float(rr),
            "ci95": [float(np.quantile(boots, 0.025)), float(np.quantile(boots, 0.975))] if boots.size else [None, None],
            "p_unmitigated": p_base,
            "upper_bound_ratio": None if p_base == 0 else float(upper / p_base)}


def group_metrics(cols: dict, mask: np.ndarray, base_mask: np.ndarray | None) -> dict:
    coll = _b(cols["collided"][mask])
    w = _f(cols["weight"][mask])
    conflict = _b(cols["conflict"][mask])
    sep = _f(cols["min_separation_m"][mask])
    out = {"encounters": int(mask.sum()), "p_collision": proportion(coll, w),
           "p_collision_conflicts": proportion(coll[conflict], w[conflict]),
           "p_collision_non_conflicts": proportion(coll[~conflict], w[~conflict]),
           "min_separation_m": {q: float(np.quantile(sep, float(q))) for q in ("0.001", "0.01", "0.05", "0.5")}
           if sep.size else {}, "min_separation_min_m": float(sep.min()) if sep.size else None,
           "wall_time_mean_s": float(np.mean(_f(cols["wall_time_s"][mask]))) if mask.any() else None}
    if "detection_range_m" in cols and mask.any():
        out["detection_range_mean_m"] = float(np.mean(_f(cols["detection_range_m"][mask])))
    if "monitor_actions_a" in cols and mask.any():
        acts = (np.array([int(v or 0) for v in cols["monitor_actions_a"][mask]])
                + np.array([int(v or 0) for v in cols["monitor_actions_b"][mask]]))
        out["monitor_action_rate"] = proportion(acts > 0, w)
        out["monitor_actions"] = int(acts.sum())
    policy = cols["policy"][mask][0] if mask.any() else None
    if policy in ("model", "offline"):
        decided = _b(cols["decided_a"][mask]) | _b(cols["decided_b"][mask])
        man = np.array([bool(v) for v in cols["maneuvered"][mask]])
        out["unnecessary_maneuver_rate"] = proportion(man[~conflict], w[~conflict])
        out["no_decision_rate"] = proportion(~decided[conflict], w[conflict])
        coop = cols["peer"][mask] == "cooperative"
        if coop.any():
            coh = np.array([v is True for v in cols["coherent"][mask]])
            sel = coop & decided
            out["incoherent_rate"] = proportion(~coh[sel], w[sel])
            # Split by conflict: a near miss has no collision course unless a maneuver makes
            # one, so the rate over conflicts is the safety-relevant one.
            out["incoherent_conflict_rate"] = proportion(~coh[sel & conflict], w[sel & conflict])
            out["incoherent_near_miss_rate"] = proportion(~coh[sel & ~conflict], w[sel & ~conflict])
            # Its two parts: one UAV decided and the other did not (its view read no conflict),
            # and both maneuvered but not complementarily (the roles disagree).
            da, db = _b(cols["decided_a"][mask]), _b(cols["decided_b"][mask])
            both = sel & da & db & _b(cols["active_a"][mask]) & _b(cols["active_b"][mask])
            out["one_decided_rate"] = proportion((da != db)[sel], w[sel])
            out["role_disagreement_rate"] = proportion(~coh[both], w[both])
    if base_mask is not None and base_mask.any():
        s_pol = {int(s): i for i, s in enumerate(cols["sample"][mask])}
        s_base = {int(s): i for i, s in enumerate(cols["sample"][base_mask])}
        common = sorted(set(s_pol) & set(s_base))
        if common:
            cp = coll[[s_pol[s] for s in common]]
            cb = _b(cols["collided"][base_mask])[[s_base[s] for s in common]]
            out["risk_ratio"] = risk_ratio(cp, cb, w[[s_pol[s] for s in common]])
    return out


def failing_seeds(cols: dict, mask: np.ndarray, limit: int = 10) -> list[dict]:
    """The collisions of a group, worst first (seed, angle, range, decisions)."""
    idx = np.flatnonzero(mask & _b(cols["collided"]))
    idx = idx[np.argsort(_f(cols["min_separation_m"][idx]))][:limit]
    keys = ("seed", "sample", "angle_deg", "conflict", "miss_distance_m", "detection_range_m",
            "min_separation_m", "strategy_a", "strategy_b", "is_reference_a", "is_reference_b",
            "time_s_a", "time_s_b", "coherent")
    return [{k: (v.item() if isinstance(v, np.generic) else v) for k, v in
             ((k, cols[k][i]) for k in keys)} for i in idx]


def campaign_metrics(out) -> dict:
    """All metrics of a campaign folder (see the module docstring)."""
    out = Path(out)
    meta = json.loads((out / "campaign.json").read_text())
    table = read_results(out)
    if table.num_rows == 0:
        raise ValueError(f"campaign folder {str(out)!r} holds no results")
    cols = _columns(table)
    groups = []
    cases = list(dict.fromkeys(cols["case"].tolist()))
    for case in cases:
        in_case = cols["case"] == case
        base = in_case & (cols["policy"] == "none")
        for policy in dict.fromkeys(cols["policy"][in_case].tolist()):
            mask = in_case & (cols["policy"] == policy)
            first = np.flatnonzero(mask)[0]
            factors = {k: (cols[k][first].item() if isinstance(cols[k][first], np.generic) else cols[k][first])
                       for k in ("position_noise_std_m", "velocity_noise_std_m_s", "latency_s",
                                 "position_bias_std_m", "velocity_bias_std_m_s",
                                 "dropout_probability", "speed_mismatch", "peer", "detection",
                                 "range_multiple")}
            # factors recorded after the committed campaign: only when they are not the default
            for k, default in (("estimator", "none"), ("monitor", False)):
                if k in cols and cols[k][first] not in (None, default):
                    factors[k] = cols[k][first]
            if "world_heading_deg" in cols and any(_f(cols["world_heading_deg"][mask]) != 0.0):
                factors["world_heading"] = True
            if "world_mirror" in cols and _b(cols["world_mirror"][mask]).any():
                factors["world_mirror"] = True
            if "vehicle_a" in cols and cols["vehicle_a"][first]:  # two presets: the draw's names
                factors.update({k: ("mixed" if len(set(cols[k][mask].tolist())) > 1 else cols[k][first])
                                for k in ("vehicle_a", "vehicle_b")})
                if "vehicle_range" in cols:
                    factors["vehicle_range"] = cols["vehicle_range"][first]
                if "speed_order_ratio" in cols and float(cols["speed_order_ratio"][first]):
                    factors["speed_order_ratio"] = float(cols["speed_order_ratio"][first])
            if "alert_reports" in cols and int(cols["alert_reports"][first]) > 1:
                factors["alert_reports"] = int(cols["alert_reports"][first])
            row = {"case": case, "sweep": cols["sweep"][first], "policy": policy,
                   "factors": factors,
                   "controller": cols["controller"][first]}
            row.update(group_metrics(cols, mask, base if policy != "none" else None))
            if policy != "none":
                row["collision_seeds"] = failing_seeds(cols, mask)
            pairings = pairing_metrics(cols, mask)
            if pairings is not None:
                row["pairings"] = pairings
            groups.append(row)
    return {"groups": groups, "range_needed": range_needed(groups, meta),
            "campaign": meta, "report_code_version": code_version(), "encounter_rows": int(table.num_rows)}


def range_needed(groups: list[dict], meta: dict) -> list[dict]:
    """Smallest tested range multiple keeping the upper bound <= 1e-3, per noise level."""
    sweeps = {s["name"]: s for s in meta["config"]["sweeps"]}
    out = []
    for name, sweep in sweeps.items():
        if "range_multiple" not in sweep.get("vary", {}):
            continue
        others = [k for k in sweep["vary"] if k != "range_multiple"]
        levels: dict = {}
        for g in groups:
            if g["sweep"] != name or g["policy"] != "model":
                continue
            level = tuple((k, g["factors"][k]) for k in others)
            levels.setdefault(level, []).append(g)
        for level, rows in levels.items():
            rows.sort(key=lambda g: g["factors"]["range_multiple"])
            needed = None
            for i in range(len(rows)):
                if all(r["p_collision"]["ci95"][1] <= TARGET_P for r in rows[i:]):
                    needed = rows[i]["factors"]["range_multiple"]
                    break
            out.append({"sweep": name, "level": dict(level), "range_multiple_needed": needed,
                        "tested": [{"range_multiple": r["factors"]["range_multiple"],
                                    "p": r["p_collision"]["p"], "upper": r["p_collision"]["ci95"][1],
                                    "n": r["p_collision"]["n"]} for r in rows]})
    return out


def _err(p):
    lo, hi = p["ci95"]
    return p["p"], p["p"] - lo, hi - p["p"]


def figures(metrics: dict, out: Path) -> list[str]:
    """P(collision) vs detection range per noise level, vs each factor, model beside ORCA."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    groups = metrics["groups"]
    if metrics["range_needed"]:
        fig, ax = plt.subplots(figsize=(6.5, 4.2))
        for level in metrics["range_needed"]:
            xs = [t["range_multiple"] for t in level["tested"]]
            ps = [t["p"] for t in level["tested"]]
            ups = [t["upper"] for t in level["tested"]]
            label = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in level["level"].items()) or level["sweep"]
            line, = ax.plot(xs, [max(p, 1e-5) for p in ps], "o-", label=label)
            ax.plot(xs, ups, "v--", color=line.get_color(), alpha=0.6)
        ax.axhline(TARGET_P, color="k", lw=0.8, ls=":")
        ax.set_yscale("log")
        ax.set_xlabel("detection range / model r*(theta)")
        ax.set_ylabel("P(collision) (dashed: 95% upper bound)")
        ax.set_title("Model: P(collision) vs detection range")
        ax.legend(fontsize=7)
        fig.tight_layout()
        files.append(str(savefig_atomic(fig, out / "p_vs_range.png", dpi=120)))
        plt.close(fig)
    one_factor = {}
    for g in groups:
        if g["policy"] != "model":
            continue
        varied = [k for k in g["factors"] if "," + k + "=" in g["case"]]
        if len(varied) == 1 and varied[0] != "range_multiple":
            one_factor.setdefault(varied[0], []).append(g)
    if one_factor:
        fig, axes = plt.subplots(1, len(one_factor), figsize=(3.2 * len(one_factor), 3.4), squeeze=False)
        for ax, (factor, rows) in zip(axes[0], one_factor.items(), strict=True):
            labels = [str(r["factors"][factor]) for r in rows]
            vals = [_err(r["p_collision"]) for r in rows]
            ax.errorbar(range(len(rows)), [v[0] for v in vals], yerr=[[v[1] for v in vals], [v[2] for v in vals]],
                        fmt="o", capsize=3)
            ax.set_xticks(range(len(rows)), labels, rotation=30, fontsize=7)
            ax.set_title(factor, fontsize=8)
            ax.set_ylim(bottom=0)
        axes[0][0].set_ylabel("P(collision), 95% CI")
        fig.suptitle("Model: P(collision) per factor (others nominal)", fontsize=9)
        fig.tight_layout()
        files.append(str(savefig_atomic(fig, out / "p_vs_factors.png", dpi=120)))
        plt.close(fig)
    compare = [g for g in groups if g["policy"] in ("model", "orca", "offline", "none")]
    cases = [c for c in dict.fromkeys(g["case"] for g in compare)
             if sum(1 for g in compare if g["case"] == c) > 1]
    if cases:
        fig, ax = plt.subplots(figsize=(max(5.0, 1.6 * len(cases)), 3.6))
        policies = ["model", "offline", "orca", "none"]
        width = 0.2
        for j, pol in enumerate(policies):
            xs, ys, lo, hi = [], [], [], []
            for i, c in enumerate(cases):
                g = next((g for g in compare if g["case"] == c and g["policy"] == pol), None)
                if g is None:
                    continue
                p, a, b = _err(g["p_collision"])
                xs.append(i + (j - 1.5) * width)
                ys.append(p)
                lo.append(a)
                hi.append(b)
            if xs:
                ax.bar(xs, ys, width, yerr=[lo, hi], capsize=2, label=pol)
        ax.set_xticks(range(len(cases)), [c.replace(",", "\n") for c in cases], fontsize=7)
        ax.set_ylabel("P(collision), 95% CI")
        ax.set_title("Model beside ORCA, the offline optimum and no avoidance")
        ax.legend(fontsize=7)
        fig.tight_layout()
        files.append(str(savefig_atomic(fig, out / "model_vs_orca.png", dpi=120)))
        plt.close(fig)
    return files


def _pct(p: dict | None) -> str:
    if not p or p.get("p") is None:
        return "n/a"
    lo, hi = p["ci95"]
    return f"{p['p']:.4f} [{lo:.4f}, {hi:.4f}] (n={p['n']})"


def markdown(metrics: dict, files: list[str]) -> str:
    prov = metrics["campaign"]["provenance"]
    lines = [f"# Campaign report: {metrics['campaign']['config'].get('name', '')}", "",
             f"Produced by: config sha256 `{prov['config_sha256'][:16]}`, controller `{prov['controller']}`, "
             f"model `{prov['model']}` (sha256 `{(prov['model_sha256'] or '')[:16]}`), flyability "
             f"`{prov.get('flyability', 'default')}` (dc `{(prov['flyability_sha256']['dc'] or '')[:12]}` "
             f"sc `{(prov['flyability_sha256']['sc'] or '')[:12]}`), "
             f"code `{prov['code_version']}` (report `{metrics['report_code_version']}`). "
             f"{metrics['encounter_rows']} encounter rows.", "",
             "| case | policy | P(collision) [95% CP] | conflicts | non-conflicts | risk ratio [bootstrap 95%] | incoherent | unnecessary maneuvers | no decision | min sep 1% (m) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for g in metrics["groups"]:
        rr = g.get("risk_ratio")
        rr_s = "n/a" if not rr or rr["risk_ratio"] is None else f"{rr['risk_ratio']:.3f} [{rr['ci95'][0]:.3f}, {rr['ci95'][1]:.3f}]"
        lines.append(f"| {g['case']} | {g['policy']} | {_pct(g['p_collision'])} | {_pct(g['p_collision_conflicts'])} | "
                     f"{_pct(g['p_collision_non_conflicts'])} | {rr_s} | {_pct(g.get('incoherent_rate'))} | "
                     f"{_pct(g.get('unnecessary_maneuver_rate'))} | {_pct(g.get('no_decision_rate'))} | "
                     f"{g['min_separation_m'].get('0.01', math.nan):.3f} |")
    r_req = [g for g in metrics["groups"] if g["factors"].get("detection") == "r_req"]
    if r_req:
        lines += r_req_section(r_req)
    lines += vehicles_section(metrics["groups"])
    if metrics["range_needed"]:
        lines += ["", "## Detection range needed for an upper bound of P(collision) <= 1e-3", "",
                  "| sweep | noise level | range multiple needed | tested (multiple: P, upper, n) |", "|---|---|---|---|"]
        for r in metrics["range_needed"]:
            tested = "; ".join(f"{t['range_multiple']:g}: {t['p']:.4f}, {t['upper']:.4f}, {t['n']}" for t in r["tested"])
            lines.append(f"| {r['sweep']} | {r['level']} | {r['range_multiple_needed']} | {tested} |")
    lines += ["", "## Collisions of the model (worst first; seeds reproduce them)", ""]
    for g in metrics["groups"]:
        if g["policy"] == "model" and g.get("collision_seeds"):
            lines.append(f"- {g['case']}: " + "; ".join(
                f"seed {s['seed']} angle {s['angle_deg']:.1f} deg, r {s['detection_range_m']:.2f} m, "
                f"sep {s['min_separation_m']:.3f} m, {s['strategy_a']}/{s['strategy_b']}, coherent {s['coherent']}"
                for s in g["collision_seeds"][:5]))
    lines += ["", "Figures: " + ", ".join(f"`{Path(f).name}`" for f in files), ""]
    return "\n".join(lines)


def r_req_section(groups: list[dict]) -> list[str]:
    """The markdown section of the cases flown at the model file's R_req."""
    cases = ", ".join(dict.fromkeys(g["case"] for g in groups if "vehicle_a" not in g["factors"]))
    pairs = ", ".join(dict.fromkeys(g["case"] for g in groups if "vehicle_a" in g["factors"]))
    text = (f"Cases {cases} detect at the model file's R_req (its `required_range` section: time to go "
            "at the sampled angle x the sampled closing speed; the detection range column holds it)." if cases else "")
    if pairs:
        text += (f"{' ' if text else ''}Cases {pairs} detect at their pair's R_req: the tables of the two presets "
                 "their `vehicle_range` names, at the sampled angle x the sampled closing speed.")
    lines = ["", "## Detection at R_req", "", text, "",
             "| case | policy | P(collision) [95% CP] | n_eff | incoherent | incoherent (conflicts) "
             "| of which one decided | roles disagree (both maneuver) | monitor actions (encounters, total) "
             "| unnecessary maneuvers (near misses) | no decision (conflicts) | mean R_req (m) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for g in groups:
        p = g["p_collision"]
        n_eff = f"{p['n_eff']:.0f}" if p.get("n_eff") is not None else f"{p['n']} (unweighted)"
        mon = g.get("monitor_action_rate")
        mon_s = "n/a" if mon is None else f"{_pct(mon)}, {g.get('monitor_actions', 0)}"
        mean_r = g.get("detection_range_mean_m")
        lines.append(f"| {g['case']} | {g['policy']} | {_pct(p)} | {n_eff} | {_pct(g.get('incoherent_rate'))} | "
                     f"{_pct(g.get('incoherent_conflict_rate'))} | {_pct(g.get('one_decided_rate'))} | {_pct(g.get('role_disagreement_rate'))} | {mon_s} | {_pct(g.get('unnecessary_maneuver_rate'))} | {_pct(g.get('no_decision_rate'))} | "
                     f"{'n/a' if mean_r is None else f'{mean_r:.2f}'} |")
    return lines


def write_report(out, *, report_dir=None) -> dict:
    """Compute the metrics, write ``report.json``, ``report.md`` and the figures into
    ``report_dir`` (default: the campaign folder); returns the summary."""
    out = Path(out)
    if not (out / "campaign.json").is_file():
        raise ValueError(f"campaign folder {str(out)!r} has no campaign.json")
    dest = Path(report_dir) if report_dir is not None else out
    metrics = json_safe(campaign_metrics(out))
    files = figures(metrics, dest)
    metrics["figures"] = files
    write_json_atomic(dest / "report.json", metrics)
    write_text_atomic(dest / "report.md", markdown(metrics, files))
    return {"report": str(dest / "report.json"), "markdown": str(dest / "report.md"), "figures": files,
            "groups": len(metrics["groups"]), "range_needed": metrics["range_needed"]}


__all__ = ["campaign_metrics", "clopper_pearson", "proportion", "risk_ratio", "write_report"]  # the intervals re-exported from stats
