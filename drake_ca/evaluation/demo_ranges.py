"""The demo's range comparison: the model's r* and R_req beside the physical limit and ORCA.

r* (m) is the model's detection range from the geometric search with its flyability veto, as in
training; R_req (m) is the range the model file advertises (its ``required_range`` section) at
the nominal closing speed 2 V sin(theta / 2). Both are computed here, for the model flown. The
physical limit and ORCA's required detection range do not depend on the model and take minutes
to hours to compute, so they are the committed measurements, copied here
(``tests/evaluation/test_demo.py`` holds the copies to their files):

* :data:`PHYSICAL_LIMIT_M`: the smallest range at which some rotor command of both Drake plants
  avoids collision (docs/limit.md). At 5, 30, 60, 120 and 150 deg ``training/report/limit.json``;
  at 90 and 180 deg the solves with the ``vertical+lateral`` start family too (docs/limit.md,
  "With the four start families"), which lowered the limit.json values by 1.4 % and 0.4 %.
* :data:`ORCA_M`: ORCA's required range in Drake, 0.1 s reaction time, the ``orca`` rows of
  ``training/report-lateral/evaluation.json`` (flatness controller, the model's) and
  ``training/report-pd/evaluation.json`` (pd).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drake_ca.core.atomic import savefig_atomic

COMPARISON_ANGLES_DEG = (5.0, 30.0, 60.0, 90.0, 120.0, 150.0, 180.0)
"""The approach angles (deg) of the demo's table (the angles of the limit table)."""

PHYSICAL_LIMIT_M = {5.0: 1.737, 30.0: 3.110, 60.0: 5.208, 90.0: 7.091, 120.0: 8.705, 150.0: 9.819,
                    180.0: 10.096}
"""The vehicle's physical limit (m) at :data:`COMPARISON_ANGLES_DEG` (see the module doc)."""

ORCA_M = {
    "flatness": {5.0: 2.550, 10.0: 3.379, 30.0: 9.068, 60.0: 17.508, 90.0: 40.078, 120.0: 26.022,
                 150.0: 33.821, 180.0: 41.680},
    "pd": {5.0: 1.834, 10.0: 2.211, 30.0: 6.054, 60.0: 11.705, 90.0: 9.445, 120.0: 11.555,
           150.0: 20.936, 180.0: 21.690},
}
"""ORCA's required detection range (m) in Drake on each controller, per approach angle (deg)."""

CURVE_ANGLES_DEG = np.arange(1.0, 181.0)
"""The angles (deg) at which the figure draws the model's r* and R_req."""


def closing_speed_m_s(angle_deg, speed_m_s: float) -> np.ndarray:
    """Closing speed (m/s) of two UAVs at ``speed_m_s`` whose courses differ by ``angle_deg``."""
    return 2.0 * speed_m_s * np.sin(np.radians(np.asarray(angle_deg, dtype=float)) / 2.0)


def model_ranges(angles_deg, *, batch, config, flyability, required, any_peer: dict | None = None) -> dict:
    """The model's r* and, when the file records them, its R_req tables (m) at ``angles_deg``.

    Args:
        angles_deg: approach angles (deg).
        batch, config, flyability: the model, its encounter configuration and its veto.
        required: the file's cooperative :class:`~drake_ca.core.required_range.RequiredRange`
            (a cooperating twin), or None.
        any_peer: the file's any-peer tables (a cooperating twin, a straight peer, an ORCA
            peer), coordination source -> RequiredRange; None or empty without them.

    Returns:
        ``{"angle_deg", "r_star_m", "r_req_m", "r_req_any_peer_m"}``: arrays (``r_req_m`` None
        without R_req), and ``r_req_any_peer_m`` source -> array.
    """
    from drake_ca.core.detection import detection_ranges

    angles = np.asarray(angles_deg, dtype=float)
    r_star = detection_ranges(batch, angles, config=config, flyability=flyability).r_star_m[0]
    closing = closing_speed_m_s(angles, config.speed_m_s)
    r_req = None if required is None else required.r_req_m(angles, closing)
    peers = {source: table.r_req_m(angles, closing) for source, table in (any_peer or {}).items()}
    return {"angle_deg": angles, "r_star_m": r_star, "r_req_m": r_req, "r_req_any_peer_m": peers}


