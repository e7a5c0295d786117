"""The intervals every campaign report states: 95 % Clopper-Pearson for proportions, the exact
(Garwood) Poisson interval for rates per exposure (per flight hour).

Both are exact (conservative) intervals: the upper end with 0 events is the bound a target is
checked against (3.69 / exposure for a rate, about 3 / n for a proportion).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.stats import binomtest, chi2


def clopper_pearson(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Exact binomial interval of k successes in n trials (scipy)."""
    if n <= 0:
        return (math.nan, math.nan)
    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=confidence, method="exact")
    return (float(ci.low), float(ci.high))


def proportion(hits: np.ndarray, weights: np.ndarray | None = None) -> dict:
    """Point estimate and 95 % Clopper-Pearson interval (Kish effective n with weights)."""
    hits = np.asarray(hits, dtype=bool)
    n = int(hits.size)
    if n == 0:
        return {"n": 0, "k": 0, "p": None, "ci95": [None, None]}
    if weights is None or np.all(weights == 1.0):
        k = int(hits.sum())
        lo, hi = clopper_pearson(k, n)
        return {"n": n, "k": k, "p": k / n, "ci95": [lo, hi]}
    w = np.asarray(weights, dtype=float)
    p = float(np.sum(w * hits) / np.sum(w))
    n_eff = float(np.sum(w) ** 2 / np.sum(w * w))
    lo, hi = clopper_pearson(round(p * n_eff), max(1, round(n_eff)))
    return {"n": n, "k": int(hits.sum()), "p": p, "n_eff": n_eff, "ci95": [lo, hi], "weighted": True}


def poisson_rate(k: int, exposure: float, confidence: float = 0.95) -> dict:
    """k events over ``exposure`` (e.g. flight hours): the rate and its exact (Garwood) interval,
    ``[chi2(a/2, 2k) / 2, chi2(1 - a/2, 2k + 2) / 2] / exposure``."""
    k, exposure = int(k), float(exposure)
    if exposure <= 0.0:
        return {"k": k, "exposure": exposure, "rate": None, "ci95": [None, None]}
    a = 1.0 - confidence
    lo = 0.0 if k == 0 else float(chi2.ppf(a / 2.0, 2 * k)) / 2.0
    hi = float(chi2.ppf(1.0 - a / 2.0, 2 * k + 2)) / 2.0
    return {"k": k, "exposure": exposure, "rate": k / exposure, "ci95": [lo / exposure, hi / exposure]}


def json_safe(obj):
    """A JSON-safe copy: NaN and infinities -> None, numpy scalars -> Python, tuples -> lists."""
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


__all__ = ["clopper_pearson", "json_safe", "poisson_rate", "proportion"]
