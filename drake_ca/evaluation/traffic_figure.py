"""A still picture of one traffic flight (``drake-ca traffic --png F``): the replay's two views.

Left, the top view: every UAV's flown x-y path, its start marked; right, every UAV's altitude
against time, with the band (the cruise altitude, 20 m above and 8 m below for the levels) and
the closest approach of the closest pair marked. The states are the flight's logged ones
(:attr:`drake_ca.evaluation.traffic.TrafficResult.flight`), so the picture is what Drake flew.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drake_ca.core.atomic import savefig_atomic


def plot_traffic(result, path) -> str:
    """Write the picture of ``result`` (a :class:`~drake_ca.evaluation.traffic.TrafficResult`
    with its flight) to ``path`` (PNG); returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    flight = result.flight
    t = np.asarray(flight.times_s)
    names = sorted(flight.states)
    colours = plt.cm.hsv(np.linspace(0.0, 1.0, len(names), endpoint=False))
    fig, (top, side) = plt.subplots(1, 2, figsize=(11.0, 4.8), gridspec_kw={"width_ratios": [1.0, 1.3]})
    for name, colour in zip(names, colours, strict=True):
        x = flight.states[name]
        top.plot(x[:, 0], x[:, 1], color=colour, lw=1.2)
        top.plot(x[0, 0], x[0, 1], "o", color=colour, ms=4)
        side.plot(t, x[:, 2], color=colour, lw=1.2)
    (a, b), sep = min(result.pair_separation_m.items(), key=lambda kv: kv[1])
    d = np.linalg.norm(flight.states[a][:, 0:3] - flight.states[b][:, 0:3], axis=1)
    i = int(np.argmin(d))
    side.axvline(t[i], color="0.5", ls=":", lw=1.0)
    side.annotate(f"closest pair {a}-{b}: {sep:.2f} m (d_col {result.collision_distance_m:.2f} m)",
                  (t[i], float(flight.states[a][i, 2])), xytext=(5, 10), textcoords="offset points", fontsize=8)
    top.set_aspect("equal")
    top.set_xlabel("x (m)")
    top.set_ylabel("y (m)")
    top.set_title(f"{result.scenario}: {result.n} UAVs, top view")
    side.set_xlabel("time (s)")
    side.set_ylabel("altitude (m)")
    side.set_title(f"altitude ({result.protocol}; {len(result.collisions)} collisions, "
                   f"min separation {result.min_separation_m:.2f} m)")
    fig.tight_layout()
    path = Path(path)
    savefig_atomic(fig, path, dpi=110, format="png")
    plt.close(fig)
    return str(path)


__all__ = ["plot_traffic"]