def comparison_rows(ranges: dict) -> list[dict]:
    """One row per angle of :data:`COMPARISON_ANGLES_DEG`: r*, R_req (a cooperating twin, and
    ``r_req_any_peer_<source>_m`` for each any-peer table), the limit, their ratios, ORCA."""
    rows = []
    for a in COMPARISON_ANGLES_DEG:
        i = int(np.flatnonzero(ranges["angle_deg"] == a)[0])
        limit = PHYSICAL_LIMIT_M[a]
        r_star = float(ranges["r_star_m"][i])
        r_req = None if ranges["r_req_m"] is None else float(ranges["r_req_m"][i])
        rows.append({"angle_deg": a, "r_star_m": r_star, "r_req_m": r_req, "limit_m": limit,
                     "r_star_over_limit": r_star / limit,
                     "r_req_over_limit": None if r_req is None else r_req / limit,
                     "orca_flatness_m": ORCA_M["flatness"][a], "orca_pd_m": ORCA_M["pd"][a]})
        for source, values in ranges.get("r_req_any_peer_m", {}).items():
            rows[-1][f"r_req_any_peer_{source}_m"] = float(values[i])
            rows[-1][f"r_req_any_peer_{source}_over_limit"] = float(values[i]) / limit
    return rows


def plot_ranges(ranges: dict, path, *, r_max_m: float) -> Path:
    """Detection range (m) against approach angle (deg): r*, R_req, the limit and ORCA.

    Args:
        ranges: :func:`model_ranges` at :data:`CURVE_ANGLES_DEG`.
        path: PNG file (written atomically).
        r_max_m: r* at or above this is the search's penalty and is not drawn.

    Returns:
        The PNG's path.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5))
    a = ranges["angle_deg"]
    r_star = np.where(ranges["r_star_m"] < r_max_m, ranges["r_star_m"], np.nan)
    ax.plot(a, r_star, "-", color="tab:blue", lw=1.8, label="model r* (geometric, rotor veto)")
    if ranges["r_req_m"] is not None:
        ax.plot(a, ranges["r_req_m"], "-", color="tab:orange", lw=1.8,
                label="model R_req, a cooperating twin (at nominal speeds)")
    for (source, values), color in zip(ranges.get("r_req_any_peer_m", {}).items(), ("tab:purple", "tab:brown"), strict=False):
        ax.plot(a, values, "--", color=color, lw=1.5, label=f"model R_req, any peer ({source})")
    limit_a = list(PHYSICAL_LIMIT_M)
    ax.plot(limit_a, [PHYSICAL_LIMIT_M[x] for x in limit_a], "s-", color="k", ms=5, lw=1,
            label="physical limit (Drake trajectory optimisation)")
    for controller, style in (("flatness", dict(marker="o", color="tab:green")),
                              ("pd", dict(marker="^", color="tab:red", mfc="none"))):
        orca = ORCA_M[controller]
        ax.plot(list(orca), list(orca.values()), ls="none", ms=6, label=f"ORCA in Drake, {controller} controller", **style)
    ax.set_xlabel("approach angle (deg)")
    ax.set_ylabel("detection range (m)")
    ax.set_xlim(0, 184)  # room for the 180 deg markers
    ax.set_xticks(range(0, 181, 30))
    ax.set_ylim(0, 1.05 * max(np.nanmax(r_star), max(ORCA_M["flatness"].values())))
    ax.set_title("Detection range needed: the model, the physical limit and ORCA")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    out = savefig_atomic(fig, path, dpi=120)
    plt.close(fig)
    return Path(out)


def format_rows(rows) -> list[str]:
    """The table of :func:`comparison_rows` as text lines (ranges in m)."""

    def cell(x, fmt):
        return "-" if x is None else format(x, fmt)

    sources = [k[len("r_req_any_peer_"):-2] for k in (rows[0] if rows else {})
               if k.startswith("r_req_any_peer_") and k.endswith("_m")]
    short = {"observed": "obs", "broadcast_id": "bid"}
    head = "".join(f" {'any_' + short.get(s, s) + '_m':>9} {'/lim':>5}" for s in sources)
    lines = [f"{'angle':>6} {'r*_m':>7} {'R_req_m':>7} {'limit_m':>7} {'r*/lim':>6} {'Rreq/lim':>8}{head} "
             f"{'orca_flat_m':>11} {'orca_pd_m':>9}"]
    for r in rows:
        peers = "".join(f" {r[f'r_req_any_peer_{s}_m']:9.2f} {r[f'r_req_any_peer_{s}_over_limit']:5.2f}"
                        for s in sources)
        lines.append(f"{r['angle_deg']:6.0f} {r['r_star_m']:7.3f} {cell(r['r_req_m'], '7.2f'):>7} "
                     f"{r['limit_m']:7.3f} {r['r_star_over_limit']:6.2f} {cell(r['r_req_over_limit'], '8.2f'):>8}"
                     f"{peers} {r['orca_flatness_m']:11.2f} {r['orca_pd_m']:9.2f}")
    return lines


__all__ = ["COMPARISON_ANGLES_DEG", "CURVE_ANGLES_DEG", "ORCA_M", "PHYSICAL_LIMIT_M", "closing_speed_m_s",
           "comparison_rows", "format_rows", "model_ranges", "plot_ranges"]
