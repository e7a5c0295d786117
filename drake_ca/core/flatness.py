"""Differential flatness of the quadrotor: tracking law and closed-form flat inverse (numpy only).

Conventions are those of Drake's ``QuadrotorPlant`` (docs/systems.md): state
``[p, rpy, p_dot, rpy_dot]``, ``R = Rz(yaw) Ry(pitch) Rx(roll)``, body rates
``w = E(rpy) rpy_dot`` (:func:`drake_ca.core.rotations.body_rate_from_rpy_rate`), rotational dynamics
``J w_dot + w x J w = M``, rotors in a "+" with ``T = sum u``, ``Mx = L (u1 - u3)``,
``My = L (u2 - u0)``, ``Mz = kM (u0 - u1 + u2 - u3)``. The X airframe is only a yaw offset
(``yaw = heading - 45 deg``, :mod:`drake_ca.systems.plant`): every yaw here is the *plant*
(Euler) yaw, so the offset is already in the yaw the caller passes.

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
* moment ``M = J w_dot + w x J w`` and rotor thrusts by inverting the mixer matrix.

:func:`flat_rotor_thrusts` is that chain, vectorised over samples; :func:`plan_rotor_thrusts`
and :func:`plan_is_feasible` apply it to a min-snap plan (normalised coefficients of
:mod:`drake_ca.core.minsnap`). :func:`flatness_control_floats` is the tracking law
(Lee, Leok & McClamroch 2010 attitude error on SO(3), feedforward as above), written on
Python floats because it runs at every integrator stage.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from drake_ca.core.config import VehicleConfig
from drake_ca.core.errors import check_range
from drake_ca.core.rotations import rotation_from_rpy, rpy_rate_from_body_rate

FLAT_REFERENCE_SIZE = 15
"""Extended reference: position, velocity, acceleration, jerk, snap (world frame, 3 each)."""
NUM_ROTORS = 4


# --------------------------------------------------------------------------------------------
# Flat inverse (vectorised)
# --------------------------------------------------------------------------------------------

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
    """(N, 4) rotor thrusts (unbounded: the exact inverse of the mixer matrix)."""

    @property
    def rpy_rate(self) -> np.ndarray:
        """(N, 3) time derivative of the Euler angles (the plant's last 3 states)."""
        return rpy_rate_from_body_rate(self.rpy, self.body_rate)


def unmix(thrust_n, moment_n_m, *, arm_m: float, k_m: float) -> np.ndarray:
    """Rotor thrusts (..., 4) for a collective thrust and body moment (exact, no limits)."""
    moment = np.asarray(moment_n_m, dtype=float)
    t = np.asarray(thrust_n, dtype=float)
    even, odd = 0.5 * (t + moment[..., 2] / k_m), 0.5 * (t - moment[..., 2] / k_m)
    mx, my = moment[..., 0] / arm_m, moment[..., 1] / arm_m
    return np.stack([0.5 * (even - my), 0.5 * (odd + mx), 0.5 * (even + my),
                     0.5 * (odd - mx)], axis=-1)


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
    roll, pitch = np.arctan2(-by, np.hypot(bx, fz)), np.arctan2(bx, fz)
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
    moment = w_dot @ inertia.T + np.cross(w, w @ inertia.T)
    u = unmix(thrust, moment, arm_m=vehicle.arm_length_m, k_m=vehicle.yaw_moment_coefficient_m)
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
    return unmix(state.thrust_n, moment, arm_m=vehicle.arm_length_m,
                 k_m=vehicle.yaw_moment_coefficient_m)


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
    powers = np.arange(n_coef)
    out = []
    for k in orders:
        fall = np.array([math.perm(i, k) for i in range(n_coef)], dtype=float)
        rows = fall * x[:, None] ** np.maximum(powers - k, 0)   # (N, powers)
        out.append(np.einsum("nc,ncd->nd", rows, c) / (h**k)[:, None])
    return out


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


# --------------------------------------------------------------------------------------------
# Tracking law
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True, kw_only=True)
class FlatnessGains:
    """Gains and limits of the flatness controller (natural frequency^2 and 2 zeta wn)."""

    position_kp_1_s2: float = 25.0
    """Position error to commanded acceleration (wn = 5 rad/s, as the pd controller)."""
    position_kd_1_s: float = 10.0
    """Velocity error to commanded acceleration (critically damped)."""
    attitude_kp_1_s2: float = 900.0
    """Roll/pitch SO(3) error to body angular acceleration (wn = 30 rad/s)."""
    attitude_kd_1_s: float = 60.0
    """Roll/pitch body-rate error damping (critically damped)."""
    yaw_kp_1_s2: float = 100.0
    """Yaw (body z) error to angular acceleration (wn = 10 rad/s)."""
    yaw_kd_1_s: float = 20.0
    """Yaw rate damping (critically damped)."""
    max_rate_rad_s: float = math.inf
    """Largest body-rate correction ``k_R / k_w |e_R|`` per axis (inf: none)."""
    euler_yaw_feedforward: bool = False
    """Feed forward the body-z rate that holds the Euler yaw exactly (False: w_z,d = 0)."""
    max_collective_fraction: float = 1.0
    """Largest commanded |f| as a fraction of 4 u_max (1: only the rotors limit it)."""
    min_collective_fraction: float = 0.02
    """Smallest commanded vertical force as a fraction of 4 u_max (keeps the attitude defined)."""

    def __post_init__(self) -> None:
        for name in ("position_kp_1_s2", "position_kd_1_s", "attitude_kp_1_s2",
                     "attitude_kd_1_s", "yaw_kp_1_s2", "yaw_kd_1_s"):
            check_range(name, getattr(self, name), 0.0, math.inf, low_open=True)
        check_range("max_collective_fraction", self.max_collective_fraction, 0.0, 1.0,
                    low_open=True)
        if not self.max_rate_rad_s > 0.0:
            raise ValueError(f"max_rate_rad_s={self.max_rate_rad_s!r} is not allowed; a positive "
                             "rate (or inf) is required")
        check_range("min_collective_fraction", self.min_collective_fraction, 0.0,
                    self.max_collective_fraction, high_open=True)


