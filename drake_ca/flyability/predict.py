"""The flyability predictor: :class:`FlyabilityModel`, the classifiers of one models folder.

``FlyabilityModel.load(models_dir)`` loads both strategies' models through the checks of
:func:`drake_ca.flyability.store.load_model_file` and answers the :mod:`drake_ca.core.policy`
flyability interface ``is_flyable(strategy, v1_m_s, magnitude, tau_s, role) -> bool array``
(True = flyable), vectorised and validated. For scaled SVC and logistic pipelines a numpy
decision function (:func:`_fast_decision`) replaces sklearn's, with the same results.
:mod:`drake_ca.flyability.classifier` re-exports the public names. Which veto a name such as
``"classifier"`` or ``"flat"`` means is :mod:`drake_ca.flyability.spec`.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drake_ca.core.config import EncounterConfig
from drake_ca.core.errors import check_finite, check_range
from drake_ca.flyability.features import features, single_thread
from drake_ca.flyability.samples import check_strategy, magnitude_range
from drake_ca.flyability.store import (
    DEFAULT_MODELS_DIR,
    ModelFileError,
    load_model_file,
    read_sidecar,
)

STRATEGY_CODES = {"sc": 0, "dc": 1}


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
    """The committed flyability classifiers behind the :mod:`drake_ca.core.policy` predicate.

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
            if not models_dir.is_dir():
                raise ModelFileError(f"{models_dir}: no such models folder")
            meta = read_sidecar(models_dir / f"flyability_{strategy}.json")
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


def sampled_domain() -> dict[str, tuple[float, float]]:
    """The (V1, tau) box the flyability samples were drawn from; outside it a prediction
    is an extrapolation (the magnitude range is the strategy's whole range)."""
    from drake_ca.flyability.samples import SPEED_RANGE_M_S, TAU_RANGE_S

    return {"v1_m_s": tuple(SPEED_RANGE_M_S), "tau_s": tuple(TAU_RANGE_S)}


def extrapolated(v1_m_s, tau_s) -> np.ndarray:
    """True where (V1, tau) lies outside :func:`sampled_domain` (so the model extrapolates)."""
    dom = sampled_domain()
    v1, tau = np.broadcast_arrays(np.asarray(v1_m_s, dtype=float), np.asarray(tau_s, dtype=float))
    (v_lo, v_hi), (t_lo, t_hi) = dom["v1_m_s"], dom["tau_s"]
    return ~((v1 >= v_lo) & (v1 <= v_hi) & (tau >= t_lo) & (tau <= t_hi))
