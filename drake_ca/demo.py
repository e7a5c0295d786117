"""``drake-ca demo``: the README's main job on the committed defaults."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drake_ca.atomic import savefig_atomic, write_json_atomic
from drake_ca.cli_util import emit
from drake_ca.config import TRAINING_ANGLES_DEG, EncounterConfig
from drake_ca.detection import SearchConfig, detection_ranges
from drake_ca.policy import DC, SC, FixedManeuver

FIXED_MANEUVERS = ((DC, 30.0), (DC, 15.0), (SC, 5.0), (SC, 2.5))
"""The fixed maneuvers whose detection ranges the demo tabulates."""


def fixed_maneuver_table(angles, *, config: EncounterConfig, search: SearchConfig) -> dict:
    """r* (m) of each fixed maneuver at each angle, from the geometric model."""
    table = {}
    for strategy, magnitude in FIXED_MANEUVERS:
        res = detection_ranges(FixedManeuver(strategy, magnitude), angles, config=config, search=search)
        table[f"{'dc' if strategy == DC else 'sc'} {magnitude:g}"] = res.r_star_m[0]
    return table


def plot_fixed_table(angles, table: dict, path: Path, *, config: EncounterConfig) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for name, r in table.items():
        shown = np.where(r <= config.r_max_m, r, np.nan)
        ax.plot(angles, shown, marker="o", ms=3, label=name)
    ax.set_xlabel("approach angle (deg)")
    ax.set_ylabel("detection range r* (m)")
    ax.set_yscale("log")
    ax.set_title("Fixed maneuvers, geometric model (missing: no r <= r_max works)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    savefig_atomic(fig, path, dpi=120)
    plt.close(fig)
    return path


def run_demo(out_dir, *, seed: int = 0) -> dict:
    """Compute the demo's results and write its files under ``out_dir``."""
    del seed  # the geometric table is deterministic
    out = Path(out_dir)
    config = EncounterConfig()
    angles = TRAINING_ANGLES_DEG
    table = fixed_maneuver_table(angles, config=config, search=SearchConfig())
    figure = plot_fixed_table(angles, table, out / "fixed_maneuvers.png", config=config)
    payload = {
        "angles_deg": angles.tolist(),
        "r_star_m": {k: v.tolist() for k, v in table.items()},
        "files": [str(figure)],
    }
    write_json_atomic(out / "demo.json", payload)
    return payload


def format_demo(payload: dict) -> str:
    names = list(payload["r_star_m"])
    lines = ["Detection range r* (m) of fixed maneuvers (geometric model; 400 = penalty)"]
    lines.append(f"{'angle':>6} " + " ".join(f"{n:>9}" for n in names))
    for i, a in enumerate(payload["angles_deg"]):
        lines.append(f"{a:6.0f} " + " ".join(f"{payload['r_star_m'][n][i]:9.3f}" for n in names))
    lines.append("wrote: " + ", ".join(payload["files"]))
    return "\n".join(lines)


def _cmd_demo(args) -> None:
    payload = run_demo(args.out, seed=args.seed)
    emit(args, payload, format_demo(payload))


def add_demo_subcommands(sub) -> None:
    p = sub.add_parser("demo", help="the main job on the committed defaults")
    p.add_argument("--out", default="drake-ca-demo", help="output folder")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_demo)


__all__ = ["add_demo_subcommands", "run_demo"]
