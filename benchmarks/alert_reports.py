"""Closed form: what the alert confirmation does to near misses and to conflicts, by its report count.

The model (docs/safety.md, "Unnecessary maneuvers"): each UAV checks its noisy prediction of the
miss every sensor tick, K times between the range crossing and the closest approach; each check's
error is independent and Gaussian with std sigma. A UAV decides at the first check below d_col
(a predicted collision), or at the N-th of N consecutive checks below the conflict distance
c = d_col + margin (``ProtocolConfig.alert_reports`` = N). A near miss (true miss d, uniform over
(d_col, 3 d_col]) maneuvers when either UAV decides. sigma is fitted so that N = 1 gives the
committed campaign's share (28.2 %, training/campaign_protocol); K is the typical number of checks
(t_go ~ 0.7 s at 10 ms). For conflicts it gives how many checks the decision takes.

Run: python benchmarks/alert_reports.py [--checks 70] [--rate 0.282]
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.optimize import brentq
from scipy.stats import norm

D_COL_M, CONFLICT_M = 1.42, 1.92


def decision_chain(d_m: float, sigma_m: float, n: int, k: int) -> np.ndarray:
    """P(decided by check j), j = 1..k, for a true miss ``d_m``: a Markov chain on the current run
    of checks in the margin."""
    p_low = norm.cdf((D_COL_M - d_m) / sigma_m)
    p_mid = norm.cdf((CONFLICT_M - d_m) / sigma_m) - p_low
    state = np.zeros(n)
    state[0] = 1.0
    done, out = 0.0, np.empty(k)
    for j in range(k):
        done += state.sum() * p_low + state[-1] * p_mid
        new = np.zeros(n)
        new[0] = state.sum() * (1.0 - p_low - p_mid)
        new[1:] = state[:-1] * p_mid
        state, out[j] = new, done
    return out


def maneuver_share(sigma_m: float, n: int, k: int, grid: int = 300) -> float:
    """The share of near misses (uniform over (d_col, 3 d_col]) on which either UAV decides."""
    one = np.array([decision_chain(d, sigma_m, n, k)[-1] for d in np.linspace(D_COL_M, 3.0 * D_COL_M, grid)])
    return float(np.mean(1.0 - (1.0 - one) ** 2))


def mean_checks(d_m: float, sigma_m: float, n: int, k: int = 400) -> float:
    """The mean number of checks to the decision of a conflict at ``d_m`` (it is certain by k)."""
    decided = decision_chain(d_m, sigma_m, n, k)
    return float(1.0 + np.sum(1.0 - decided[:-1]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checks", type=int, default=70, help="checks between the range crossing and the closest approach")
    ap.add_argument("--rate", type=float, default=0.282, help="the share with one report (fits sigma)")
    a = ap.parse_args()
    sigma = brentq(lambda s: maneuver_share(s, 1, a.checks) - a.rate, 0.01, 1.0)
    print(f"sigma of one check's predicted miss (fitted): {sigma:.3f} m over {a.checks} checks")
    for n in (1, 2, 3, 4, 5):
        print(f"alert_reports = {n}: {100 * maneuver_share(sigma, n, a.checks):.1f} % of near misses maneuver")
    print(f"the floor (every near miss below {CONFLICT_M} m, none above): {100 * (CONFLICT_M - D_COL_M) / (2 * D_COL_M):.1f} %")
    for scale, label in ((1.0, "nominal"), (10.0, "sigma_p 1 m (10 x)")):
        for d in (1.0, 1.3):
            checks = ", ".join(f"N={n} {mean_checks(d, scale * sigma, n):.2f}" for n in (1, 3))
            print(f"{label}: a conflict at {d} m is decided after a mean of {checks} checks")


if __name__ == "__main__":
    main()
