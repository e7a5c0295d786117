"""Flyability classifier features, computed in numpy from the maneuver parameters.

The persisted models only see the resulting matrix, so no project code is stored in a model
file. Feature sets:

* ``paper``: (V1, magnitude) -- the paper's features (tau omitted).
* ``raw``: (V1, magnitude, tau[, role for SC]).
* ``physics``: (V1, magnitude, log tau, log a_peak, log j_peak[, role]) where a_peak and
  j_peak are the exact peak planned acceleration and jerk of the min-snap maneuver. The
  maneuver is the straight line plus ``offset x bump(t)``, the offset is ``tau V tan(phi)``
  (DC) or ``dV tau`` (SC), and the bump depends only on ``rho = t_r / tau``, so
  ``a_peak = M / tau * G2(rho)`` and ``j_peak = M / tau^2 * G3(rho)`` with ``M = V tan(phi)``
  or ``dV``; ``G2`` and ``G3`` are tabulated once from :func:`drake_ca.core.minsnap.bump_from_ratio`
  and interpolated (vectorised).

Both ``raw`` and ``physics`` are functions of the full maneuver shape (V1, strategy,
magnitude, tau, role): "full features".

Also here: :func:`single_thread`, the OpenMP limit every fit and predict runs under.
:mod:`drake_ca.flyability.classifier` re-exports the public names.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from drake_ca.core.config import EncounterConfig
from drake_ca.core.minsnap import bump_from_ratio

_EPS_ACCEL = 1e-3
"""Floor (m/s^2, m/s^3) added before the logarithms of a_peak and j_peak (magnitude 0)."""


# ----------------------------------------------------------------------------------------
# Features


@functools.lru_cache(maxsize=4)
def _bump_peak_tables(reaction_time_s: float):
    """log rho grid and log G2, log G3 (peak |bump''|, |bump'''| in tau units)."""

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
    """Peak planned acceleration and jerk, vectorised.

    The bump's peak second and third derivatives (801 samples per segment) are tabulated
    over log rho and interpolated; ``separation.peak_bump_acceleration`` is the exact one.
    """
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
