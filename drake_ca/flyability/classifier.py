"""Flyability classifiers: the boundary figure, the CLI, and every public classifier name.

Label 1 = *unflyable* (closed-loop tracking error above 0.355 m or divergence, see
:mod:`drake_ca.flyability.samples`); the predictor answers the :mod:`drake_ca.core.policy` flyability
interface ``is_flyable(strategy, v1_m_s, magnitude, tau_s, role) -> bool array`` (True =
flyable).

The pieces live in sibling modules and are re-exported here, so ``drake_ca.flyability.classifier``
stays the one module to import from:

* :mod:`drake_ca.flyability.features`: the ``paper``, ``raw`` and ``physics`` feature sets
  and the one-thread OpenMP limit;
* :mod:`drake_ca.flyability.fit`: the candidate models, cross-validation and :func:`fit`;
* :mod:`drake_ca.flyability.store`: skops persistence with pinned types and metadata
  checks;
* :mod:`drake_ca.flyability.predict`: :class:`FlyabilityModel`;
* :mod:`drake_ca.flyability.spec`: :func:`committed_classifier` (the committed classifiers,
  the ``"classifier"`` flyability spec).

This module holds :func:`plot_boundary` and the ``classifier`` subcommands
(:func:`add_classifier_subcommands`, :func:`main`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drake_ca.core.atomic import savefig_atomic
from drake_ca.core.paths import TRAINING_DIR
from drake_ca.flyability.features import (
    FEATURE_NAMES,
    features,
    peak_planned_derivatives,
    single_thread,
)
from drake_ca.flyability.fit import (
    CV_FOLDS,
    PAPER_MISCLASSIFICATION,
    _candidates,
    fit,
    metrics_table,
)
from drake_ca.flyability.predict import STRATEGY_CODES, FlyabilityModel
from drake_ca.flyability.predict import _fast_decision as _fast_decision
from drake_ca.flyability.samples import (
    DEFAULT_DATA_DIR,
    default_csv_path,
    magnitude_range,
    read_csv,
)
from drake_ca.flyability.spec import committed_classifier
from drake_ca.flyability.store import (
    ALLOWED_TYPES,
    DEFAULT_MODELS_DIR,
    TRUSTED_TYPES,
    ModelFileError,
    load_model_file,
    sha256_file,
)
from drake_ca.flyability.store import _schema_types as _schema_types
from drake_ca.flyability.store import _versions as _versions

# The private helpers imported ``as`` themselves (_fast_decision, _schema_types, _versions)
# stay reachable here for the tests; they are not part of the public API.
__all__ = [
    "ALLOWED_TYPES",
    "CV_FOLDS",
    "DEFAULT_FIGURE",
    "DEFAULT_MODELS_DIR",
    "FEATURE_NAMES",
    "PAPER_MISCLASSIFICATION",
    "STRATEGY_CODES",
    "TRUSTED_TYPES",
    "FlyabilityModel",
    "ModelFileError",
    "committed_classifier",
    "features",
    "fit",
    "load_model_file",
    "metrics_table",
    "peak_planned_derivatives",
    "plot_boundary",
    "plot_region_shift",
    "sha256_file",
    "single_thread",
]

DEFAULT_FIGURE = TRAINING_DIR / "flyability_boundary.png"


# ----------------------------------------------------------------------------------------
# Figure


def plot_boundary(data_dir=DEFAULT_DATA_DIR, models_dir=DEFAULT_MODELS_DIR, out=DEFAULT_FIGURE,
                  *, speed_m_s: float = 16.67, band_m_s: float = 2.0, seed: int = 0) -> Path:
    """Decision boundary over (magnitude, tau) at ``speed_m_s``: DC, SC role +1, SC role -1.

    Background: the committed model's prediction (black line: its boundary); strip below
    each panel: the paper-feature model's prediction (refitted here, it ignores tau); dots:
    samples with |V1 - speed| <= band (others faint).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fm = FlyabilityModel.load(models_dir)
    panels = [("dc", 0), ("sc", 1), ("sc", -1)]
    fig, grid = plt.subplots(2, 3, figsize=(15, 5.6), constrained_layout=True,
                             gridspec_kw={"height_ratios": [12, 1]})
    for ax, strip, (strategy, role) in zip(grid[0], grid[1], panels, strict=True):
        data = read_csv(default_csv_path(strategy, data_dir))
        lo, hi = magnitude_range(strategy)
        mg, lt = np.meshgrid(np.linspace(lo, hi, 241), np.linspace(np.log10(0.05), np.log10(9.9), 241))
        tau = 10.0**lt
        code = STRATEGY_CODES[strategy]
        z = fm(code, speed_m_s, mg, tau, role)
        ax.contourf(mg, tau, (~z).astype(float), levels=[-0.5, 0.5, 1.5],
                    colors=["#cfe8cf", "#f3c9c9"])
        ax.contour(mg, tau, fm.score(code, speed_m_s, mg, tau, role), levels=[0.0], colors="k",
                   linewidths=1.2)
        # paper-feature model (no tau): its prediction depends on the magnitude only
        paper = next(c for c in _candidates(strategy, seed) if c[1] == "paper")[2]
        xp = features("paper", strategy, data["v1_m_s"], data["magnitude"], data["tau_s"], data["role"])
        paper.fit(xp, data["label"])
        mags = np.linspace(lo, hi, 481)
        pz = paper.predict(np.stack([np.full_like(mags, speed_m_s), mags], axis=-1))
        strip.pcolormesh(np.linspace(lo, hi, 482), [0, 1], pz[None, :].astype(float),
                         cmap=matplotlib.colors.ListedColormap(["#7fc97f", "#e06666"]),
                         vmin=0, vmax=1, shading="flat")
        strip.set_yticks([])
        strip.set_xlim(lo, hi)
        strip.set_ylabel("paper\nfeatures", rotation=0, ha="right", va="center", fontsize=8)
        strip.set_xlabel("phi [deg]" if strategy == "dc" else "dV [m/s]")
        ax.set_xticklabels([])
        sel = (data["role"] == role) if strategy == "sc" else np.ones(data["role"].size, bool)
        near = sel & (np.abs(data["v1_m_s"] - speed_m_s) <= band_m_s)
        far = sel & ~near
        for mask, alpha, size in ((far, 0.15, 6), (near, 0.9, 16)):
            for lab, color, marker in ((0, "g", "o"), (1, "r", "x")):
                m = mask & (data["label"] == lab)
                ax.scatter(data["magnitude"][m], data["tau_s"][m], c=color, marker=marker, s=size,
                           alpha=alpha, lw=1,
                           label=(f"{'unflyable' if lab else 'flyable'} sample, |V1-{speed_m_s:g}|"
                                  f"<={band_m_s:g}" if alpha > 0.5 else None))
        ax.set_yscale("log")
        ax.set_xlim(lo, hi)
        ax.set_ylim(0.05, 9.9)
        ax.set_ylabel("tau [s]")
        meta = fm.models[strategy].meta
        title = "DC" if strategy == "dc" else f"SC role {role:+d}"
        ax.set_title(f"{title} at V1 = {speed_m_s:g} m/s: {meta['model']} ({meta['features']})\n"
                     f"green = flyable, red = unflyable (prediction); black = boundary", fontsize=9)
    grid[0][0].legend(loc="upper right", fontsize=7)
    out = Path(out)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def plot_region_shift(models: dict, out, *, speed_m_s: float = 16.67) -> Path:
    """How the flyable region in (magnitude, tau) moved between controllers.

    Args:
        models: ``{label: models folder}``, e.g. ``{"pd": ..., "flatness": ...}``: each
            folder's classifiers draw their flyability boundary (score 0) at ``speed_m_s`` on
            the DC, SC role +1 and SC role -1 panels; the region above a line is flyable.
        out: PNG path (written atomically).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    loaded = {name: FlyabilityModel.load(folder) for name, folder in models.items()}
    panels = [("dc", 0), ("sc", 1), ("sc", -1)]
    colors = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd"]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6), constrained_layout=True)
    for ax, (strategy, role) in zip(axes, panels, strict=True):
        lo, hi = magnitude_range(strategy)
        mg, lt = np.meshgrid(np.linspace(lo, hi, 241), np.linspace(np.log10(0.05), np.log10(9.9), 241))
        tau = 10.0**lt
        code = STRATEGY_CODES[strategy]
        for color, (name, fm) in zip(colors, loaded.items(), strict=False):
            z = fm(code, speed_m_s, mg, tau, role)
            ax.contour(mg, tau, z.astype(float), levels=[0.5], colors=color, linewidths=1.8)
            ax.plot([], [], color=color, lw=1.8, label=f"{name}: flyable above")
        ax.set_yscale("log")
        ax.set_xlabel("phi [deg]" if strategy == "dc" else "dV [m/s]")
        ax.set_ylabel("tau [s]")
        ax.set_title(("DC" if strategy == "dc" else f"SC role {role:+d}") + f" at V1 = {speed_m_s:g} m/s",
                     fontsize=10)
        ax.legend(loc="upper left", fontsize=8)
    out = savefig_atomic(fig, out, dpi=110)
    plt.close(fig)
    return Path(out)


# ----------------------------------------------------------------------------------------
# CLI
