"""Flyability classifiers: features, models, cross-validation, safe persistence, predictor, CLI.

Label 1 = *unflyable* (closed-loop tracking error above 0.355 m or divergence, see
:mod:`drake_ca.flyability_data`); the predictor answers the :mod:`drake_ca.policy` flyability
interface ``is_flyable(strategy, v1_m_s, magnitude, tau_s, role) -> bool array`` (True =
flyable).

Feature sets (computed here, in numpy, from the maneuver parameters; the persisted models
only see the resulting matrix, so no project code is stored in a model file):

* ``paper``: (V1, magnitude) -- the paper's features (tau omitted).
* ``raw``: (V1, magnitude, tau[, role for SC]).
* ``physics``: (V1, magnitude, log tau, log a_peak, log j_peak[, role]) where a_peak and
  j_peak are the exact peak planned acceleration and jerk of the min-snap maneuver. The
  maneuver is the straight line plus ``offset x bump(t)``, the offset is ``tau V tan(phi)``
  (DC) or ``dV tau`` (SC), and the bump depends only on ``rho = t_r / tau``, so
  ``a_peak = M / tau * G2(rho)`` and ``j_peak = M / tau^2 * G3(rho)`` with ``M = V tan(phi)``
  or ``dV``; ``G2`` and ``G3`` are tabulated once from :func:`drake_ca.minsnap.bump_from_ratio`
  and interpolated (vectorised).

Both ``raw`` and ``physics`` are functions of the full maneuver shape (V1, strategy,
magnitude, tau, role): "full features".

Persistence: skops (``skops.io``), never pickle. Before loading, every type named in the
file's schema must be in :data:`ALLOWED_TYPES` (a pinned, explicit list), and
``skops.io.get_untrusted_types`` must return only names in :data:`TRUSTED_TYPES`, which is
then passed to ``skops.io.load(trusted=...)``. The JSON sidecar records the SHA-256 of the
model file (checked: a tampered file is refused), of the training CSV, and the scikit-learn
and skops versions (a scikit-learn version different from the running one is an error,
or only a warning with ``allow_version_mismatch=True``).
"""

from __future__ import annotations

import argparse
import functools
import hashlib
import json
import math
import os
import sys
import time
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drake_ca.atomic import atomic_path, write_text_atomic
from drake_ca.config import EncounterConfig
from drake_ca.errors import check_finite, check_range
from drake_ca.flyability_data import (
    DEFAULT_DATA_DIR,
    DEFAULT_SAMPLES,
    DEFAULT_WORKERS,
    check_strategy,
    default_csv_path,
    magnitude_range,
    read_csv,
)

DEFAULT_MODELS_DIR = Path(__file__).resolve().parent.parent / "training" / "models"
"""Where the committed models, their metadata and metrics.json live."""
DEFAULT_FIGURE = Path(__file__).resolve().parent.parent / "training" / "flyability_boundary.png"
PAPER_MISCLASSIFICATION = {"dc": 0.132, "sc": 0.139}
"""The paper's 10-fold misclassification rates (classifier table)."""
CV_FOLDS = 10
_EPS_ACCEL = 1e-3
"""Floor (m/s^2, m/s^3) added before the logarithms of a_peak and j_peak (magnitude 0)."""
STRATEGY_CODES = {"sc": 0, "dc": 1}

