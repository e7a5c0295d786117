"""Closed form: the share of near misses that maneuver, by the alert confirmation's report count.

The model (docs/safety.md, "Unnecessary maneuvers"): each UAV checks its noisy prediction of the
miss every sensor tick, K times between the range crossing and the closest approach; each check's
error is independent and Gaussian with std sigma; a UAV decides at the first run of N consecutive
checks below the conflict distance c = d_col + margin. A near miss (true miss d, uniform over
(d_col, 3 d_col]) maneuvers when either UAV decides. sigma is fitted so that N = 1 gives the
committed campaign's rate (28.2 %, training/campaign_protocol); K is the typical number of checks
(t_go ~ 0.7 s at 10 ms).

Run: python benchmarks/alert_reports.py [--checks 70] [--rate 0.282]
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.optimize import brentq
from scipy.stats import norm

D_COL_M, CONFLICT_M = 1.42, 1.92


def p_run(p: np.ndarray, n: int, k: int) -> np.ndarray:
    """P(some run of ``n`` consecutive successes in ``k`` Bernoulli(p) trials), exactly (a Markov
    chain on the current run length)."""
    p = np.atleast_1d(p).astype(float)
    state = np.zeros((p.size, n))
    state[:, 0] = 1.0
    done = np.zeros(p.size)
    for _ in range(k):
        new = np.zeros_like(state)
        new[:, 0] = state.sum(axis=1) * (1.0 - p)
        new[:, 1:] = state[:, :-1] * p[:, None]
        done += state[:, -1] * p
        state = new
    return done


def maneuver_share(sigma_m: float, n: int, k: int, grid: int = 400) -> float:
    """The share of near misses (uniform over (d_col, 3 d_col]) on which either UAV decides."""
    d = np.linspace(D_COL_M, 3.0 * D_COL_M, grid)
    one = p_run(norm.cdf((CONFLICT_M - d) / sigma_m), n, k)
    return float(np.mean(1.0 - (1.0 - one) ** 2))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checks", type=int, default=70, help="checks between the range crossing and the closest approach")
    ap.add_argument("--rate", type=float, default=0.282, help="the share with one report (fits sigma)")
    a = ap.parse_args()
    sigma = brentq(lambda s: maneuver_share(s, 1, a.checks) - a.rate, 0.01, 1.0)
    print(f"sigma of one check's predicted miss (fitted): {sigma:.3f} m over {a.checks} checks")
    floor = (CONFLICT_M - D_COL_M) / (2.0 * D_COL_M)
    for n in (1, 2, 3, 4, 5):
        print(f"alert_reports = {n}: {100 * maneuver_share(sigma, n, a.checks):.1f} % of near misses maneuver")
    print(f"the floor (every near miss below {CONFLICT_M} m, none above): {100 * floor:.1f} %")
    for d in (1.0, 1.3, 1.42):  # a conflict: the chance that the first n checks are not all below c
        p = norm.cdf((CONFLICT_M - d) / sigma)
        print(f"a conflict at {d} m: P(one check above c) = {1 - p:.1e}; with 3 reports, P(the decision a check late or more) = {1 - p**3:.1e}")


if __name__ == "__main__":
    main()
