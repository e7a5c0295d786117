"""The paper's result figures, drawn from the evaluation report's files (no simulation).

Every function takes plain data (the rows of ``evaluation.csv`` / ``evaluation.json``, a
trajectory CSV written by :func:`drake_ca.sim.simulation.write_log_csv`, a history CSV, a network
file), so the notebook and ``drake-ca evaluate`` draw the same pictures from the same files.

* :func:`plot_min_separation`: minimum separation over the test angles (paper figure 8):
  geometric d_min at r*, Drake's at r* and at 0.95 r*, and d_col.
* :func:`plot_r_star`: r* of the model vs the offline optimum over angle (paper figure 10),
  with ORCA's required detection range when given.
* :func:`plot_trajectories`: Drake flown paths beside the original straight lines (paper
  figure 9), one panel per angle: a top view for a lateral (sc/dc) flight; for a vertical
  (``vc``) flight, whose top view is two straight lines crossing, the side view of
  :func:`plot_side_views` (altitude against along-track distance) instead. Which one is
  chosen by :func:`altitude_varies` unless the caller says.
* :func:`write_report_figures`: all of them (plus convergence and topology) into a folder.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from drake_ca.core.atomic import savefig_atomic
from drake_ca.learning.plots import plot_convergence, plot_network

FIGURE_NAMES = {
    "min_separation": "min_separation.png",
    "r_star": "r_star_vs_offline.png",
    "trajectories": "trajectories_10_180.png",
    "convergence": "convergence.png",
    "network": "network.png",
}


ALTITUDE_PANEL_THRESHOLD_M = 0.25
"""Altitude range (m) above which a flight is drawn from the side (:func:`plot_side_views`):
above the lateral flights' tracking ripple (0.11 m on the committed pd model's head-on flight)."""


def _plt():
    import sys

    if "matplotlib.pyplot" not in sys.modules:  # headless unless a session chose a backend
        import matplotlib

        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _col(rows: Sequence[Mapping], key: str) -> np.ndarray:
    out = []
    for r in rows:
        v = r.get(key)
        out.append(np.nan if v in (None, "") else float(v))
    return np.array(out, dtype=float)


def read_rows(path) -> list[dict]:
    """Rows of a CSV file as dicts of strings."""
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def read_trajectory(path) -> dict:
    """A trajectory CSV (``t, a_x .. b_vz``) as ``{"t": (N,), "a": (N, 2), "b": (N, 2)}``
    with the velocities ``"va"``, ``"vb"`` and the altitudes ``"za"``, ``"zb"`` (N,)."""
    rows = read_rows(path)
    t = _col(rows, "t")
    return {"t": t, **{k: np.stack([_col(rows, f"{k}_x"), _col(rows, f"{k}_y")], axis=1) for k in ("a", "b")},
            **{f"v{k}": np.stack([_col(rows, f"{k}_vx"), _col(rows, f"{k}_vy")], axis=1) for k in ("a", "b")},
            **{f"z{k}": _col(rows, f"{k}_z") for k in ("a", "b")}}


def altitude_varies(trajectories: Mapping[float, Mapping]) -> bool:
    """True when any UAV's altitude spans more than :data:`ALTITUDE_PANEL_THRESHOLD_M`."""
    return any(np.ptp(np.asarray(tr[f"z{k}"], dtype=float)) > ALTITUDE_PANEL_THRESHOLD_M
               for tr in trajectories.values() for k in ("a", "b") if len(tr.get(f"z{k}", ())))


def closest_index(tr: Mapping) -> tuple[int, np.ndarray]:
    """Index of the smallest logged separation and the separations (m): horizontal, or 3-D
    when the two altitudes differ by more than :data:`ALTITUDE_PANEL_THRESHOLD_M`."""
    d = np.linalg.norm(np.asarray(tr["a"]) - np.asarray(tr["b"]), axis=1)
    za, zb = (np.asarray(tr.get(f"z{k}", ()), dtype=float) for k in ("a", "b"))
    if za.size == d.size and zb.size == d.size and np.ptp(za - zb) > ALTITUDE_PANEL_THRESHOLD_M:
        d = np.hypot(d, za - zb)
    return int(np.argmin(d)), d


def along_track_m(tr: Mapping, k: str, i: int) -> np.ndarray:
    """UAV ``k``'s horizontal distance (m) along its initial course, 0 at log index ``i``."""
    p, v0 = np.asarray(tr[k], dtype=float), np.asarray(tr[f"v{k}"], dtype=float)[0]
    return (p - p[i]) @ (v0 / np.linalg.norm(v0))


