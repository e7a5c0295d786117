"""``drake-ca demo``: the README's main job on the committed defaults.

Loads the committed network (``training/models/agent_best.json``, or ``--policy``) and the
``"default"`` flyability veto of its maneuver family (the rotor-thrust predicate), finds the
model's r* at 10 and 180 deg (geometric search with that veto, as in training) and, when the
file records one, its advertised required range R_req (:mod:`drake_ca.core.required_range`),
flies both encounters in Drake at R_req (at r* for a file without R_req), prints a short table
(angle, decision, r*, R_req, geometric d_min at r*, Drake minimum separation, collided) and writes
the meshcat replays (``replay_10deg.html``, ``replay_180deg.html``), the flown paths
(``trajectory_*.csv``), their figure (``trajectories.png``: altitude against along-track
distance for a vertical model, a top view for a lateral one) and ``demo.json`` to the output
folder. A second table and figure (``ranges.png``) set the model's r* and R_req beside the
vehicle's physical limit and ORCA over the approach angle (:mod:`drake_ca.evaluation.demo_ranges`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drake_ca.core.atomic import savefig_atomic, write_json_atomic
from drake_ca.core.config import STRATEGIES
from drake_ca.core.detection import detection_ranges
from drake_ca.core.encounter import standard_encounter
from drake_ca.core.family import family_of
from drake_ca.core.sensing import COORDINATION
from drake_ca.evaluation.demo_ranges import (
    CURVE_ANGLES_DEG,
    comparison_rows,
    format_rows,
    model_ranges,
    plot_ranges,
)
from drake_ca.evaluation.figures import plot_trajectories, read_trajectory
from drake_ca.evaluation.generalisation import load_policy
from drake_ca.evaluation.required_range import load_required_range
from drake_ca.flyability.spec import load_flyability
from drake_ca.sim.simulation import simulate

DEMO_ANGLES_DEG = (10.0, 180.0)


def model_encounters(policy_path, out: Path, angles=DEMO_ANGLES_DEG) -> tuple[list[dict], list[str], str, dict]:
    """The model's r* and decision at ``angles``, the Drake encounters flown there, and the
    model's r* and R_req at :data:`~drake_ca.evaluation.demo_ranges.CURVE_ANGLES_DEG`.

    Returns:
        ``(rows, files written, policy path, ranges)``.
    """

    batch, _genome, _doc, config, path = load_policy(policy_path)
    angles = np.asarray(angles, dtype=float)
    flyability = load_flyability("default", encounter=config)
    res = detection_ranges(batch, angles, config=config, flyability=flyability)
    required = load_required_range(path)
    closing = np.linalg.norm(standard_encounter(angles, 10.0, speed_m_s=config.speed_m_s).v_b
                             - standard_encounter(angles, 10.0, speed_m_s=config.speed_m_s).v_a, axis=-1)
    rows, files, trajectories = [], [], {}
    for i, a in enumerate(angles):
        r_star = float(res.r_star_m[0, i])
        r_req = None if required is None else float(required.r_req_m(a, closing[i]))
        row = {"angle_deg": float(a), "strategy": STRATEGIES[int(res.strategy[0, i])],
               "magnitude": float(res.magnitude[0, i]), "r_star_m": r_star, "r_req_m": r_req,
               "flown_range_m": r_star if r_req is None else r_req,
               "feasible": bool(res.feasible[0, i]), "geometric_d_min_m": float(res.d_min_m[0, i]),
               "drake_min_sep_m": None, "collided": None}
        if row["feasible"]:
            tag = f"{a:g}deg"
            html, log = out / f"replay_{tag}.html", out / f"trajectory_{tag}.csv"
            sim = simulate(angle_deg=float(a), range_m=row["flown_range_m"], policy=str(path), encounter_config=config,
                           html=html, log_csv=log)
            row.update(drake_min_sep_m=float(sim.min_separation_m), collided=bool(sim.collided),
                       drake_wall_time_s=float(sim.wall_time_s))
            files += [str(html), str(log)]
            trajectories[float(a)] = read_trajectory(log)
        rows.append(row)
    if trajectories:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, len(trajectories), figsize=(6 * len(trajectories), 5), squeeze=False)
        plot_trajectories(trajectories, axes=axes[0], vertical=family_of(config).dimensions == 3)
        fig.tight_layout()
        files.append(str(savefig_atomic(fig, out / "trajectories.png", dpi=120)))
        plt.close(fig)
    any_peer = {source: table for source in COORDINATION
                if (table := load_required_range(path, peers="any", coordination=source)) is not None}
    ranges = model_ranges(CURVE_ANGLES_DEG, batch=batch, config=config, flyability=flyability, required=required,
                          any_peer=any_peer)
    files.append(str(plot_ranges(ranges, out / "ranges.png", r_max_m=config.r_max_m)))
    return rows, files, str(path), ranges


def run_demo(out_dir, *, seed: int = 0, policy=None) -> dict:
    """Compute the demo's results and write its files under ``out_dir``.

    Returns:
        The ``demo.json`` payload: ``policy``, ``encounters`` (one row per flown angle),
        ``ranges`` (r*, R_req, the physical limit and ORCA at seven angles, m), ``files`` and
        ``wall_time_s``.
    """
    import time

    del seed  # everything here is deterministic
    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    encounters, files, policy_path, ranges = model_encounters(policy, out)
    payload = {
        "policy": policy_path,
        "encounters": encounters,
        "ranges": comparison_rows(ranges),
        "files": [*files, str(out / "demo.json")],
    }
    payload["wall_time_s"] = time.perf_counter() - t0
    write_json_atomic(out / "demo.json", payload)
    return payload


UNITS = {"sc": "m/s", "dc": "deg", "sc+dc": "m/s", "vc": "g"}
"""The unit of each strategy's magnitude (``vc``: the step profile's push)."""


def format_encounters(rows) -> list[str]:
    lines = [f"{'angle':>6} {'decision':>14} {'r*_m':>8} {'R_req_m':>8} {'geo_dmin':>9} {'drake_sep':>9} "
             f"{'collided':>8}"]
    for r in rows:
        sep = "-" if r["drake_min_sep_m"] is None else f"{r['drake_min_sep_m']:.3f}"
        col = "-" if r["collided"] is None else ("YES" if r["collided"] else "no")
        req = "-" if r.get("r_req_m") is None else f"{r['r_req_m']:.3f}"
        decision = f"{r['strategy']} {r['magnitude']:.2f} {UNITS[r['strategy']]}"
        lines.append(f"{r['angle_deg']:6.0f} {decision:>14} {r['r_star_m']:8.3f} {req:>8} "
                     f"{r['geometric_d_min_m']:9.3f} {sep:>9} {col:>8}")
    return lines


def format_demo(payload: dict) -> str:
    """The demo's printed report: the flown encounters, then the range comparison."""
    at = "its required range R_req" if any(e.get("r_req_m") is not None for e in payload["encounters"]) \
        else "its detection range r*"
    lines = [f"Model {payload['policy']} in Drake at {at} (d_col = 1.42 m)"]
    lines += format_encounters(payload["encounters"])
    lines.append("")
    lines.append("Detection range (m): the model's r*, its R_req against a cooperating twin and against any "
                 "peer (twin, straight, ORCA; per coordination source), the vehicle's physical limit, ORCA in "
                 "Drake (limit and ORCA: committed measurements)")
    lines += format_rows(payload["ranges"])
    lines.append(f"wrote {len(payload['files'])} files to {Path(payload['files'][-1]).parent} "
                 f"in {payload['wall_time_s']:.1f} s")
    return "\n".join(lines)


__all__ = ["run_demo"]
