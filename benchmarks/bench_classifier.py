"""Benchmark: flyability predictions per second of the committed classifiers.

Run: ``python benchmarks/bench_classifier.py`` (prints one line per strategy and batch size,
plus the sklearn ``predict`` alone and the feature computation alone for the largest batch).
The target is >= 100,000 predictions per second through ``FlyabilityModel.__call__``
(validation + features + model), for the batch sizes training uses (thousands and up).
"""

from __future__ import annotations

import time

import numpy as np

from drake_ca.flyability.classifier import committed_classifier, features

BATCHES = (100, 1_000, 10_000, 100_000, 1_000_000)
CASES = (("dc", 1, 30.0, 0.0), ("sc", 0, 5.0, 1.0))


def _rate(fn, n: int, min_time_s: float = 0.5) -> float:
    fn()  # warm up
    calls, start = 0, time.perf_counter()
    while True:
        fn()
        calls += 1
        elapsed = time.perf_counter() - start
        if elapsed >= min_time_s:
            return calls * n / elapsed


def _bench_strategy(fm, name: str, code: int, hi: float, role: float, rng) -> None:
    sm = fm.models[name]
    print(f"{name.upper()}: {sm.meta['model']} on {sm.meta['features']} features "
          f"(fast numpy path: {sm.fast is not None})")

    def inputs(n):
        return (rng.uniform(5, 25, n), rng.uniform(0, hi, n),
                np.exp(rng.uniform(np.log(0.05), np.log(9.9), n)))

    for n in BATCHES:
        v, m, t = inputs(n)
        rate = _rate(lambda v=v, m=m, t=t: fm(code, v, m, t, role), n)
        print(f"  batch {n:>9,d}: {rate:>12,.0f} predictions/s")
    n = BATCHES[-1]
    v, m, t = inputs(n)
    x = features(sm.meta["features"], name, v, m, t, np.full(n, role))
    model_rate = _rate(lambda: sm.model.predict(x), n)
    feature_rate = _rate(lambda: features(sm.meta["features"], name, v, m, t, np.full(n, role)), n)
    print(f"  batch {n:,d}: sklearn predict alone {model_rate:,.0f} /s, "
          f"features alone {feature_rate:,.0f} /s")


def main() -> None:
    fm = committed_classifier()
    rng = np.random.default_rng(0)
    for name, code, hi, role in CASES:
        _bench_strategy(fm, name, code, hi, role, rng)


if __name__ == "__main__":
    main()