ALLOWED_TYPES = (
    "builtins.dict",
    "builtins.list",
    "builtins.str",
    "builtins.tuple",
    "numpy.float64",
    "numpy.int64",
    "numpy.ndarray",
    "numpy.random._generator.Generator",
    "numpy.uint64",
    "sklearn._loss._loss.CyHalfBinomialLoss",
    "sklearn._loss.link.Interval",
    "sklearn._loss.link.LogitLink",
    "sklearn._loss.loss.HalfBinomialLoss",
    "sklearn.ensemble._bagging.BaggingClassifier",
    "sklearn.ensemble._hist_gradient_boosting.binning._BinMapper",
    "sklearn.ensemble._hist_gradient_boosting.gradient_boosting.HistGradientBoostingClassifier",
    "sklearn.ensemble._hist_gradient_boosting.predictor.TreePredictor",
    "sklearn.linear_model._logistic.LogisticRegression",
    "sklearn.metrics._dist_metrics.EuclideanDistance64",
    "sklearn.neighbors._classification.KNeighborsClassifier",
    "sklearn.neighbors._kd_tree.KDTree",
    "sklearn.pipeline.Pipeline",
    "sklearn.preprocessing._data.StandardScaler",
    "sklearn.preprocessing._label.LabelEncoder",
    "sklearn.svm._classes.SVC",
    "sklearn.tree._classes.DecisionTreeClassifier",
    "sklearn.tree._tree.Tree",
)
"""Every type a model file may mention (checked against the file's schema before loading).

The union over all candidate model families of :func:`_candidates` with scikit-learn 1.9 /
skops 0.16 (pinned; ``tests/test_classifier.py`` checks the committed files against it)."""
TRUSTED_TYPES = (
    "sklearn.ensemble._hist_gradient_boosting.predictor.TreePredictor",
    "sklearn.metrics._dist_metrics.EuclideanDistance64",
    "sklearn.neighbors._kd_tree.KDTree",
    "sklearn.tree._tree.Tree",
)
"""Types skops does not trust by default that we pass to ``skops.io.load(trusted=...)``."""


class ModelFileError(ValueError):
    """A model file or its metadata failed a safety or consistency check."""


# ----------------------------------------------------------------------------------------
# Features


@functools.lru_cache(maxsize=4)
def _bump_peak_tables(reaction_time_s: float):
    """log rho grid and log G2, log G3 (peak |bump''|, |bump'''| in tau units)."""
    from drake_ca.minsnap import bump_from_ratio

    log_rho = np.linspace(math.log(1e-4), math.log(1e2), 1201)
    rho = np.exp(log_rho)
    coeffs = bump_from_ratio(rho)  # (R, 4, 8)
    s = np.linspace(0.0, 1.0, 801)
    j = np.arange(8)
    g = []
    for k in (2, 3):
        fact = np.array([math.factorial(i) / math.factorial(i - k) if i >= k else 0.0 for i in j])
        powers = s[:, None] ** np.maximum(j - k, 0)[None, :] * fact[None, :]  # (S, 8)
        vals = np.abs(np.einsum("sc,rkc->rks", powers, coeffs))  # (R, 4, S)
        h = np.ones((rho.size, 4))
        h[:, 0] = rho
        peak = np.max(vals.max(axis=-1) / h**k, axis=-1)
        g.append(np.log(peak))
    return log_rho, g[0], g[1]


def peak_planned_derivatives(strategy: str, v1_m_s, magnitude, tau_s,
                             reaction_time_s: float | None = None):
    """Exact peak planned acceleration and jerk (interpolated bump table), vectorised."""
    t_r = EncounterConfig().reaction_time_s if reaction_time_s is None else reaction_time_s
    v1, mag, tau = (np.asarray(x, dtype=float) for x in (v1_m_s, magnitude, tau_s))
    m = v1 * np.tan(np.radians(mag)) if strategy == "dc" else mag
    log_rho, lg2, lg3 = _bump_peak_tables(float(t_r))
    lr = np.log(t_r / tau)
    g2, g3 = np.exp(np.interp(lr, log_rho, lg2)), np.exp(np.interp(lr, log_rho, lg3))
    return np.abs(m) / tau * g2, np.abs(m) / tau**2 * g3


FEATURE_NAMES = {
    ("paper", "dc"): ["v1_m_s", "phi_deg"],
    ("paper", "sc"): ["v1_m_s", "dv_m_s"],
    ("raw", "dc"): ["v1_m_s", "phi_deg", "tau_s"],
    ("raw", "sc"): ["v1_m_s", "dv_m_s", "tau_s", "role"],
    ("physics", "dc"): ["v1_m_s", "phi_deg", "log_tau", "log_peak_accel", "log_peak_jerk"],
    ("physics", "sc"): ["v1_m_s", "dv_m_s", "log_tau", "log_peak_accel", "log_peak_jerk", "role"],
}


