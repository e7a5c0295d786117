"""The ``step`` profile of the vertical strategy: a collective-thrust step held through t3.

A quadrotor changes its vertical acceleration with collective thrust alone, at once with
instant rotors (a lagging rotor is led by its time constant: docs/simulation.md, "Rotor lag",
and :mod:`drake_ca.core.vertical.flyability`), and a plan that must be at rest at its offset by t3 brakes as
hard as it pushes, which the 1 g of free fall bounds (docs/vertical.md, "The step profile").
So the climber pushes at a constant acceleration from t2, keeps climbing through the closest
approach, brakes gently, holds, and returns slowly:

    segment     duration (units of tau)        p'' (units of the push acceleration)
    reaction    t_r / tau                      0
    push        f                              1
    brake       kappa f                        -1 / kappa
    hold        max(1 - (1 + kappa) f, 0) + h  0
    return      sqrt(c kappa P)                P (1 - S(s)): peak |p''| = 1 / kappa

with kappa = ``brake_ratio``, h = ``hold_factor``, P = (1 + kappa) f^2 / 2 the peak of p (in
units of tau^2), S the rest-to-rest septic (the one-segment min-snap path) and c its largest
second derivative. UAV i's altitude offset is ``role_i a_i tau^2 p(t)``: the climber's push
``a_c`` is the magnitude (in g), the descender's ``min(a_c, descent_push_g g)``. Both offsets
share p, so the exact d_min of :mod:`drake_ca.core.separation` applies unchanged (5 segments).

The push fraction f is the largest that keeps the climber inside the band:
``f = min(1, sqrt(2 band / ((1 + kappa) a_c tau^2)))``, so a hard push is short where tau is long
(near-parallel encounters) and lasts through t3 head-on. Each UAV's a_z is piecewise constant
except in the return, so the rotor predicate is exact in closed form:
``[-a_c / kappa, a_c]`` for the climber, ``[-a_d, a_d / kappa]`` for the descender.
"""

from __future__ import annotations

import numpy as np

from drake_ca.core.config import EncounterConfig, as_vertical_config

SEGMENTS = 5
"""Segments of a step plan (reaction, push, brake, hold, return)."""
_SMOOTHSTEP = np.array([0.0, 0.0, 0.0, 0.0, 35.0, -84.0, 70.0, -20.0])
"""S(s): the rest-to-rest septic (the one-segment min-snap path from 0 to 1)."""


def _smoothstep_peak_curvature() -> float:
    """max over [0, 1] of the septic's second-derivative magnitude (roots of the third)."""
    k = np.arange(8)
    acc = _SMOOTHSTEP[2:] * k[2:] * (k[2:] - 1)
    jerk = acc[1:] * np.arange(1, 6)
    roots = np.roots(jerk[::-1])
    roots = roots[(np.abs(roots.imag) < 1e-12) & (roots.real >= 0) & (roots.real <= 1)].real
    return float(np.max(np.abs(np.polynomial.polynomial.polyval(np.concatenate([roots, [0.0, 1.0]]), acc))))


SMOOTHSTEP_PEAK_CURVATURE = _smoothstep_peak_curvature()
"""Largest second-derivative magnitude of the rest-to-rest septic on [0, 1] (about 7.513)."""


def step_push(magnitude_g, tau_s, config: EncounterConfig):
    """``(a_climb, a_descend, push_fraction)``: push accelerations (m/s^2) and f (module docstring)."""
    cfg = as_vertical_config(config)
    g = cfg.vehicle.gravity_m_s2
    tau = np.asarray(tau_s, dtype=float)
    a_climb = np.maximum(np.asarray(magnitude_g, dtype=float), 0.0) * g
    with np.errstate(divide="ignore"):
        f = np.sqrt(2.0 * cfg.altitude_band_m / ((1.0 + cfg.brake_ratio) * a_climb * tau**2))
    return a_climb, np.minimum(a_climb, cfg.descent_push_g * g), np.minimum(f, 1.0)


def role_push_acceleration(magnitude_g, tau_s, role, config: EncounterConfig) -> np.ndarray:
    """Push acceleration (m/s^2, >= 0) of a UAV with ``role`` (+1 climbs, -1 descends, 0 level)."""
    a_climb, a_descend, _ = step_push(magnitude_g, tau_s, config)
    role = np.asarray(role, dtype=float)
    return np.where(role > 0, a_climb, np.where(role < 0, a_descend, 0.0))


def signed_push_acceleration(magnitude_g, tau_s, role, config: EncounterConfig, hedge_push_g: float = 0.0):
    """The vertical push (m/s^2, + up) of a UAV with ``role`` (+1 upper, -1 lower, 0 level): the
    climber's push up, the lower's descent push down, or with ``hedge_push_g`` > 0 (the hedge,
    docs/protocol.md) the lower's first climb, at most the climber's push."""
    a_climb, a_descend, _ = step_push(magnitude_g, tau_s, config)
    role = np.asarray(role, dtype=float)
    g = as_vertical_config(config).vehicle.gravity_m_s2
    lower = np.minimum(hedge_push_g * g, a_climb) if hedge_push_g > 0.0 else -a_descend
    return np.where(role > 0, a_climb, np.where(role < 0, lower, 0.0))


def step_shape(rho, push_fraction, config: EncounterConfig):
    """``(bump (..., 5, 8), units (..., 5))``: p in units of tau^2, normalised-time coefficients,
    and the segment durations in units of tau, for ratios ``rho = t_r / tau``."""
    cfg = as_vertical_config(config)
    rho, f = np.broadcast_arrays(np.asarray(rho, dtype=float), np.asarray(push_fraction, dtype=float))
    k = cfg.brake_ratio
    peak = 0.5 * (1.0 + k) * f**2
    units = np.stack([rho, f, k * f, np.maximum(1.0 - (1.0 + k) * f, 0.0) + cfg.hold_factor,
                      np.sqrt(SMOOTHSTEP_PEAK_CURVATURE * k * peak)], axis=-1)
    bump = np.zeros(rho.shape + (SEGMENTS, 8))
    bump[..., 1, 2] = 0.5 * f**2
    bump[..., 2, 0], bump[..., 2, 1], bump[..., 2, 2] = 0.5 * f**2, k * f**2, -0.5 * k * f**2
    bump[..., 3, 0] = peak
    bump[..., 4, :] = -peak[..., None] * _SMOOTHSTEP
    bump[..., 4, 0] += peak
    return bump, units


def step_acceleration_range(magnitude_g, tau_s, role, config: EncounterConfig):
    """``(min, max)`` of a_z (m/s^2) over a step plan of a UAV with ``role`` (exact)."""
    cfg = as_vertical_config(config)
    role = np.asarray(role, dtype=float)
    a = role * role_push_acceleration(magnitude_g, tau_s, role, cfg)
    lo, hi = -a / cfg.brake_ratio, a
    return np.minimum(lo, hi), np.maximum(lo, hi)


__all__ = ["SEGMENTS", "SMOOTHSTEP_PEAK_CURVATURE", "role_push_acceleration", "signed_push_acceleration",
           "step_acceleration_range", "step_push", "step_shape"]
