"""Flyability classifier fitting: the candidate models, 10-fold CV and the refit of the best.

:func:`fit` cross-validates every candidate (name, feature set, estimator) of each strategy
with ``StratifiedKFold(10, shuffle=True, random_state=seed)``, refits the full-feature
candidate with the lowest misclassification on all data, saves it with its JSON sidecar
(:mod:`drake_ca.flyability.store`) and writes ``metrics.json``; :func:`metrics_table`
renders those metrics. All files of one fit replace the old ones together
(:func:`drake_ca.core.atomic.atomic_group`), and the default output is the working folder
:data:`DEFAULT_FIT_DIR`, never the committed models (pass their folder explicitly to
overwrite them). :mod:`drake_ca.flyability.classifier` re-exports the public names.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from drake_ca.core.atomic import atomic_group
from drake_ca.flyability.features import FEATURE_NAMES, features, single_thread
from drake_ca.flyability.samples import DEFAULT_DATA_DIR, default_csv_path, read_csv
from drake_ca.flyability.store import _versions, sha256_file
from drake_ca.sim.tracking import UNFLYABLE_THRESHOLD_M

PAPER_MISCLASSIFICATION = {"dc": 0.132, "sc": 0.139}
"""The paper's 10-fold misclassification rates (classifier table)."""
CV_FOLDS = 10
DEFAULT_FIT_DIR = Path("drake-ca-models")
"""Where ``fit`` writes by default (relative to the working folder): not the committed models."""


def _candidates(strategy: str, seed: int) -> list[tuple[str, str, object]]:
    """(name, feature set, unfitted estimator) in evaluation order (ties: first wins)."""
    from sklearn.ensemble import BaggingClassifier, HistGradientBoostingClassifier
    from sklearn.linear_model import LogisticRegression
    from sklearn.neighbors import KNeighborsClassifier
    from sklearn.pipeline import Pipeline
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import SVC
    from sklearn.tree import DecisionTreeClassifier

    def svc_poly():
        return Pipeline([("scale", StandardScaler()), ("svc", SVC(kernel="poly", degree=3))])

    def bagged():
        return BaggingClassifier(DecisionTreeClassifier(random_state=seed), random_state=seed)

    paper = ("paper_svm_cubic", svc_poly) if strategy == "dc" else ("paper_bagged_trees", bagged)
    out = [
        (paper[0], "paper", paper[1]()),
        ("svm_cubic" if strategy == "dc" else "bagged_trees", "raw", paper[1]()),
        ("svm_cubic", "physics", svc_poly()),
        ("bagged_trees", "physics", bagged()),
        ("logistic", "physics", Pipeline([("scale", StandardScaler()),
                                          ("logreg", LogisticRegression(C=100.0, max_iter=5000))])),
        ("svm_rbf", "physics", Pipeline([("scale", StandardScaler()),
                                         ("svc", SVC(kernel="rbf", C=10.0))])),
        ("hist_gradient_boosting", "physics", HistGradientBoostingClassifier(random_state=seed)),
        ("knn", "physics", Pipeline([("scale", StandardScaler()),
                                     ("knn", KNeighborsClassifier(n_neighbors=7, weights="distance"))])),
    ]
    return out


def _cross_validate(model, x, y, seed: int) -> dict:
    from sklearn.base import clone
    from sklearn.metrics import confusion_matrix
    from sklearn.model_selection import StratifiedKFold

    cv = StratifiedKFold(n_splits=CV_FOLDS, shuffle=True, random_state=seed)
    oof = np.empty_like(y)
    fold_errors = []
    for train, test in cv.split(x, y):
        m = clone(model).fit(x[train], y[train])
        pred = m.predict(x[test])
        oof[test] = pred
        fold_errors.append(float(np.mean(pred != y[test])))
    cm = confusion_matrix(y, oof, labels=[0, 1])
    return {
        "misclassification": float(np.mean(oof != y)),
        "fold_misclassification": fold_errors,
        "fold_std": float(np.std(fold_errors)),
        "confusion_matrix": cm.tolist(),
        "confusion_matrix_labels": "rows true [flyable, unflyable], columns predicted",
    }


VETO_MARGIN_M = 0.1
"""The veto's label: tracking error above 0.355 m - this (or diverged). Training puts every
maneuver on the classifier's boundary, where its errors are all on the optimistic side; with
no margin the network's maneuvers flew at 0.36-0.41 m in Drake (docs/classifier.md)."""


def veto_labels(data, margin_m: float = VETO_MARGIN_M) -> np.ndarray:
    """1 where the sample is unflyable (docs/model.md) or within ``margin_m`` of it."""
    err = np.asarray(data["max_tracking_error_m"], dtype=float)
    near = ~(err <= UNFLYABLE_THRESHOLD_M - margin_m)  # NaN (diverged) counts as unflyable
    return (np.asarray(data["label"]).astype(int) == 1) | near


