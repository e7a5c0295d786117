"""Plan feasibility from differential flatness, batched: a flyability predicate in closed form.

A planned maneuver is the original line plus ``offset x bump(t)`` (:mod:`drake_ca.core.maneuvers`),
so its acceleration, jerk and snap are the offset times the bump's 2nd to 4th derivatives.
From those the flat inverse (:func:`drake_ca.core.flat_inverse.flat_rotor_thrusts`) gives the
rotor thrusts that fly the plan exactly; the plan is *feasible* when every thrust stays in
``[margin u_max, (1 - margin) u_max]`` at every sample time.

:class:`FlatFlyability` answers the flyability interface of :mod:`drake_ca.core.policy`
(``is_flyable(strategy, v1_m_s, magnitude, tau_s, role[, heading_change_deg]) -> bool``) for
all three strategies, including the combined ``sc+dc`` maneuver that has no classifier. The
thrusts do not depend on the heading (the plant is symmetric about z once the nose is set
relative to the heading), so every plan is evaluated flying along +x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from drake_ca.core.airframe import NOSE_YAW_OFFSET_RAD
from drake_ca.core.config import EncounterConfig
from drake_ca.core.errors import check_range
from drake_ca.core.flat_inverse import flat_rotor_thrusts
from drake_ca.core.minsnap import bump_from_ratio
from drake_ca.core.policy import DC, SC, SCDC
from drake_ca.core.portable import exp, ipow, log, powers, tan

FLAT_FLYABILITY_VERSION = 2
"""Bumped whenever the predicate's answers change (recorded in training provenance)."""
PLANT_YAW_ALONG_X_RAD = -NOSE_YAW_OFFSET_RAD
"""Plant yaw of the X airframe flying along +x (heading - 45 deg, :mod:`drake_ca.core.airframe`)."""


def _segment_rows(points: int, order: int) -> np.ndarray:
    """(points, 8): d^order/ds^order of s^i at ``points`` uniform s in [0, 1]."""
    s = np.linspace(0.0, 1.0, points)
    i = np.arange(8)
    fall = np.array([math.perm(k, order) for k in i], dtype=float)
    return fall * powers(s, 8)[:, np.maximum(i - order, 0)]


