"""The vertical split: a closed-form achievable range, and its plan flown in Drake.

Both UAVs stay level (all four rotors equal, so no moment: the attitude never changes). From the
maneuver start (detection plus the reaction time of straight flight) A climbs with every rotor at
``2 m g`` (``(T/W - 1) g = 7 g`` up) and B descends with every rotor at 0 (free fall, ``1 g`` down).
Their horizontal motion is the straight collision course, so with ``w = 2 V sin(theta/2)`` and
``tau`` the time since the maneuver start, the relative position is
``(r - w t_react - w tau, 0, a tau^2 / 2)`` with ``a = a_climb + a_descent = 8 g``.

:func:`vertical_split_range` is the smallest ``r`` with ``min_t |relative position| >= s``
(bisection on ``r``; the minimum at each ``r`` is exact: the squared separation is convex in
``tau``, its stationary point the one real root of ``a^2 tau^3 + 2 w^2 tau - 2 w d0 = 0``,
``d0 = r - w t_react``). The required range only grows with ``r``'s deficit, so bisection is
valid: at ``r + delta`` the horizontal gap at ``t + delta/w`` equals the gap at ``r`` and
``t``, and the vertical gap is larger.

:func:`fly_vertical_split` flies that plan open loop on both Drake plants (push until just after
the closest approach, then hover thrust: level flight on straight lines whose separation only
grows), the achievable range the physical limit can fall back on (:mod:`drake_ca.evaluation.limit`).
Its end state is level with zero rates but *not* zero climb rate (A keeps climbing, B keeps
descending, on straight lines), which the collocation program's terminal condition excludes.

Rotor lag (``vehicle.motor_time_constant_s`` = tau > 0): the rotors follow the step commands as
``1 - exp(-tau_m / tau)``, so the vertical gap is ``a P(tau_m)`` with
``P(s) = s^2 / 2 - tau s + tau^2 (1 - exp(-s / tau))`` (:func:`lagged_step_offset`; P = s^2 / 2
at tau = 0). The squared separation stays convex in the time (P, P' and P'' are >= 0), so its
minimum is the one root of its derivative, found by bisection on ``[0, d0 / w]``, and the range by
the same bisection on ``r``. After the switch back to hover thrust the lag keeps A's thrust above
and B's below hover, so the gap still only grows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from drake_ca.core.airframe import NOSE_YAW_OFFSET_RAD
from drake_ca.core.config import EncounterConfig
from drake_ca.core.encounter import check_angle
from drake_ca.core.errors import check_range
from drake_ca.evaluation.limit_flight import min_separation, simulate_open_loop, tilt_deg
from drake_ca.evaluation.limit_starts import layout
from drake_ca.systems.plant import hover_thrust_n


def _accelerations(config: EncounterConfig, climb_accel_m_s2, descent_accel_m_s2):
    veh = config.vehicle
    a1 = (veh.thrust_to_weight - 1.0) * veh.gravity_m_s2 if climb_accel_m_s2 is None else climb_accel_m_s2
    a2 = veh.gravity_m_s2 if descent_accel_m_s2 is None else descent_accel_m_s2
    check_range("climb_accel_m_s2", a1, 0.0, math.inf)
    check_range("descent_accel_m_s2", a2, 0.0, math.inf)
    if a1 + a2 <= 0.0:
        raise ValueError("climb_accel_m_s2 + descent_accel_m_s2 must be > 0")
    return float(a1), float(a2)


def lagged_step_offset(s, tau: float):
    """Offset per unit acceleration ``s`` after a step command through a first-order lag of ``tau``:
    ``s^2 / 2 - tau s + tau^2 (1 - exp(-s / tau))`` for s > 0 (``s^2 / 2`` at tau = 0), 0 before."""
    s = np.maximum(np.asarray(s, dtype=float), 0.0)
    if tau == 0.0:
        return 0.5 * s * s
    return 0.5 * s * s - tau * s - tau * tau * np.expm1(-s / tau)


def _closest_lagged(d0: float, w: float, a: float, tau: float) -> tuple[float, float]:
    """The lagged split's closest approach from gap ``d0`` (module docstring): bisection on the
    derivative of the convex squared separation over ``[0, d0 / w]``."""
    def slope(t: float) -> float:
        z = a * float(lagged_step_offset(t, tau))
        dz = a * (t + tau * math.expm1(-t / tau))
        return -w * (d0 - w * t) + z * dz

    lo, hi = 0.0, d0 / w
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        lo, hi = (mid, hi) if slope(mid) < 0.0 else (lo, mid)
    tau_c = 0.5 * (lo + hi)
    return math.hypot(d0 - w * tau_c, a * float(lagged_step_offset(tau_c, tau))), tau_c


def _closest(r: float, w: float, t_react: float, a: float, tau: float = 0.0) -> tuple[float, float]:
    """``(min separation, time of it from the maneuver start)`` of the vertical split at range r,
    with rotors that lag by ``tau``.

    A range at or below ``w t_react`` collides during the reaction time (separation 0).
    """
    d0 = r - w * t_react
    if d0 <= 0.0:
        return 0.0, -t_react
    if tau > 0.0:
        return _closest_lagged(d0, w, a, tau)
    # Stationary point of (d0 - w tau)^2 + (a tau^2 / 2)^2: tau^3 + p tau + q = 0 (Cardano).
    p, q = 2.0 * w * w / (a * a), -2.0 * w * d0 / (a * a)
    root = math.sqrt(q * q / 4.0 + p**3 / 27.0)
    tau = float(np.cbrt(-q / 2.0 + root) + np.cbrt(-q / 2.0 - root))
    return math.hypot(d0 - w * tau, 0.5 * a * tau * tau), tau


def _range(theta: float, config: EncounterConfig, s: float, a: float) -> float:
    w = 2.0 * config.speed_m_s * math.sin(theta / 2.0)
    t_r = config.reaction_time_s
    tau = config.vehicle.motor_time_constant_s
    lo, hi = s, s + w * (t_r + math.sqrt(2.0 * s / a))  # hi: vertical gap s before horizontal < s
    if tau > 0.0:  # P(t) >= t^2 / 2 - tau t: the gap s is open by tau + sqrt(tau^2 + 2 s / a)
        hi = s + w * (t_r + tau + math.sqrt(tau * tau + 2.0 * s / a))
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if _closest(mid, w, t_r, a, tau)[0] >= s:
            hi = mid
        else:
            lo = mid
    return hi


def vertical_split_range(angle_deg, *, config: EncounterConfig | None = None, separation_m=None,
                         climb_accel_m_s2=None, descent_accel_m_s2=None):
    """Smallest detection range at which the vertical split keeps the separation (numpy-broadcast).

    Args:
        angle_deg: Approach angle(s) in (0, 180].
        config: Encounter configuration (default: the project's): speed, reaction time, vehicle.
        separation_m: Required separation (default ``config.required_separation_m``, 1.52 m).
        climb_accel_m_s2: A's upward acceleration (default ``(T/W - 1) g``: rotors at ``2 m g``).
        descent_accel_m_s2: B's downward acceleration (default ``g``: rotors at 0).

    Returns:
        The range (float for a scalar angle, else an array of the angles' shape). Head-on with
        the defaults: 10.22 m.
    """
    config = config or EncounterConfig()
    angles = check_angle(angle_deg)
    s = config.required_separation_m if separation_m is None else float(separation_m)
    check_range("separation_m", s, 0.0, math.inf, low_open=True)
    a1, a2 = _accelerations(config, climb_accel_m_s2, descent_accel_m_s2)
    out = np.vectorize(lambda deg: _range(math.radians(deg), config, s, a1 + a2), otypes=[float])(angles)
    return float(out) if np.ndim(out) == 0 else out


@dataclass(frozen=True, kw_only=True)
class VerticalSplitFlight:
    """The vertical split flown open loop on both Drake plants.

    Attributes:
        r_m: Detection range flown.
        switch_s: Time from the maneuver start at which both UAVs go back to hover thrust.
        horizon_s: Length of the flight sampled.
        min_separation_planned_m: The closed form's minimum separation at ``r_m``.
        min_separation_verified_m: Minimum 3-D separation of the Drake flight.
        simulation_deviation_m: Largest position gap between the flight and the closed form.
        time_to_closest_s: From the maneuver start to the flown closest approach.
        max_tilt_deg: Largest tilt of either UAV along the flight (0 in exact arithmetic).
        separation_growing_at_end: Whether ``(p_A - p_B) . (v_A - v_B) >= 0`` at the end, with
            both level and at hover thrust (so the separation grows for all time afterwards).
    """

    r_m: float
    switch_s: float
    horizon_s: float
    min_separation_planned_m: float
    min_separation_verified_m: float
    simulation_deviation_m: float
    time_to_closest_s: float
    max_tilt_deg: float
    separation_growing_at_end: bool


def fly_vertical_split(angle_deg: float, r_m: float, *, config: EncounterConfig | None = None,
                       horizon_s: float = 0.5, mirror: bool = False) -> VerticalSplitFlight:
    """Fly the vertical split at detection range ``r_m`` on both Drake plants (open loop).

    A's rotors are at ``2 m g`` and B's at 0 from the maneuver start until 50 ms after the
    closed form's closest approach, then both at hover thrust. Sampled at 4,000 instants over
    ``max(horizon_s, switch + 0.1 s)``.
    """
    config = config or EncounterConfig()
    check_angle(angle_deg)
    veh = config.vehicle
    theta = math.radians(float(angle_deg))
    a1, a2 = _accelerations(config, None, None)
    w = 2.0 * config.speed_m_s * math.sin(theta / 2.0)
    lag = veh.motor_time_constant_s
    d_plan, tau = _closest(float(r_m), w, config.reaction_time_s, a1 + a2, lag)
    switch = max(tau, 0.0) + 0.05
    horizon = max(float(horizon_s), switch + 0.1)
    headings, start = layout(theta, config.speed_m_s, config.reaction_time_s, mirror)
    hover = hover_thrust_n(veh)
    x0s, us, lifts = [], [], []
    for e, (offset, slope), u_push, lift in zip(headings, start, (veh.max_rotor_thrust_n, 0.0),
                                                (a1, -a2), strict=True):
        x0 = np.zeros(12)
        x0[0:3] = offset + slope * float(r_m)
        x0[5] = math.atan2(e[1], e[0]) - NOSE_YAW_OFFSET_RAD
        x0[6:9] = config.speed_m_s * e
        x0s.append(x0)
        values = np.array([[u_push, hover, hover]] * 4)
        us.append(PiecewisePolynomial.ZeroOrderHold([0.0, switch, horizon], values))
        lifts.append(lift)
    t, xa, xb = simulate_open_loop(config, us, x0s, horizon)
    d_sim, i_min = min_separation(xa[0:3], xb[0:3])
    tp = np.minimum(t, switch)
    dev = 0.0
    for x0, x, lift in zip(x0s, (xa, xb), lifts, strict=True):
        ref = x0[0:3, None] + x0[6:9, None] * t
        if lag > 0.0:  # the step on at 0 and off at the switch, each through the lag
            ref[2] += lift * (lagged_step_offset(t, lag) - lagged_step_offset(t - switch, lag))
        else:
            ref[2] += lift * (0.5 * tp**2 + tp * (t - tp))
        dev = max(dev, float(np.linalg.norm(x[0:3] - ref, axis=0).max()))
    dp, dv = xa[0:3, -1] - xb[0:3, -1], xa[6:9, -1] - xb[6:9, -1]
    tilt = float(max(tilt_deg(xa).max(), tilt_deg(xb).max()))
    return VerticalSplitFlight(
        r_m=float(r_m), switch_s=switch, horizon_s=horizon, min_separation_planned_m=d_plan,
        min_separation_verified_m=d_sim, simulation_deviation_m=dev,
        time_to_closest_s=float(t[i_min]), max_tilt_deg=tilt,
        separation_growing_at_end=bool(np.dot(dp, dv) >= 0.0))
