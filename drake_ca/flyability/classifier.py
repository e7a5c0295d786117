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
* :mod:`drake_ca.flyability.predict`: :class:`FlyabilityModel` and
  :func:`default_flyability`.

This module holds :func:`plot_boundary` and the ``classifier`` subcommands
(:func:`add_classifier_subcommands`, :func:`main`).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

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
from drake_ca.flyability.predict import (
    STRATEGY_CODES,
    FlyabilityModel,
    default_flyability,
)
from drake_ca.flyability.predict import _fast_decision as _fast_decision
from drake_ca.flyability.samples import (
    DEFAULT_DATA_DIR,
    DEFAULT_SAMPLES,
    DEFAULT_WORKERS,
    check_strategy,
    default_csv_path,
    magnitude_range,
    read_csv,
)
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
    "add_classifier_subcommands",
    "default_flyability",
    "features",
    "fit",
    "load_model_file",
    "main",
    "metrics_table",
    "peak_planned_derivatives",
    "plot_boundary",
    "sha256_file",
    "single_thread",
]

DEFAULT_FIGURE = Path(__file__).resolve().parents[2] / "training" / "flyability_boundary.png"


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


# ----------------------------------------------------------------------------------------
# CLI


def _cmd_generate(args) -> int:
    from drake_ca.flyability.samples import generate

    executor, client = None, None
    if args.dask_scheduler:
        from distributed import Client

        client = Client(args.dask_scheduler)
        executor = client.get_executor()
    try:
        t0 = time.perf_counter()
        results = generate(args.strategy, args.samples, seed=args.seed, workers=args.workers,
                           executor=executor, out=args.out, progress=not args.no_progress,
                           sampling=args.sampling)
        wall = time.perf_counter() - t0
    finally:
        if client is not None:
            client.close()
    for name, rows in results.items():
        n_bad = sum(r["label"] for r in rows)
        print(f"{name}: {len(rows)} samples, {n_bad} unflyable -> "
              f"{default_csv_path(name, args.out, args.sampling)}")
    print(f"wall time {wall:.1f} s")
    return 0


def _cmd_fit(args) -> int:
    metrics = fit(args.data, args.out, seed=args.seed, progress=not args.json)
    if args.json:
        print(json.dumps(metrics, indent=2))
        return 0
    print(metrics_table(metrics))
    return 0




def _cmd_predict(args) -> int:
    strategy = check_strategy(args.strategy)
    role = args.role if args.role is not None else (1 if strategy == "sc" else 0)
    if strategy == "dc":
        role = 0
    fm = FlyabilityModel.load(args.models) if args.models else default_flyability()
    code = STRATEGY_CODES[strategy]
    flyable = bool(fm(code, args.speed, args.magnitude, args.tau, role))
    score = float(fm.score(code, args.speed, args.magnitude, args.tau, role))
    meta = fm.models[strategy].meta
    record = {"strategy": strategy, "v1_m_s": args.speed, "magnitude": args.magnitude,
              "tau_s": args.tau, "role": role, "label": int(not flyable),
              "prediction": "flyable" if flyable else "unflyable", "score": score,
              "score_meaning": "> 0 predicts unflyable", "model": meta["model"],
              "features": meta["features"]}
    if args.json:
        print(json.dumps(record))
    else:
        print(f"{record['prediction']} (label {record['label']}), score {score:+.4g} "
              f"(> 0 = unflyable; {meta['model']} on {meta['features']} features)")
    return 0


def _cmd_plot(args) -> int:
    print(plot_boundary(args.data, args.models, args.out, speed_m_s=args.speed))
    return 0


def add_classifier_subcommands(subparsers) -> argparse.ArgumentParser:
    """Register ``classifier {generate,fit,predict,plot}``; each sets ``func(args) -> int``.

    Handlers raise ValueError (value and allowed range named) on bad input; the caller
    prints it and exits 2.
    """
    p = subparsers.add_parser("classifier", help="flyability samples, classifiers and predictions")
    sub = p.add_subparsers(dest="classifier_command", required=True)

    g = sub.add_parser("generate", help="simulate flyability samples (Drake, one UAV each)")
    g.add_argument("--strategy", default="both", help="dc, sc or both (default both)")
    g.add_argument("--samples", type=int, default=DEFAULT_SAMPLES,
                   help=f"samples per strategy (default {DEFAULT_SAMPLES})")
    g.add_argument("--workers", type=int, default=None,
                   help=f"local worker processes (default {DEFAULT_WORKERS})")
    g.add_argument("--dask-scheduler", default=None, help="Dask scheduler address (tcp://host:port)")
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--out", default=None, help="CSV file (one strategy) or directory (default training/data)")
    g.add_argument("--no-progress", action="store_true", help="no progress bar")
    g.add_argument("--sampling", default="uniform", choices=["uniform", "boundary"],
                   help="uniform (the paper's) or boundary refinement (writes *_boundary.csv)")
    g.set_defaults(func=_cmd_generate)

    f = sub.add_parser("fit", help="cross-validate the candidates and save the best models")
    f.add_argument("--data", default=str(DEFAULT_DATA_DIR))
    f.add_argument("--out", default=str(DEFAULT_MODELS_DIR))
    f.add_argument("--seed", type=int, default=0)
    f.add_argument("--json", action="store_true", help="print metrics.json")
    f.set_defaults(func=_cmd_fit)

    q = sub.add_parser("predict", help="predict the flyability of one maneuver")
    q.add_argument("--strategy", required=True, help="dc or sc")
    q.add_argument("--speed", type=float, required=True, help="V1 [m/s]")
    q.add_argument("--magnitude", type=float, required=True, help="phi [deg] (DC) or dV [m/s] (SC)")
    q.add_argument("--tau", type=float, required=True, help="tau = t3 - t2 [s]")
    q.add_argument("--role", type=int, default=None, help="SC: +1 speeds up first (default), -1 slows first")
    q.add_argument("--models", default=None, help="models directory (default: committed models)")
    q.add_argument("--json", action="store_true")
    q.set_defaults(func=_cmd_predict)

    pl = sub.add_parser("plot", help="draw training/flyability_boundary.png")
    pl.add_argument("--data", default=str(DEFAULT_DATA_DIR))
    pl.add_argument("--models", default=str(DEFAULT_MODELS_DIR))
    pl.add_argument("--out", default=str(DEFAULT_FIGURE))
    pl.add_argument("--speed", type=float, default=16.67)
    pl.set_defaults(func=_cmd_plot)
    return p


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m drake_ca.flyability.classifier")
    add_classifier_subcommands(parser.add_subparsers(dest="command", required=True))
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] != ["classifier"]:
        argv = ["classifier"] + argv
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