def plot_side_views(trajectories: Mapping[float, Mapping], *, axes):
    """Altitude of both UAVs against their along-track distance, one panel per angle.

    The side view of a vertical (``vc``) flight: each UAV's altitude z (m) against its distance
    along its own course (m), 0 where the logged separation is smallest, so both profiles meet
    the closest approach at 0; the dotted line is the cruise altitude flown without avoidance.
    """
    colours = {"a": "tab:blue", "b": "tab:red"}
    for ax, (angle, tr) in zip(axes, sorted(trajectories.items()), strict=False):
        i, d = closest_index(tr)
        ends = []
        for k in ("a", "b"):
            s, z = along_track_m(tr, k, i), np.asarray(tr[f"z{k}"], dtype=float)
            ax.plot(s, z, "-", color=colours[k], lw=1.6, label=f"UAV {k.upper()} flown (Drake)")
            ends.append(z[i])
        for n, z0 in enumerate(sorted({float(tr["za"][0]), float(tr["zb"][0])})):
            ax.axhline(z0, color="grey", ls=":", lw=1, label=None if n else "original (level) path")
        ax.plot([0.0, 0.0], ends, "k-", lw=0.8)
        ax.plot([0.0, 0.0], ends, "k.", ms=6, label=f"closest approach, {abs(ends[0] - ends[1]):.2f} m apart in z")
        ax.set_title(f"{angle:g} deg: closest logged approach {d[i]:.2f} m")
        ax.set_xlabel("along-track distance from the closest approach (m)")
        ax.set_ylabel("altitude z (m)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return axes


def plot_min_separation(rows: Sequence[Mapping], *, collision_distance_m: float = 1.42, ax=None):
    """Minimum separation at the model's r* over the angles (see the module docstring)."""
    plt = _plt()
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 4))
    a = _col(rows, "angle_deg")
    ax.plot(a, _col(rows, "geometric_d_min_m"), "-", color="grey", lw=1, label="geometric d_min at r*")
    drake = _col(rows, "drake_min_sep_m")
    if np.any(np.isfinite(drake)):
        ax.plot(a, drake, "o", ms=2.5, color="tab:blue", label="Drake, at r*")
        ax.plot(a, _col(rows, "drake_min_sep_095_m"), "x", ms=2.5, color="tab:orange",
                label="Drake, at 0.95 r*")
    ax.axhline(collision_distance_m, color="tab:red", ls="--", lw=1, label="d_col")
    ax.set_xlabel("approach angle (deg)")
    ax.set_ylabel("minimum separation (m)")
    ax.set_title("Minimum separation under the model's maneuver, test angles")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return ax


def plot_r_star(rows: Sequence[Mapping], *, orca: Sequence[Mapping] | None = None,
                training_angles=None, ax=None, r_max_m: float = 200.0):
    """r* of the model vs the offline optimum (and ORCA) over angle."""
    plt = _plt()
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 4))
    a = _col(rows, "angle_deg")
    model = _col(rows, "model_r_star_m")
    ax.plot(a, np.where(model <= r_max_m, model, np.nan), "-", color="tab:blue", lw=1.2, label="model (network)")
    ax.plot(a, _col(rows, "offline_r_star_m"), "--", color="k", lw=1, label="offline optimum (grid)")
    if training_angles is not None:
        sel = np.isin(a, np.asarray(training_angles, dtype=float))
        ax.plot(a[sel], model[sel], "o", ms=3, color="tab:blue", label="training angles")
    if orca:
        oa = np.array([float(o["angle_deg"]) for o in orca])
        orr = np.array([np.nan if o.get("required_range_m") is None else float(o["required_range_m"]) for o in orca])
        ax.plot(oa, orr, "s", ms=5, color="tab:green", label="ORCA (Drake, bisection)")
    ax.set_xlabel("approach angle (deg)")
    ax.set_ylabel("detection range r* (m)")
    ax.set_title("Required detection range: model vs offline optimum")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return ax


def _min_span(ax, span_m: float) -> None:
    """Widen the y limits to at least ``span_m`` about their middle (no 1e-14 m scale)."""
    lo, hi = ax.get_ylim()
    if hi - lo < span_m:
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - span_m / 2, mid + span_m / 2)