@dataclass(frozen=True)
class FlatnessConstants:
    """Everything :func:`flatness_control_floats` needs, precomputed (build with :meth:`create`)."""

    mass_kg: float
    gravity_m_s2: float
    inertia_diagonal: tuple
    yaw_reference_rad: float
    kp_position: float
    kd_position: float
    kr: tuple
    kw: tuple
    min_force_z_n: float
    max_force_n: float
    max_thrust_n: float
    max_rate: float = math.inf
    euler_yaw: bool = False
    fast_t: tuple = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "fast_t", (
            self.kp_position, self.kd_position, self.mass_kg, self.gravity_m_s2,
            self.min_force_z_n, self.max_force_n, self.max_force_n**2, self.max_thrust_n,
            math.cos(self.yaw_reference_rad), math.sin(self.yaw_reference_rad),
            *(k / d for k, d in zip(self.kr, self.kw, strict=True)), *self.kw,
            *self.inertia_diagonal, self.max_rate, self.euler_yaw))

    @classmethod
    def create(cls, *, vehicle: VehicleConfig, gains: FlatnessGains,
               yaw_reference_rad: float) -> FlatnessConstants:
        """Precompute the law's constants (the inertia must be diagonal, as VehicleConfig's)."""
        check_range("yaw_reference_rad", yaw_reference_rad, -4.0 * math.pi, 4.0 * math.pi)
        inertia = np.asarray(vehicle.inertia_kg_m2, dtype=float)
        if not np.all(inertia == np.diag(np.diag(inertia))):
            raise ValueError("vehicle.inertia_kg_m2 is not diagonal; the flatness law needs a "
                             "diagonal inertia")
        total = NUM_ROTORS * vehicle.max_rotor_thrust_n
        return cls(
            mass_kg=vehicle.mass_kg, gravity_m_s2=vehicle.gravity_m_s2,
            inertia_diagonal=tuple(np.diag(inertia).tolist()),
            yaw_reference_rad=float(yaw_reference_rad),
            kp_position=gains.position_kp_1_s2, kd_position=gains.position_kd_1_s,
            kr=(gains.attitude_kp_1_s2, gains.attitude_kp_1_s2, gains.yaw_kp_1_s2),
            kw=(gains.attitude_kd_1_s, gains.attitude_kd_1_s, gains.yaw_kd_1_s),
            min_force_z_n=gains.min_collective_fraction * total,
            max_force_n=gains.max_collective_fraction * total,
            max_thrust_n=total, max_rate=gains.max_rate_rad_s,
            euler_yaw=gains.euler_yaw_feedforward,
        )