def features(kind: str, strategy: str, v1_m_s, magnitude, tau_s, role) -> np.ndarray:
    """Feature matrix ``(n, k)`` of one feature set (see the module docstring)."""
    v1, mag, tau, rl = (np.asarray(x, dtype=float).ravel() for x in (v1_m_s, magnitude, tau_s, role))
    if kind == "paper":
        cols = [v1, mag]
    elif kind == "raw":
        cols = [v1, mag, tau] + ([rl] if strategy == "sc" else [])
    elif kind == "physics":
        acc, jerk = peak_planned_derivatives(strategy, v1, mag, tau)
        cols = [v1, mag, np.log(tau), np.log(acc + _EPS_ACCEL), np.log(jerk + _EPS_ACCEL)]
        cols += [rl] if strategy == "sc" else []
    else:
        raise ValueError(f"feature set {kind!r} is not allowed; use paper, raw or physics")
    return np.stack(cols, axis=-1)


# ----------------------------------------------------------------------------------------
# Threads


@functools.lru_cache(maxsize=1)
def _threadpool_controller():
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def single_thread():
    """Context limiting OpenMP (HistGradientBoosting) to one thread.

    On the 2-core machine, with other processes (simulation workers, training) busy, OpenMP's
    2 threads oversubscribe the cores and a predict or fit can slow down by orders of
    magnitude; one thread is about half the best-case speed and never degrades. Results do
    not depend on the thread count.
    """
    return _threadpool_controller().limit(limits=1, user_api="openmp")


# ----------------------------------------------------------------------------------------
# Candidate models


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


def sha256_file(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()




def _versions() -> dict:
    import scipy
    import sklearn
    import skops

    return {"scikit-learn": sklearn.__version__, "skops": skops.__version__,
            "numpy": np.__version__, "scipy": scipy.__version__}


def fit(data_dir: str | os.PathLike = DEFAULT_DATA_DIR, out_dir: str | os.PathLike = DEFAULT_MODELS_DIR,
        *, seed: int = 0, strategies=("dc", "sc"), progress: bool = False) -> dict:
    """Cross-validate every candidate, refit the best full-feature model per strategy on all
    data and save it (skops + JSON sidecar); write ``metrics.json``. Returns the metrics."""
    import skops.io as sio

    data_dir, out_dir = Path(data_dir), Path(out_dir)
    metrics: dict = {"seed": seed, "cv": f"StratifiedKFold(n_splits={CV_FOLDS}, shuffle=True, "
                     "random_state=seed)", "label": "1 = unflyable", "strategies": {}}
    for strategy in strategies:
        csv_path = default_csv_path(strategy, data_dir)
        data = read_csv(csv_path)
        y = data["label"].astype(int)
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
        out_dir.mkdir(parents=True, exist_ok=True)
        with atomic_path(model_path) as tmp:
            sio.dump(model, tmp)
        meta = {
            "strategy": strategy,
            "model": best["model"],
            "features": best["features"],
            "feature_names": best["feature_names"],
            "label": "1 = unflyable",
            "model_file": model_path.name,
            "model_sha256": sha256_file(model_path),
            "training_csv": csv_path.name,
            "training_csv_sha256": sha256_file(csv_path),
            "n_samples": int(y.size),
            "n_unflyable": int(y.sum()),
            "seed": seed,
            "cv_misclassification": best["misclassification"],
            "cv_confusion_matrix": best["confusion_matrix"],
            "selection": "lowest 10-fold CV misclassification among full-feature candidates",
            "versions": _versions(),
            "trusted_types": sorted(sio.get_untrusted_types(file=model_path)),
        }
        write_text_atomic(out_dir / f"flyability_{strategy}.json", json.dumps(meta, indent=2) + "\n")
        paper_row = next(r for r in rows if r["features"] == "paper")
        metrics["strategies"][strategy] = {
            "training_csv": csv_path.name,
            "training_csv_sha256": meta["training_csv_sha256"],
            "n_samples": int(y.size),
            "n_unflyable": int(y.sum()),
            "paper_reported_misclassification": PAPER_MISCLASSIFICATION[strategy],
            "paper_features_misclassification": paper_row["misclassification"],
            "best_full_features": {"model": best["model"], "features": best["features"],
                                   "misclassification": best["misclassification"]},
            "candidates": rows,
        }
    metrics["versions"] = _versions()
    write_text_atomic(out_dir / "metrics.json", json.dumps(metrics, indent=2) + "\n")
    return metrics


# ----------------------------------------------------------------------------------------
# Safe loading


def _schema_types(path: Path) -> set[str]:
    """All ``module.Class`` names mentioned in a skops file's schema."""
    try:
        with zipfile.ZipFile(path) as zf:
            schema = json.loads(zf.read("schema.json"))
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError) as exc:
        raise ModelFileError(f"{path}: not a readable skops file ({exc})") from exc
    found: set[str] = set()

    def walk(node):
        if isinstance(node, dict):
            if "__module__" in node and "__class__" in node:
                found.add(f"{node['__module__']}.{node['__class__']}")
            for v in node.values():
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)

    walk(schema)
    return found