def plot_trajectories(trajectories: Mapping[float, Mapping], *, axes=None, vertical: bool | None = None):
    """The Drake flown paths with the original straight lines, one panel per angle.

    Args:
        trajectories: angle (deg) -> :func:`read_trajectory` of its log.
        axes: one axis per angle; None: a new one-row figure.
        vertical: True draws :func:`plot_side_views` (altitude against along-track distance),
            False top views (y against x); None: :func:`altitude_varies` decides.

    Returns:
        The axes.
    """
    plt = _plt()
    items = sorted(trajectories.items())
    if axes is None:
        _, grid = plt.subplots(1, len(items), figsize=(6 * len(items), 5), squeeze=False)
        axes = grid[0]
    if altitude_varies(trajectories) if vertical is None else vertical:
        return plot_side_views(trajectories, axes=axes)
    colours = {"a": "tab:blue", "b": "tab:red"}
    for ax, (angle, tr) in zip(axes, items, strict=False):
        t = np.asarray(tr["t"])
        for k in ("a", "b"):
            p, v = np.asarray(tr[k]), np.asarray(tr[f"v{k}"])
            nominal = p[0] + np.outer(t - t[0], v[0])
            ax.plot(nominal[:, 0], nominal[:, 1], ":", color=colours[k], lw=1, label=f"UAV {k.upper()} original")
            ax.plot(p[:, 0], p[:, 1], "-", color=colours[k], lw=1.6, label=f"UAV {k.upper()} flown (Drake)")
        i, d = closest_index(tr)
        ax.plot(*np.asarray(tr["a"])[i], "k.", ms=6)
        ax.plot(*np.asarray(tr["b"])[i], "k.", ms=6)
        ax.set_title(f"{angle:g} deg: closest logged approach {d[i]:.2f} m")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        _min_span(ax, 2.0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return axes


def _save(fig, path: Path) -> str:
    fig.tight_layout()
    savefig_atomic(fig, path, dpi=120)
    _plt().close(fig)
    return str(path)


def write_report_figures(out_dir, rows: Sequence[Mapping], *, collision_distance_m: float = 1.42,
                         orca: Sequence[Mapping] | None = None, trajectories: Mapping | None = None,
                         history: Sequence[Mapping] | None = None, genome=None,
                         training_angles=None) -> list[str]:
    """Write the figures of :data:`FIGURE_NAMES` that the given data allow; return the paths."""

    plt = _plt()
    out = Path(out_dir)
    files = []
    fig, ax = plt.subplots(figsize=(7, 4))
    plot_min_separation(rows, collision_distance_m=collision_distance_m, ax=ax)
    files.append(_save(fig, out / FIGURE_NAMES["min_separation"]))
    fig, ax = plt.subplots(figsize=(7, 4))
    plot_r_star(rows, orca=orca, training_angles=training_angles, ax=ax)
    files.append(_save(fig, out / FIGURE_NAMES["r_star"]))
    if trajectories:
        fig, axes = plt.subplots(1, len(trajectories), figsize=(6 * len(trajectories), 5), squeeze=False)
        plot_trajectories(trajectories, axes=axes[0])
        files.append(_save(fig, out / FIGURE_NAMES["trajectories"]))
    if history:
        fig, ax = plt.subplots(figsize=(6, 4))
        plot_convergence(history, ax=ax)
        files.append(_save(fig, out / FIGURE_NAMES["convergence"]))
    if genome is not None:
        fig, ax = plt.subplots(figsize=(6, 4))
        plot_network(genome, ax=ax)
        files.append(_save(fig, out / FIGURE_NAMES["network"]))
    return files


__all__ = ["ALTITUDE_PANEL_THRESHOLD_M", "FIGURE_NAMES", "along_track_m", "altitude_varies", "closest_index",
           "plot_min_separation", "plot_r_star", "plot_side_views", "plot_trajectories", "read_rows",
           "read_trajectory", "write_report_figures"]


def plot_range_comparison(rows, *, out, pd_rows=None, orca=None, orca_pd=None, limits=None) -> Path:
    """r*(theta) of the model beside the offline optimum, ORCA and the physical limit.

    Args:
        rows: ``evaluation.json`` rows of the model (``angle_deg``, ``model_r_star_m``,
            ``offline_r_star_m``).
        pd_rows: the same rows of the ``pd`` model, drawn for comparison (optional).
        orca, orca_pd: ORCA rows (``angle_deg``, ``required_range_m``) on each controller.
        limits: ``drake-ca limit`` rows (``angle_deg``, ``r_limit_m``, ``kinematic_bound_m``).
        out: PNG path (written atomically).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 5.2), constrained_layout=True)
    a = [r["angle_deg"] for r in rows]
    ax.plot(a, [r["model_r_star_m"] for r in rows], color="C0", lw=1.6, label="r* flatness model")
    ax.plot(a, [r["offline_r_star_m"] for r in rows], color="C0", lw=0.9, ls="--", label="offline optimum (flatness veto)")
    if pd_rows:
        ax.plot([r["angle_deg"] for r in pd_rows], [r["model_r_star_m"] for r in pd_rows], color="C1", lw=1.2,
                label="r* pd model")
    for data, color, name in ((orca, "C2", "ORCA on flatness"), (orca_pd, "C3", "ORCA on pd")):
        if data:
            ok = [o for o in data if o["required_range_m"] is not None]
            ax.plot([o["angle_deg"] for o in ok], [o["required_range_m"] for o in ok], "o", color=color, label=name)
    if limits:
        ax.plot([r["angle_deg"] for r in limits], [r["r_limit_m"] for r in limits], "s-", color="k",
                label="physical limit (DirectCollocation)")
        ax.plot([r["angle_deg"] for r in limits], [r["kinematic_bound_m"] for r in limits], ":", color="k",
                label="kinematic bound")
    ax.set_xlabel("approach angle [deg]")
    ax.set_ylabel("detection range [m]")
    ax.set_xlim(0, 180)
    ax.set_ylim(0, 45)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    path = savefig_atomic(fig, out, dpi=110)
    plt.close(fig)
    return Path(path)