def flatness_control_floats(s, r, c: FlatnessConstants) -> tuple:
    """Collective thrust and body moment ``(T, Mx, My, Mz)`` for a state (12) and reference (15).

    ``s``: plant state ``[p, rpy, p_dot, rpy_dot]``; ``r``: ``[p, v, a, j, s]`` of the
    reference (lists of floats). The Euler yaw reference is the constant in ``c`` (yaw rate and
    acceleration zero: every plan in this project holds its yaw). Law:

    1. ``f = m (a_r + kp (p_r - p) + kd (v_r - v) + g e_z)``; clamp ``f_z`` to
       ``[min, max] x 4 u_max`` first, then the horizontal part to ``|f| <= max x 4 u_max``
       (altitude before lateral acceleration); no tilt cap.
    2. Desired frame ``R_d``: roll and pitch that put ``z_d`` along ``f`` at the yaw reference.
    3. Feedforward on ``R_d`` with ``T_d = |f|``: ``w_d`` from the reference jerk, ``w_dot_d``
       from the reference snap (module docstring).
    4. ``T = f . z_b`` (current body z), clamped to ``[0, 4 u_max]``.
    5. ``e_R = vee(R_d^T R - R^T R_d) / 2``, ``e_w = w - R^T R_d w_d``,
       ``w_dot = -k_R e_R - k_w e_w - w x (R^T R_d w_d) + R^T R_d w_dot_d`` (Lee et al.'s
       exact feedforward), ``M = J w_dot + w x J w``.

    On the reference (``R = R_d``, ``w = w_d``) this is exactly the flat inverse.
    """
    if not math.isfinite(sum(s) + sum(r)):
        raise ValueError(f"controller input is not finite: state={s!r}, reference={r!r}; "
                         "finite values are required")
    (kp, kd, m, g, fz_lo, f_hi, f_hi2, t_hi, cy, sy, q0, q1, q2, kw0, kw1, kw2,
     ia, ib, ic, rmax, euler_yaw) = c.fast_t
    s0, s1, s2, roll, pitch, yaw, s6, s7, s8, rd, pd, yd = s
    # 1. desired force, clamped (vertical first)
    fx = m * ((r[6] + kp * (r[0] - s0)) + kd * (r[3] - s6))
    fy = m * ((r[7] + kp * (r[1] - s1)) + kd * (r[4] - s7))
    fz = m * (((r[8] + kp * (r[2] - s2)) + kd * (r[5] - s8)) + g)
    fz = fz_lo if fz_lo > fz else fz
    fz = f_hi if f_hi < fz else fz
    fh2 = fx * fx + fy * fy
    rest2 = f_hi2 - fz * fz
    if fh2 > rest2:
        k = math.sqrt(rest2 / fh2) if rest2 > 0.0 else 0.0
        fx, fy = fx * k, fy * k
        fh2 = fx * fx + fy * fy
    fn = math.sqrt(fh2 + fz * fz)
    # 2. desired frame at the yaw reference: R_d = Rz(psi) Ry(theta) Rx(phi)
    bx, by = cy * fx + sy * fy, -sy * fx + cy * fy
    hxz = math.sqrt(bx * bx + fz * fz)
    sf, cf = -by / fn, hxz / fn          # sin, cos of the desired roll
    st, ct = bx / hxz, fz / hxz          # sin, cos of the desired pitch
    # columns of Ry Rx, then rotated by Rz(psi)
    x0, x1, x2 = cy * ct, sy * ct, -st
    ly0, ly1 = st * sf, cf
    y0, y1, y2 = cy * ly0 - sy * ly1, sy * ly0 + cy * ly1, ct * sf
    z0, z1, z2 = fx / fn, fy / fn, fz / fn
    # 3. feedforward from jerk and snap on the desired frame
    inv_t = m / fn
    j0, j1, j2 = r[9], r[10], r[11]
    zj = z0 * j0 + z1 * j1 + z2 * j2
    h0, h1, h2 = inv_t * (j0 - zj * z0), inv_t * (j1 - zj * z1), inv_t * (j2 - zj * z2)
    wdx = -(h0 * y0 + h1 * y1 + h2 * y2)
    wdy = h0 * x0 + h1 * x1 + h2 * x2
    wdz = -sf * wdy / cf if euler_yaw else 0.0
    two_tdot = 2.0 * m * zj
    sx_, sy_ = (r[12] * x0 + r[13] * x1 + r[14] * x2), (r[12] * y0 + r[13] * y1 + r[14] * y2)
    adx = wdy * wdz - (m * sy_ + two_tdot * wdx) / fn
    ady = (m * sx_ - two_tdot * wdy) / fn - wdx * wdz
    adz = (-cf * wdx * wdy - sf * ady + sf * wdx * wdz) / cf if euler_yaw else 0.0
    # current frame R = Rz(yaw) Ry(pitch) Rx(roll)
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    sw, cw = math.sin(yaw), math.cos(yaw)
    bx0, bx1, bx2 = cw * cp, sw * cp, -sp
    by0, by1, by2 = cw * sp * sr - sw * cr, sw * sp * sr + cw * cr, cp * sr
    bz0, bz1, bz2 = cw * sp * cr + sw * sr, sw * sp * cr - cw * sr, cp * cr
    # 4. collective thrust along the current body z
    thrust = fx * bz0 + fy * bz1 + fz * bz2
    thrust = 0.0 if 0.0 > thrust else thrust
    thrust = t_hi if t_hi < thrust else thrust
    # 5. SO(3) errors and moment; A_ij = d_i . b_j
    a01 = x0 * by0 + x1 * by1 + x2 * by2
    a02 = x0 * bz0 + x1 * bz1 + x2 * bz2
    a10 = y0 * bx0 + y1 * bx1 + y2 * bx2
    a12 = y0 * bz0 + y1 * bz1 + y2 * bz2
    a20 = z0 * bx0 + z1 * bx1 + z2 * bx2
    a21 = z0 * by0 + z1 * by1 + z2 * by2
    er0, er1, er2 = 0.5 * (a21 - a12), 0.5 * (a02 - a20), 0.5 * (a10 - a01)
    # desired angular velocity / acceleration in world, then in the current body frame
    W0 = wdx * x0 + wdy * y0 + wdz * z0
    W1 = wdx * x1 + wdy * y1 + wdz * z1
    W2 = wdx * x2 + wdy * y2 + wdz * z2
    A0 = adx * x0 + ady * y0 + adz * z0
    A1 = adx * x1 + ady * y1 + adz * z1
    A2 = adx * x2 + ady * y2 + adz * z2
    v0, v1, v2 = bx0 * W0 + bx1 * W1 + bx2 * W2, by0 * W0 + by1 * W1 + by2 * W2, bz0 * W0 + bz1 * W1 + bz2 * W2
    p0, p1, p2 = bx0 * A0 + bx1 * A1 + bx2 * A2, by0 * A0 + by1 * A1 + by2 * A2, bz0 * A0 + bz1 * A1 + bz2 * A2
    w0, w1, w2 = rd - sp * yd, cr * pd + sr * cp * yd, -sr * pd + cr * cp * yd
    # rate correction k_R / k_w e_R, clipped to +-max_rate (the same law below the clip)
    e0, e1, e2 = q0 * er0, q1 * er1, q2 * er2
    e0 = -rmax if -rmax > e0 else (rmax if rmax < e0 else e0)
    e1 = -rmax if -rmax > e1 else (rmax if rmax < e1 else e1)
    e2 = -rmax if -rmax > e2 else (rmax if rmax < e2 else e2)
    d0 = -kw0 * ((w0 - v0) + e0) - (w1 * v2 - w2 * v1) + p0
    d1 = -kw1 * ((w1 - v1) + e1) - (w2 * v0 - w0 * v2) + p1
    d2 = -kw2 * ((w2 - v2) + e2) - (w0 * v1 - w1 * v0) + p2
    iw0, iw1, iw2 = ia * w0, ib * w1, ic * w2
    return (thrust, ia * d0 + (w1 * iw2 - w2 * iw1), ib * d1 + (w2 * iw0 - w0 * iw2),
            ic * d2 + (w0 * iw1 - w1 * iw0))