@dataclass(frozen=True)
class FlatFlyability:
    """Exact rotor-thrust feasibility of planned maneuvers (see the module docstring).

    Args:
        config: Encounter configuration (vehicle, reaction time).
        margin_fraction: Fraction of ``u_max`` kept free at both thrust limits.
        points_per_segment: Samples per min-snap segment (4 segments per plan).
    """

    config: EncounterConfig = field(default_factory=EncounterConfig)
    margin_fraction: float = 0.05
    points_per_segment: int = 24

    def __post_init__(self) -> None:
        check_range("margin_fraction", self.margin_fraction, 0.0, 0.5, high_open=True)
        check_range("points_per_segment", self.points_per_segment, 2, 1000)

    def peak_thrust_fractions(self, strategy, v1_m_s, magnitude, tau_s, role, heading_change_deg=None):
        """``(min, max)`` over the plan of the rotor thrusts divided by ``u_max``, per plan."""
        strategy, v1, mag, tau, role = (np.atleast_1d(np.asarray(x, dtype=float)) for x in
                                        (strategy, v1_m_s, magnitude, tau_s, role))
        strategy, v1, mag, tau, role = np.broadcast_arrays(strategy, v1, mag, tau, role)
        dv = np.where(strategy == DC, 0.0, mag)
        phi = np.where(strategy == DC, mag, 0.0)
        if heading_change_deg is not None:
            heading = np.broadcast_to(np.asarray(heading_change_deg, dtype=float), mag.shape)
            phi = np.where(strategy == SCDC, heading, phi)
        role = np.where(strategy == DC, 0.0, role)
        n = v1.size
        lo, hi = np.full(n, np.inf), np.full(n, -np.inf)
        if n == 0:
            return lo, hi
        t_r = self.config.reaction_time_s
        off = np.stack([role * dv * tau, tau * v1 * tan(np.radians(phi))], axis=-1)  # (n, 2)
        bump = bump_from_ratio(t_r / tau)  # (n, 4, 8), normalised time per segment
        h = np.stack([np.full(n, t_r), tau, tau, tau], axis=-1)  # (n, 4)
        veh = self.config.vehicle
        u_max = veh.max_rotor_thrust_n
        p = self.points_per_segment
        rows = [_segment_rows(p, k) for k in (2, 3, 4)]
        chunk = max(1, 200_000 // (4 * p))
        for start in range(0, n, chunk):
            sl = slice(start, min(n, start + chunk))
            derivs = []
            for k, r in zip((2, 3, 4), rows, strict=True):
                # d^k bump / dt^k at the samples: (m, 4, p), then times the offset: (m*4*p, 3)
                b = np.einsum("pc,msc->msp", r, bump[sl]) / ipow(h[sl][:, :, None], k)
                d = b[..., None] * off[sl][:, None, None, :]
                d = np.concatenate([d, np.zeros(d.shape[:-1] + (1,))], axis=-1)
                derivs.append(d.reshape(-1, 3))
            u = flat_rotor_thrusts(*derivs, yaw_rad=PLANT_YAW_ALONG_X_RAD, vehicle=veh,
                                   include_yaw_moment=False).reshape(-1, 4 * p * 4) / u_max
            lo[sl], hi[sl] = u.min(axis=1), u.max(axis=1)
        return lo, hi

    def excess(self, strategy, v1_m_s, magnitude, tau_s, role, heading_change_deg=None) -> np.ndarray:
        """Thrust excess ``max(max u / u_max - 1, -min u / u_max)`` per plan (<= 0: within limits).

        For the paper's SC and DC at one speed (training and the r* search fly every plan at
        the cruise speed) it is read from a table of exact values over (magnitude, log tau),
        built once per process and speed (:func:`_excess_table`), and interpolated bilinearly;
        elsewhere (other speeds, the combined maneuver, tau off the table) it is computed
        exactly. The interpolation error is far below the measured gap between the largest
        excess that still flew and the smallest that failed (3.2 % of u_max, docs/agile.md).
        """
        strategy, v1, mag, tau, role = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in
                                                              (strategy, v1_m_s, magnitude, tau_s, role)))
        shape = strategy.shape
        strategy, v1, mag, tau, role = (x.ravel() for x in (strategy, v1, mag, tau, role))
        out = np.empty(strategy.size)
        exact = np.ones(strategy.size, dtype=bool)
        if heading_change_deg is None and strategy.size >= TABLE_MIN_BATCH and np.all(v1 == v1[0]):
            for code, r in ((DC, 0.0), (SC, 1.0), (SC, -1.0)):
                sel = (strategy == code) & ((role == r) if code == SC else True)
                sel &= (tau >= TABLE_TAU_S[0]) & (tau <= TABLE_TAU_S[1])
                if np.any(sel):
                    out[sel] = _interpolate(self._table(code, r, float(v1[0])), mag[sel], tau[sel])
                    exact[sel] = False
        if np.any(exact):
            heading = None if heading_change_deg is None else np.broadcast_to(
                np.asarray(heading_change_deg, dtype=float), shape).ravel()[exact]
            lo, hi = self.peak_thrust_fractions(strategy[exact], v1[exact], mag[exact], tau[exact], role[exact],
                                                heading)
            out[exact] = np.maximum(hi - 1.0, -lo)
        return out.reshape(shape)

    def _table(self, code: int, role: float, v1: float):
        key = (self, code, role, v1)
        if key not in _TABLES:
            limit = self.config.max_heading_change_deg if code == DC else self.config.max_speed_change_m_s
            mags = np.linspace(0.0, limit, TABLE_MAGNITUDES)
            log_tau = np.linspace(math.log(TABLE_TAU_S[0]), math.log(TABLE_TAU_S[1]), TABLE_TAUS)
            mg, lt = np.meshgrid(mags, log_tau, indexing="ij")
            lo, hi = self.peak_thrust_fractions(np.full(mg.size, code), v1, mg.ravel(), exp(lt.ravel()),
                                                np.full(mg.size, role))
            _TABLES[key] = (mags, log_tau, np.maximum(hi - 1.0, -lo).reshape(mg.shape))
        return _TABLES[key]

    def __call__(self, strategy, v1_m_s, magnitude, tau_s, role, heading_change_deg=None) -> np.ndarray:
        """True where the plan's rotor thrusts stay inside the limits with the margin."""
        return self.excess(strategy, v1_m_s, magnitude, tau_s, role, heading_change_deg) <= -self.margin_fraction


def committed_veto() -> FlatFlyability:
    """The default controller's veto (``--flyability default``): no margin, project config."""
    return FlatFlyability(EncounterConfig(), margin_fraction=0.0)


TABLE_TAU_S = (0.02, 20.0)
"""tau range of the excess tables (s); plans outside it are computed exactly."""
TABLE_MAGNITUDES = 121
"""Magnitude nodes of a table (0.25 deg for DC, 0.042 m/s for SC)."""
TABLE_TAUS = 181
"""log-tau nodes of a table (3.9 % apart)."""
TABLE_MIN_BATCH = 500
"""Smaller calls are computed exactly (a table costs about 22,000 exact plans)."""
_TABLES: dict = {}


def _interpolate(table, mag: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Bilinear interpolation of an excess table at (magnitude, log tau)."""
    mags, log_tau, e = table
    x = np.clip((mag - mags[0]) / (mags[1] - mags[0]), 0.0, mags.size - 1.000001)
    y = np.clip((log(tau) - log_tau[0]) / (log_tau[1] - log_tau[0]), 0.0, log_tau.size - 1.000001)
    i, j = x.astype(int), y.astype(int)
    fx, fy = x - i, y - j
    return ((1 - fx) * (1 - fy) * e[i, j] + fx * (1 - fy) * e[i + 1, j]
            + (1 - fx) * fy * e[i, j + 1] + fx * fy * e[i + 1, j + 1])


__all__ = ["FLAT_FLYABILITY_VERSION", "PLANT_YAW_ALONG_X_RAD", "FlatFlyability", "committed_veto"]