def fit(data_dir: str | os.PathLike = DEFAULT_DATA_DIR, out_dir: str | os.PathLike = DEFAULT_FIT_DIR,
        *, seed: int = 0, strategies=("dc", "sc"), progress: bool = False,
        veto_margin_m: float = VETO_MARGIN_M) -> dict:
    """Cross-validate every candidate, refit the best full-feature model per strategy on all
    data and save it (skops + JSON sidecar); write ``metrics.json``. Returns the metrics.

    The label is ``veto_labels(data, veto_margin_m)``: 0 keeps the docs/model.md label.
    """

    data_dir, out_dir = Path(data_dir), Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ValueError(f"out={str(out_dir)!r} is a file; a folder is required")
    with atomic_group(out_dir) as stage:
        return _fit(data_dir, out_dir, stage, seed=seed, strategies=strategies,
                    progress=progress, veto_margin_m=veto_margin_m)


def _fit(data_dir: Path, out_dir: Path, stage, *, seed, strategies, progress, veto_margin_m) -> dict:
    import skops.io as sio

    metrics: dict = {"seed": seed, "cv": f"StratifiedKFold(n_splits={CV_FOLDS}, shuffle=True, "
                     "random_state=seed)", "label": "1 = unflyable",
                     "label_threshold_m": UNFLYABLE_THRESHOLD_M - veto_margin_m, "strategies": {}}
    for strategy in strategies:
        csv_path = default_csv_path(strategy, data_dir)
        data = read_csv(csv_path)
        # Boundary-refinement samples (flyability_<s>_boundary.csv), when present, are fitted
        # and cross-validated together with the paper's uniform ones.
        boundary_path = default_csv_path(strategy, data_dir, "boundary")
        n_uniform = len(data["label"])
        if boundary_path.exists():
            extra = read_csv(boundary_path)
            data = {k: np.concatenate([np.asarray(data[k]), np.asarray(extra[k])]) for k in data}
        y = veto_labels(data, veto_margin_m).astype(int)
        rows = []
        fitted = {}
        for name, kind, model in _candidates(strategy, seed):
            x = features(kind, strategy, data["v1_m_s"], data["magnitude"], data["tau_s"], data["role"])
            t0 = time.perf_counter()
            with single_thread():
                res = _cross_validate(model, x, y, seed)
            if progress:
                print(f"{strategy} {kind:8s} {name:24s} {res['misclassification']:.4f} "
                      f"({time.perf_counter() - t0:.1f} s)", file=sys.stderr)
            rows.append({"model": name, "features": kind,
                         "feature_names": FEATURE_NAMES[(kind, strategy)], **res})
            fitted[(name, kind)] = (model, x)
        full = [r for r in rows if r["features"] != "paper"]
        best = min(full, key=lambda r: r["misclassification"])  # first minimum wins
        model, x = fitted[(best["model"], best["features"])]
        with single_thread():
            model.fit(x, y)
        model_path = out_dir / f"flyability_{strategy}.skops"
        staged_model = stage(model_path.name)
        sio.dump(model, staged_model)
        meta = {
            "strategy": strategy,
            "model": best["model"],
            "features": best["features"],
            "feature_names": best["feature_names"],
            "label": "1 = unflyable",
            "model_file": model_path.name,
            "model_sha256": sha256_file(staged_model),
            "training_csv": csv_path.name,
            "training_csv_sha256": sha256_file(csv_path),
            "boundary_csv": boundary_path.name if boundary_path.exists() else None,
            "boundary_csv_sha256": sha256_file(boundary_path) if boundary_path.exists() else None,
            "n_uniform_samples": n_uniform,
            "n_samples": int(y.size),
            "n_unflyable": int(y.sum()),
            "seed": seed,
            "cv_misclassification": best["misclassification"],
            "cv_confusion_matrix": best["confusion_matrix"],
            "selection": "lowest 10-fold CV misclassification among full-feature candidates",
            "versions": _versions(),
            "trusted_types": sorted(sio.get_untrusted_types(file=staged_model)),
        }
        stage(f"flyability_{strategy}.json").write_text(json.dumps(meta, indent=2) + "\n",
                                                        encoding="utf-8")
        paper_row = next(r for r in rows if r["features"] == "paper")
        metrics["strategies"][strategy] = {
            "training_csv": csv_path.name,
            "training_csv_sha256": meta["training_csv_sha256"],
            "boundary_csv": meta["boundary_csv"],
            "boundary_csv_sha256": meta["boundary_csv_sha256"],
            "n_uniform_samples": n_uniform,
            "n_samples": int(y.size),
            "n_unflyable": int(y.sum()),
            "paper_reported_misclassification": PAPER_MISCLASSIFICATION[strategy],
            "paper_features_misclassification": paper_row["misclassification"],
            "best_full_features": {"model": best["model"], "features": best["features"],
                                   "misclassification": best["misclassification"]},
            "candidates": rows,
        }
    metrics["versions"] = _versions()
    stage("metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    return metrics


def metrics_table(metrics: dict) -> str:
    """Markdown table of every candidate's CV misclassification."""
    lines = ["| strategy | features | model | 10-fold CV misclassification | paper |",
             "|---|---|---|---|---|"]
    for strategy, s in metrics["strategies"].items():
        for r in s["candidates"]:
            paper = f"{100 * s['paper_reported_misclassification']:.1f} %" if r["features"] == "paper" else ""
            best = " **(default)**" if (r["model"], r["features"]) == (
                s["best_full_features"]["model"], s["best_full_features"]["features"]) else ""
            lines.append(f"| {strategy.upper()} | {r['features']} | {r['model']}{best} | "
                         f"{100 * r['misclassification']:.1f} % | {paper} |")
    return "\n".join(lines)