def load_model_file(model_path: str | os.PathLike, meta: dict | None = None, *,
                    allow_version_mismatch: bool = False):
    """Load one skops model after the hash, type and version checks (ModelFileError)."""
    import sklearn
    import skops.io as sio

    model_path = Path(model_path)
    if meta is not None:
        digest = sha256_file(model_path)
        if digest != meta.get("model_sha256"):
            raise ModelFileError(
                f"{model_path}: SHA-256 {digest} does not match the metadata's "
                f"{meta.get('model_sha256')}; the file was modified or replaced (refit it)")
        trained = meta.get("versions", {}).get("scikit-learn")
        if trained != sklearn.__version__:
            msg = (f"{model_path}: trained with scikit-learn {trained}, running "
                   f"{sklearn.__version__}; refit with `drake-ca classifier fit`")
            if not allow_version_mismatch:
                raise ModelFileError(msg)
            warnings.warn(msg, stacklevel=2)
    unknown = sorted(_schema_types(model_path) - set(ALLOWED_TYPES))
    if unknown:
        raise ModelFileError(f"{model_path}: contains types outside the allowed list: {unknown}")
    untrusted = sorted(set(sio.get_untrusted_types(file=model_path)) - set(TRUSTED_TYPES))
    if untrusted:
        raise ModelFileError(f"{model_path}: contains untrusted types: {untrusted}")
    return sio.load(model_path, trusted=list(TRUSTED_TYPES))


# ----------------------------------------------------------------------------------------
# Fast prediction (same results as the sklearn model, vectorised numpy)


def _fast_decision(model):
    """A numpy ``x -> score`` with ``score > 0`` <=> class 1, or None if not supported."""
    from sklearn.linear_model import LogisticRegression
    from sklearn.pipeline import Pipeline
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import SVC

    if not (isinstance(model, Pipeline) and len(model.steps) == 2
            and isinstance(model.steps[0][1], StandardScaler)):
        return None
    scaler, est = model.steps[0][1], model.steps[1][1]
    if list(est.classes_) != [0, 1]:
        return None
    mean = scaler.mean_.copy()
    scale = scaler.scale_.copy()
    if isinstance(est, LogisticRegression):
        w, b = est.coef_[0].copy(), float(est.intercept_[0])
        return lambda x: ((x - mean) / scale) @ w + b
    if isinstance(est, SVC) and est.kernel in ("poly", "rbf"):
        sv = est.support_vectors_.copy()
        # sklearn's binary decision_function is -(libsvm's) for classes_ [0, 1]
        coef = -est._dual_coef_[0].copy()
        b = -float(est._intercept_[0])
        gamma, coef0, degree = float(est._gamma), float(est.coef0), int(est.degree)
        if est.kernel == "poly":
            def dec(x):
                z = (x - mean) / scale
                return (gamma * (z @ sv.T) + coef0) ** degree @ coef + b
        else:
            sv_sq = np.sum(sv**2, axis=1)

            def dec(x):
                z = (x - mean) / scale
                d2 = np.sum(z**2, axis=1)[:, None] + sv_sq[None, :] - 2.0 * (z @ sv.T)
                return np.exp(-gamma * np.maximum(d2, 0.0)) @ coef + b
        return dec
    return None


