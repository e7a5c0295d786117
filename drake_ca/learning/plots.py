"""Figures for AGENT runs: convergence history and network topology."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from drake_ca.core.network import OUTPUT_IDS, OUTPUT_NAMES, Genome, genome_from_dict, node_depths


def plot_convergence(history: Sequence[Mapping], ax=None, *, penalty_m: float | None = 400.0):
    """Best and mean objective (m) against generation, like the paper's figure (whose
    objective is R_min; this project's adds the mean r* tie-break, docs/training.md).

    Args:
        history: Rows of a run's history (``RunResult.history`` or history.csv rows).
        ax: Matplotlib axes; a new figure when None.
        penalty_m: Draws a dotted line at the penalty value (None: no line).

    Returns:
        The axes.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(5, 3.5))
    gen = [int(r["generation"]) for r in history]
    ax.plot(gen, [float(r["best"]) for r in history], "o-", label="best")
    ax.plot(gen, [float(r["mean"]) for r in history], "s--", label="mean")
    if penalty_m is not None:
        ax.axhline(penalty_m, color="grey", ls=":", lw=1, label="penalty")
    ax.set_xlabel("generation")
    ax.set_ylabel("objective (m)")
    ax.legend()
    ax.grid(alpha=0.3)
    return ax


def plot_network(genome: Genome | Mapping, ax=None):
    """Topology picture: nodes in columns by depth, edge colour by sign, width by |weight|.

    Disabled edges are not drawn. Returns the axes.
    """
    import matplotlib.pyplot as plt

    g = genome if isinstance(genome, Genome) else genome_from_dict(genome)
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4))
    depth = node_depths(g)
    columns: dict[int, list[int]] = {}
    for n in sorted(depth):
        columns.setdefault(depth[n], []).append(n)
    pos = {}
    for d, ids in columns.items():
        for k, n in enumerate(ids):
            pos[n] = (d, k - (len(ids) - 1) / 2)
    for e in g.edges:
        if not e.enabled:
            continue
        (x0, y0), (x1, y1) = pos[e.source], pos[e.target]
        colour = "tab:red" if e.weight > 0 else "tab:blue"
        ax.plot([x0, x1], [y0, y1], color=colour, lw=0.5 + 2.5 * abs(e.weight), alpha=0.7, zorder=1)
    labels = {0: "in 0", 1: "in 1", 2: "in 2", 3: "in 3", 4: "bias"}
    labels |= {o: name for o, name in zip(OUTPUT_IDS, OUTPUT_NAMES, strict=True)}
    face = {"input": "white", "bias": "lightgrey", "output": "gold"}
    for n in g.nodes:
        x, y = pos[n.id]
        ax.scatter([x], [y], s=300, c=face.get(n.type, "lightgreen"), edgecolors="k", zorder=2)
        text = labels.get(n.id, n.activation.replace("_", "\n"))
        ax.annotate(text, (x, y), ha="center", va="center", fontsize=6, zorder=3)
    ax.set_xticks(np.arange(max(columns) + 1))
    ax.set_xlabel("depth")
    ax.set_yticks([])
    ax.set_title(f"{g.n_hidden} hidden nodes, {sum(e.enabled for e in g.edges)} edges")
    return ax
