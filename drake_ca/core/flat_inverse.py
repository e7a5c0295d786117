"""Closed-form flat inverse of the quadrotor: flat outputs -> state, rotor thrusts, feasibility.

Conventions are those of Drake's ``QuadrotorPlant`` (docs/systems.md): state
``[p, rpy, p_dot, rpy_dot]``, ``R = Rz(yaw) Ry(pitch) Rx(roll)``, body rates
``w = E(rpy) rpy_dot`` (:mod:`drake_ca.core.rotations`), rotational dynamics
``J w_dot + w x J w = M``, rotors in a "+" (:mod:`drake_ca.core.airframe`). The X airframe is
only a yaw offset (``yaw = heading - 45 deg``): every yaw here is the *plant* (Euler) yaw, so
the offset is already in the yaw the caller passes.

Flat outputs are the position and the Euler yaw psi. With ``f = m (a + g e_z)``, ``T = |f|``,
``z_b = f / T`` and (derivation in docs/systems.md, "Flatness controller"):

* attitude: roll and pitch put ``z_b`` along ``f`` at yaw psi (Euler angles, not a heading
  vector, because the plant integrates Euler angles);
* body rates from jerk (Mellinger & Kumar 2011): ``h = (m/T)(j - (z_b . j) z_b)`` is
  ``z_b_dot``, so ``w_x = -h . y_b``, ``w_y = h . x_b``; ``w_z`` from the Euler kinematics
  ``w_z = (cos(pitch) psi_dot - sin(roll) w_y) / cos(roll)`` (exact for Drake's ZYX angles);
* angular acceleration from snap (Faessler, Franchi & Scaramuzza 2018, written for ZYX Euler
  yaw): with ``T_dot = m z_b . j``, ``m s = T_ddot z_b + 2 T_dot z_b_dot + T z_b_ddot`` and
  ``z_b_ddot = R (w x (w x e_z) + w_dot x e_z)`` give
  ``w_dot_x = w_y w_z - (m s . y_b + 2 T_dot w_x) / T``,
  ``w_dot_y = (m s . x_b - 2 T_dot w_y) / T - w_x w_z``, and ``w_dot_z`` from differentiating
  the yaw kinematics;
* moment ``M = J w_dot + w x J w`` and rotor thrusts by the exact inverse of the mixer
  (:meth:`drake_ca.core.airframe.RotorMixer.unmix`).

:func:`flat_state` is that chain, vectorised over samples, and :func:`flat_rotor_thrusts` its
rotor thrusts; :func:`plan_rotor_thrusts` and :func:`plan_is_feasible` apply it to a min-snap
plan (normalised coefficients of :mod:`drake_ca.core.minsnap`). The flatness tracking law
(:mod:`drake_ca.core.flatness_law`) feeds the same terms forward.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from drake_ca.core.airframe import RotorMixer
from drake_ca.core.config import VehicleConfig
from drake_ca.core.errors import check_range
from drake_ca.core.portable import arctan2, ipow, matmul, powers
from drake_ca.core.rotations import rotation_from_rpy, rpy_rate_from_body_rate


@dataclass(frozen=True)
class FlatState:
    """Vehicle state and inputs that fly given flat outputs exactly (arrays over N samples)."""

    thrust_n: np.ndarray
    """(N,) collective thrust."""
    rpy: np.ndarray
    """(N, 3) roll, pitch, yaw."""
    body_rate: np.ndarray
    """(N, 3) body angular velocity w."""
    body_acceleration: np.ndarray
    """(N, 3) body angular acceleration w_dot."""
    moment_n_m: np.ndarray
    """(N, 3) body moment J w_dot + w x J w."""
    rotor_thrusts_n: np.ndarray
    """(N, 4) rotor thrusts (unbounded: :meth:`RotorMixer.unmix`)."""

    @property
    def rpy_rate(self) -> np.ndarray:
        """(N, 3) time derivative of the Euler angles (the plant's last 3 states)."""
        return rpy_rate_from_body_rate(self.rpy, self.body_rate)


def _as_samples(x, n: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(x, dtype=float), (n,))


def flat_state(acceleration, jerk, snap, *, yaw_rad, yaw_rate=0.0, yaw_acceleration=0.0,
               vehicle: VehicleConfig) -> FlatState:
    """The exact state and inputs along flat outputs (module docstring), vectorised.

    Args:
        acceleration, jerk, snap: ``(N, 3)`` (or ``(3,)``) world-frame derivatives of p.
        yaw_rad, yaw_rate, yaw_acceleration: Euler yaw and its derivatives (scalars or (N,)).
        vehicle: Mass, inertia, arm length and kM.

    Raises:
        ValueError: The thrust vanishes (free fall) at some sample, where the attitude is
            undefined.
    """
    a = np.atleast_2d(np.asarray(acceleration, dtype=float))
    j = np.atleast_2d(np.asarray(jerk, dtype=float))
    s = np.atleast_2d(np.asarray(snap, dtype=float))
    n = a.shape[0]
    psi, psid, psidd = (_as_samples(x, n) for x in (yaw_rad, yaw_rate, yaw_acceleration))
    m, g = vehicle.mass_kg, vehicle.gravity_m_s2
    f = m * (a + np.array([0.0, 0.0, g]))
    thrust = np.linalg.norm(f, axis=1)
    if not np.all(thrust > 0.0):
        raise ValueError("flat_state: the thrust vanishes (free fall); the attitude is undefined")
    cy, sy = np.cos(psi), np.sin(psi)
    bx, by, fz = cy * f[:, 0] + sy * f[:, 1], -sy * f[:, 0] + cy * f[:, 1], f[:, 2]
    roll, pitch = arctan2(-by, np.hypot(bx, fz)), arctan2(bx, fz)
    rpy = np.stack([roll, pitch, psi], axis=1)
    rot = rotation_from_rpy(rpy)
    xb, yb, zb = rot[:, :, 0], rot[:, :, 1], rot[:, :, 2]
    dot = lambda u, v: np.einsum("ni,ni->n", u, v)  # noqa: E731
    zj = dot(zb, j)
    h = (m / thrust)[:, None] * (j - zj[:, None] * zb)
    wx, wy = -dot(h, yb), dot(h, xb)
    sr, cr, sp, cp = np.sin(roll), np.cos(roll), np.sin(pitch), np.cos(pitch)
    wz = (cp * psid - sr * wy) / cr
    t_dot = m * zj
    ax = wy * wz - (m * dot(s, yb) + 2.0 * t_dot * wx) / thrust
    ay = (m * dot(s, xb) - 2.0 * t_dot * wy) / thrust - wx * wz
    rd = wx + sp * psid
    pd = (wy - sr * cp * psid) / cr
    az = (cp * psidd - sp * pd * psid - cr * rd * wy - sr * ay + sr * rd * wz) / cr
    w = np.stack([wx, wy, wz], axis=1)
    w_dot = np.stack([ax, ay, az], axis=1)
    inertia = np.asarray(vehicle.inertia_kg_m2, dtype=float)
    moment = matmul(w_dot, inertia.T) + np.cross(w, matmul(w, inertia.T))
    u = RotorMixer.from_vehicle(vehicle).unmix(thrust, moment)
    return FlatState(thrust_n=thrust, rpy=rpy, body_rate=w, body_acceleration=w_dot,
                     moment_n_m=moment, rotor_thrusts_n=u)


def flat_rotor_thrusts(acceleration, jerk, snap, *, yaw_rad, yaw_rate=0.0, yaw_acceleration=0.0,
                       vehicle: VehicleConfig, include_yaw_moment: bool = True) -> np.ndarray:
    """(N, 4) rotor thrusts that fly the flat outputs exactly (:func:`flat_state`).

    With ``include_yaw_moment=False`` the yaw moment is left out (thrust and roll/pitch moments
    only; see :func:`plan_rotor_thrusts`).
    """
    state = flat_state(acceleration, jerk, snap, yaw_rad=yaw_rad, yaw_rate=yaw_rate,
                       yaw_acceleration=yaw_acceleration, vehicle=vehicle)
    if include_yaw_moment:
        return state.rotor_thrusts_n
    moment = state.moment_n_m.copy()
    moment[:, 2] = 0.0
    return RotorMixer.from_vehicle(vehicle).unmix(state.thrust_n, moment)


def _pad3(x: np.ndarray) -> np.ndarray:
    """(N, 2) planar derivatives -> (N, 3) with z = 0 (2-row plans fly at constant altitude)."""
    return x if x.shape[1] == 3 else np.concatenate([x, np.zeros((x.shape[0], 1))], axis=1)


def plan_derivatives(breaks, coeffs, times, orders) -> list:
    """Derivatives of a normalised-coefficient plan (segments, powers, d) at ``times`` (clamped).

    The same values as :func:`drake_ca.core.minsnap.evaluate`, vectorised over the times:
    one ``(N, d)`` array per entry of ``orders``.
    """
    breaks = np.asarray(breaks, dtype=float)
    coeffs = np.asarray(coeffs, dtype=float)
    n_seg, n_coef = coeffs.shape[0], coeffs.shape[1]
    t = np.atleast_1d(np.asarray(times, dtype=float))
    seg = np.clip(np.searchsorted(breaks, t, side="right") - 1, 0, n_seg - 1)
    h = np.diff(breaks)[seg]
    x = np.clip((t - breaks[seg]) / h, 0.0, 1.0)
    c = coeffs[seg]                                  # (N, powers, d)
    table = powers(x, n_coef)  # (N, powers)
    out = []
    for k in orders:
        fall, columns = _falling(n_coef, k)
        rows = fall * table[:, columns]
        out.append(np.einsum("nc,ncd->nd", rows, c) / ipow(h, k)[:, None])
    return out


@functools.cache
def _falling(n_coef: int, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The k-th derivative's factors i (i-1) ... (i-k+1) of each power and the power column
    each multiplies (the same arrays every call: built once)."""
    fall = np.array([math.perm(i, k) for i in range(n_coef)], dtype=float)
    columns = np.maximum(np.arange(n_coef) - k, 0)
    fall.flags.writeable = columns.flags.writeable = False
    return fall, columns


def plan_rotor_thrusts(breaks, coeffs, *, vehicle: VehicleConfig, yaw_rad: float,
                       times=None, num_samples: int = 200,
                       include_yaw_moment: bool = False) -> np.ndarray:
    """(N, 4) rotor thrusts that fly a min-snap plan exactly, at ``times`` (default: uniform).

    Args:
        breaks: (5,) knot times of the plan.
        coeffs: (4, 8, d) normalised-time coefficients (:mod:`drake_ca.core.minsnap`), d = 2
            (x, y at constant altitude) or 3.
        vehicle: Vehicle parameters.
        yaw_rad: The plant's (constant) Euler yaw while flying the plan.
        times: Sample times (clamped to the plan); default ``num_samples`` uniform samples.
        num_samples: Number of uniform samples when ``times`` is None.
        include_yaw_moment: Also allocate the yaw moment that holds the Euler yaw exactly.
            False (default): thrust and roll/pitch moments only, which is what the mixer
            guarantees (yaw gets whatever room is left) and what the flatness controller
            feeds forward (``w_z,d = 0``). Holding the Euler yaw of the X airframe
            (heading - 45 deg) exactly through a lateral maneuver needs a large yaw moment
            (kM is small): on DC 30 deg tau 1.5 s the rotors would span -18 ... 23 N,
            yet the controller tracks it to 4e-6 m (docs/systems.md).
    """
    breaks = np.asarray(breaks, dtype=float)
    if times is None:
        check_range("num_samples", num_samples, 2, math.inf)
        times = np.linspace(breaks[0], breaks[-1], int(num_samples))
    a, j, s = (_pad3(x) for x in plan_derivatives(breaks, coeffs, times, (2, 3, 4)))
    return flat_rotor_thrusts(a, j, s, yaw_rad=yaw_rad, vehicle=vehicle,
                              include_yaw_moment=include_yaw_moment)


def thrusts_within_limits(rotor_thrusts_n, *, vehicle: VehicleConfig,
                          margin_fraction: float = 0.0) -> bool:
    """True when every thrust is in ``[margin u_max, (1 - margin) u_max]``."""
    check_range("margin_fraction", margin_fraction, 0.0, 0.5, high_open=True)
    u = np.asarray(rotor_thrusts_n, dtype=float)
    u_max = vehicle.max_rotor_thrust_n
    return bool(np.all(u >= margin_fraction * u_max) and np.all(u <= (1.0 - margin_fraction) * u_max))


def plan_is_feasible(breaks, coeffs, *, vehicle: VehicleConfig, yaw_rad: float,
                     margin_fraction: float = 0.0, times=None, num_samples: int = 200,
                     include_yaw_moment: bool = False) -> bool:
    """Whether the plan's exact rotor thrusts stay inside ``[0, u_max]`` with a margin.

    ``margin_fraction`` is a fraction of ``u_max`` kept free at both ends. Sampled at
    ``times`` or at ``num_samples`` uniform times (:func:`plan_rotor_thrusts`).
    """
    u = plan_rotor_thrusts(breaks, coeffs, vehicle=vehicle, yaw_rad=yaw_rad, times=times,
                           num_samples=num_samples, include_yaw_moment=include_yaw_moment)
    return thrusts_within_limits(u, vehicle=vehicle, margin_fraction=margin_fraction)


__all__ = [
    "FlatState",
    "flat_rotor_thrusts",
    "flat_state",
    "plan_derivatives",
    "plan_is_feasible",
    "plan_rotor_thrusts",
    "thrusts_within_limits",
]