@dataclass
class _StrategyModel:
    strategy: str
    model: object
    meta: dict
    fast: object

    def matrix(self, v1, mag, tau, role) -> np.ndarray:
        return features(self.meta["features"], self.strategy, v1, mag, tau, role)

    def score(self, x: np.ndarray) -> np.ndarray:
        """Decision score; > 0 predicts unflyable (probability - 0.5 for probabilistic models)."""
        if self.fast is not None:
            return self.fast(x)
        with single_thread():
            if hasattr(self.model, "decision_function"):
                return np.asarray(self.model.decision_function(x), dtype=float)
            return self.model.predict_proba(x)[:, 1] - 0.5

    def unflyable(self, x: np.ndarray) -> np.ndarray:
        if self.fast is not None:
            return self.fast(x) > 0.0
        with single_thread():
            return np.asarray(self.model.predict(x)) == 1


_BATCH = 65536


class FlyabilityModel:
    """The committed flyability classifiers behind the :mod:`drake_ca.policy` predicate.

    ``model(strategy, v1_m_s, magnitude, tau_s, role)`` returns a bool array (True =
    flyable), vectorised over broadcastable arrays; ``strategy`` is 0/1 (SC/DC) codes or
    'sc'/'dc'. Inputs are validated (ValueError naming value and range).
    """

    def __init__(self, models: dict[str, _StrategyModel], models_dir: Path,
                 config: EncounterConfig | None = None) -> None:
        self.models = models
        self.models_dir = models_dir
        self.config = config or EncounterConfig()

    @classmethod
    def load(cls, models_dir: str | os.PathLike = DEFAULT_MODELS_DIR, *,
             allow_version_mismatch: bool = False, fast: bool = True) -> FlyabilityModel:
        models_dir = Path(models_dir)
        models = {}
        for strategy in ("dc", "sc"):
            meta_path = models_dir / f"flyability_{strategy}.json"
            if not meta_path.exists():
                raise ModelFileError(f"{meta_path}: metadata missing; run `drake-ca classifier fit`")
            meta = json.loads(meta_path.read_text())
            model = load_model_file(models_dir / meta["model_file"], meta,
                                    allow_version_mismatch=allow_version_mismatch)
            models[strategy] = _StrategyModel(strategy, model, meta, _fast_decision(model) if fast else None)
        return cls(models, models_dir)

    def _validate(self, strategy, v1_m_s, magnitude, tau_s, role):
        strategy = np.asarray(strategy)
        if strategy.dtype.kind in "US":
            codes = np.vectorize(lambda s: STRATEGY_CODES.get(str(s).lower(), -1))(strategy) \
                if strategy.size else strategy.astype(int)
        else:
            codes = strategy
        codes = np.asarray(codes)
        bad = ~np.isin(codes, (0, 1))
        if np.any(bad):
            first = np.broadcast_to(np.asarray(strategy), bad.shape)[bad].ravel()[0].item()
            raise ValueError(f"strategy={first!r} is not allowed; "
                             "use 0 / 'sc' or 1 / 'dc'")
        v1, mag, tau, rl = (np.asarray(a, dtype=float) for a in (v1_m_s, magnitude, tau_s, role))
        for name, arr in (("v1_m_s (speed)", v1), ("magnitude", mag), ("tau_s", tau), ("role", rl)):
            if not np.all(np.isfinite(arr)):
                check_finite(name, float(arr[~np.isfinite(arr)].ravel()[0]))
        codes, v1, mag, tau, rl = np.broadcast_arrays(codes, v1, mag, tau, rl)
        check_range("v1_m_s (speed)", v1, 0.0, math.inf, low_open=True)
        check_range("tau_s", tau, 0.0, math.inf, low_open=True)
        dc = codes == 1
        lo, hi = magnitude_range("dc", self.config)
        if np.any(dc):
            check_range("magnitude (phi, deg)", mag[dc], lo, hi)
        lo, hi = magnitude_range("sc", self.config)
        if np.any(~dc):
            check_range("magnitude (dV, m/s)", mag[~dc], lo, hi)
            if not np.all(np.isin(rl[~dc], (-1.0, 1.0))):
                raise ValueError(f"role={rl[~dc][~np.isin(rl[~dc], (-1.0, 1.0))][0]:g} is not "
                                 "allowed for SC; use +1 (speeds up first) or -1 (slows first)")
        return codes, v1, mag, tau, rl

    def _apply(self, what: str, strategy, v1_m_s, magnitude, tau_s, role) -> np.ndarray:
        codes, v1, mag, tau, rl = self._validate(strategy, v1_m_s, magnitude, tau_s, role)
        shape = codes.shape
        codes, v1, mag, tau, rl = (a.ravel() for a in (codes, v1, mag, tau, rl))
        out = np.empty(codes.size, dtype=bool if what == "unflyable" else float)
        for name, code in STRATEGY_CODES.items():
            idx = np.flatnonzero(codes == code)
            if idx.size == 0:
                continue
            sm = self.models[name]
            for start in range(0, idx.size, _BATCH):
                sl = idx[start:start + _BATCH]
                x = sm.matrix(v1[sl], mag[sl], tau[sl], rl[sl])
                out[sl] = sm.unflyable(x) if what == "unflyable" else sm.score(x)
        return out.reshape(shape)

    def __call__(self, strategy, v1_m_s, magnitude, tau_s, role) -> np.ndarray:
        """True where the maneuver is predicted flyable."""
        return ~self._apply("unflyable", strategy, v1_m_s, magnitude, tau_s, role)

    is_flyable = __call__

    def score(self, strategy, v1_m_s, magnitude, tau_s, role) -> np.ndarray:
        """The model's decision score; > 0 means predicted unflyable."""
        return self._apply("score", strategy, v1_m_s, magnitude, tau_s, role)

    def sklearn_unflyable(self, strategy: str, v1_m_s, magnitude, tau_s, role) -> np.ndarray:
        """Reference prediction through the sklearn model's own ``predict`` (for checks)."""
        sm = self.models[check_strategy(strategy)]
        return np.asarray(sm.model.predict(sm.matrix(v1_m_s, magnitude, tau_s, role))) == 1


@functools.lru_cache(maxsize=1)
def default_flyability() -> FlyabilityModel:
    """The committed models (loaded once, cached)."""
    return FlyabilityModel.load(DEFAULT_MODELS_DIR)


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
    from drake_ca.flyability_data import generate

    executor, client = None, None
    if args.dask_scheduler:
        from distributed import Client

        client = Client(args.dask_scheduler)
        executor = client.get_executor()
    try:
        t0 = time.perf_counter()
        results = generate(args.strategy, args.samples, seed=args.seed, workers=args.workers,
                           executor=executor, out=args.out, progress=not args.no_progress)
        wall = time.perf_counter() - t0
    finally:
        if client is not None:
            client.close()
    for name, rows in results.items():
        n_bad = sum(r["label"] for r in rows)
        print(f"{name}: {len(rows)} samples, {n_bad} unflyable -> {default_csv_path(name, args.out)}")
    print(f"wall time {wall:.1f} s")
    return 0


def _cmd_fit(args) -> int:
    metrics = fit(args.data, args.out, seed=args.seed, progress=not args.json)
    if args.json:
        print(json.dumps(metrics, indent=2))
        return 0
    print(metrics_table(metrics))
    return 0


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
    parser = argparse.ArgumentParser(prog="python -m drake_ca.classifier")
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
