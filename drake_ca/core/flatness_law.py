"""The flatness tracking law: state and extended reference -> collective thrust and body moment.

Lee, Leok & McClamroch (2010) attitude error on SO(3), with the feedforward of the flat
inverse (:mod:`drake_ca.core.flat_inverse`: body rates from the reference jerk, angular
acceleration from its snap), in the conventions of Drake's ``QuadrotorPlant`` (state
``[p, rpy, p_dot, rpy_dot]``, ``R = Rz(yaw) Ry(pitch) Rx(roll)``, :mod:`drake_ca.core.rotations`).
:func:`flatness_control_floats` is written on Python floats because it runs for every UAV at
every integrator stage; :class:`FlatnessConstants` precomputes what it reads. The rotor thrusts
come from the shared mixer (:meth:`drake_ca.core.airframe.RotorMixer.allocate`), applied by
:class:`drake_ca.systems.flatness_controller.FlatnessController`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from drake_ca.core.config import NUM_ROTORS, VehicleConfig
from drake_ca.core.errors import check_range
from drake_ca.core.gains import TrackingGains

FLAT_REFERENCE_SIZE = 15
"""Extended reference: position, velocity, acceleration, jerk, snap (world frame, 3 each)."""


@dataclass(frozen=True, kw_only=True)
class FlatnessGains(TrackingGains):
    """Gains and limits of the flatness law: the shared ones, a rate limit and the yaw feedforward.

    The attitude gains act on the SO(3) error and the body-rate error (not on Euler angles);
    the force may use all 4 u_max by default (``max_collective_fraction = 1``).
    """

    max_rate_rad_s: float = math.inf
    """Largest body-rate correction ``k_R / k_w |e_R|`` per axis (inf: none)."""
    euler_yaw_feedforward: bool = False
    """Feed forward the body-z rate that holds the Euler yaw exactly (False: w_z,d = 0)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.max_rate_rad_s > 0.0:
            raise ValueError(f"max_rate_rad_s={self.max_rate_rad_s!r} is not allowed; a positive "
                             "rate (or inf) is required")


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
    kp_vertical: float | None = None
    """Altitude loop gains (None: ``kp_position``, ``kd_position``)."""
    kd_vertical: float | None = None
    fast_t: tuple = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "fast_t", (
            self.kp_position, self.kd_position, self.mass_kg, self.gravity_m_s2,
            self.min_force_z_n, self.max_force_n, self.max_force_n**2, self.max_thrust_n,
            math.cos(self.yaw_reference_rad), math.sin(self.yaw_reference_rad),
            *(k / d for k, d in zip(self.kr, self.kw, strict=True)), *self.kw,
            *self.inertia_diagonal, self.max_rate, self.euler_yaw,
            self.kp_position if self.kp_vertical is None else self.kp_vertical,
            self.kd_position if self.kd_vertical is None else self.kd_vertical))

    @classmethod
    def create(cls, *, vehicle: VehicleConfig, gains: FlatnessGains,
               yaw_reference_rad: float) -> FlatnessConstants:
        """Precompute the law's constants (the inertia must be diagonal, as VehicleConfig's)."""
        check_range("yaw_reference_rad", yaw_reference_rad, -4.0 * math.pi, 4.0 * math.pi)
        inertia = np.asarray(vehicle.inertia_kg_m2, dtype=float)
        if not np.all(inertia == np.diag(np.diag(inertia))):
            raise ValueError("vehicle.inertia_kg_m2 is not diagonal; the flatness law needs a "
                             "diagonal inertia")
        min_force_z_n, max_force_n = gains.force_bounds_n(vehicle)
        kp_vertical, kd_vertical = gains.vertical_gains
        return cls(
            mass_kg=vehicle.mass_kg, gravity_m_s2=vehicle.gravity_m_s2,
            inertia_diagonal=tuple(np.diag(inertia).tolist()),
            yaw_reference_rad=float(yaw_reference_rad),
            kp_position=gains.position_kp_1_s2, kd_position=gains.position_kd_1_s,
            kr=(gains.attitude_kp_1_s2, gains.attitude_kp_1_s2, gains.yaw_kp_1_s2),
            kw=(gains.attitude_kd_1_s, gains.attitude_kd_1_s, gains.yaw_kd_1_s),
            min_force_z_n=min_force_z_n, max_force_n=max_force_n,
            max_thrust_n=NUM_ROTORS * vehicle.max_rotor_thrust_n, max_rate=gains.max_rate_rad_s,
            euler_yaw=gains.euler_yaw_feedforward, kp_vertical=kp_vertical, kd_vertical=kd_vertical,
        )


def flatness_control_floats(s, r, c: FlatnessConstants) -> tuple:
    """Collective thrust and body moment ``(T, Mx, My, Mz)`` for a state (12) and reference (15).

    ``s``: plant state ``[p, rpy, p_dot, rpy_dot]``; ``r``: ``[p, v, a, j, s]`` of the
    reference (lists of floats). The Euler yaw reference is the constant in ``c`` (yaw rate and
    acceleration zero: every plan in this project holds its yaw). Law:

    1. ``f = m (a_r + kp (p_r - p) + kd (v_r - v) + g e_z)`` (z with the vertical gains); clamp ``f_z`` to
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
     ia, ib, ic, rmax, euler_yaw, kpz, kdz) = c.fast_t
    s0, s1, s2, roll, pitch, yaw, s6, s7, s8, rd, pd, yd = s
    # The steps of clamp_force, desired_frame, body_frame, attitude_error and rate_moment (the
    # led law's parts) written out in one body, the same operations in the same order: their
    # calls were a third of this law's time, which runs for every UAV at every integrator stage.
    # 1. desired force, clamped (vertical first)
    fx = m * ((r[6] + kp * (r[0] - s0)) + kd * (r[3] - s6))
    fy = m * ((r[7] + kp * (r[1] - s1)) + kd * (r[4] - s7))
    fz = m * (((r[8] + kpz * (r[2] - s2)) + kdz * (r[5] - s8)) + g)
    fz = fz_lo if fz_lo > fz else fz
    fz = f_hi if f_hi < fz else fz
    fh2 = fx * fx + fy * fy
    rest2 = f_hi2 - fz * fz
    if fh2 > rest2:
        k = math.sqrt(rest2 / fh2) if rest2 > 0.0 else 0.0
        fx, fy = fx * k, fy * k
        fh2 = fx * fx + fy * fy
    fn = math.sqrt(fh2 + fz * fz)
    # 2. desired frame at the yaw reference, R_d = Rz(psi) Ry(theta) Rx(phi) (columns x, y, z),
    # and 3. the feedforward rate and angular acceleration (world) from jerk and snap on it
    bx, by = cy * fx + sy * fy, -sy * fx + cy * fy
    hxz = math.sqrt(bx * bx + fz * fz)
    sf, cf = -by / fn, hxz / fn
    st, ct = bx / hxz, fz / hxz
    x0, x1, x2 = cy * ct, sy * ct, -st
    ly0, ly1 = st * sf, cf
    y0, y1, y2 = cy * ly0 - sy * ly1, sy * ly0 + cy * ly1, ct * sf
    z0, z1, z2 = fx / fn, fy / fn, fz / fn
    inv_t = m / fn
    j0, j1, j2, n0, n1, n2 = r[9], r[10], r[11], r[12], r[13], r[14]
    zj = z0 * j0 + z1 * j1 + z2 * j2
    h0, h1, h2 = inv_t * (j0 - zj * z0), inv_t * (j1 - zj * z1), inv_t * (j2 - zj * z2)
    wdx = -(h0 * y0 + h1 * y1 + h2 * y2)
    wdy = h0 * x0 + h1 * x1 + h2 * x2
    wdz = -sf * wdy / cf if euler_yaw else 0.0
    two_tdot = 2.0 * m * zj
    sx_, sy_ = (n0 * x0 + n1 * x1 + n2 * x2), (n0 * y0 + n1 * y1 + n2 * y2)
    adx = wdy * wdz - (m * sy_ + two_tdot * wdx) / fn
    ady = (m * sx_ - two_tdot * wdy) / fn - wdx * wdz
    adz = (-cf * wdx * wdy - sf * ady + sf * wdx * wdz) / cf if euler_yaw else 0.0
    # current frame R = Rz(yaw) Ry(pitch) Rx(roll) (columns bx, by, bz) and the body rates
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    sw, cw = math.sin(yaw), math.cos(yaw)
    bx0, bx1, bx2 = cw * cp, sw * cp, -sp
    by0, by1, by2 = cw * sp * sr - sw * cr, sw * sp * sr + cw * cr, cp * sr
    bz0, bz1, bz2 = cw * sp * cr + sw * sr, sw * sp * cr - cw * sr, cp * cr
    w0, w1, w2 = rd - sp * yd, cr * pd + sr * cp * yd, -sr * pd + cr * cp * yd
    # 4. collective thrust along the current body z
    thrust = fx * bz0 + fy * bz1 + fz * bz2
    thrust = 0.0 if 0.0 > thrust else thrust
    thrust = t_hi if t_hi < thrust else thrust
    # 5. SO(3) errors (A_ij = d_i . b_j) and moment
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
    # the rate loop (rate_moment with u = v)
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


def clamp_force(fx, fy, fz, fz_lo, f_hi, f_hi2):
    """The force clamps (N): vertical to [fz_lo, f_hi] first, then the horizontal part to
    |f| <= f_hi; returns ``(fx, fy, fz, |f|)``."""
    fz = fz_lo if fz_lo > fz else fz
    fz = f_hi if f_hi < fz else fz
    fh2 = fx * fx + fy * fy
    rest2 = f_hi2 - fz * fz
    if fh2 > rest2:
        k = math.sqrt(rest2 / fh2) if rest2 > 0.0 else 0.0
        fx, fy = fx * k, fy * k
        fh2 = fx * fx + fy * fy
    return fx, fy, fz, math.sqrt(fh2 + fz * fz)


def desired_frame(fx, fy, fz, fn, cy, sy, m, j, sn, euler_yaw):
    """The desired frame's columns (x, y, z) at the yaw reference (``cy``, ``sy``: its cosine and
    sine), and its rate and angular acceleration (world frame) from the plan's jerk ``j`` and snap
    ``sn`` (differential flatness)."""
    bx, by = cy * fx + sy * fy, -sy * fx + cy * fy
    hxz = math.sqrt(bx * bx + fz * fz)
    sf, cf = -by / fn, hxz / fn
    st, ct = bx / hxz, fz / hxz
    x0, x1, x2 = cy * ct, sy * ct, -st
    ly0, ly1 = st * sf, cf
    y0, y1, y2 = cy * ly0 - sy * ly1, sy * ly0 + cy * ly1, ct * sf
    z0, z1, z2 = fx / fn, fy / fn, fz / fn
    inv_t = m / fn
    j0, j1, j2 = j
    zj = z0 * j0 + z1 * j1 + z2 * j2
    h0, h1, h2 = inv_t * (j0 - zj * z0), inv_t * (j1 - zj * z1), inv_t * (j2 - zj * z2)
    wdx = -(h0 * y0 + h1 * y1 + h2 * y2)
    wdy = h0 * x0 + h1 * x1 + h2 * x2
    wdz = -sf * wdy / cf if euler_yaw else 0.0
    two_tdot = 2.0 * m * zj
    sx_, sy_ = (sn[0] * x0 + sn[1] * x1 + sn[2] * x2), (sn[0] * y0 + sn[1] * y1 + sn[2] * y2)
    adx = wdy * wdz - (m * sy_ + two_tdot * wdx) / fn
    ady = (m * sx_ - two_tdot * wdy) / fn - wdx * wdz
    adz = (-cf * wdx * wdy - sf * ady + sf * wdx * wdz) / cf if euler_yaw else 0.0
    return (x0, x1, x2, y0, y1, y2, z0, z1, z2), (wdx, wdy, wdz), (adx, ady, adz)


def body_frame(roll: float, pitch: float, yaw: float, roll_rate: float, pitch_rate: float,
               yaw_rate: float) -> tuple:
    """The current frame from the Euler state, each sine and cosine taken once.

    Returns:
        ``(body, w)``: the columns of R = Rz(yaw) Ry(pitch) Rx(roll), ``(bx0, bx1, bx2, by0, ...,
        bz2)``, and the body rates (rad/s) of the Euler rates.
    """
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    sw, cw = math.sin(yaw), math.cos(yaw)
    body = (cw * cp, sw * cp, -sp,
            cw * sp * sr - sw * cr, sw * sp * sr + cw * cr, cp * sr,
            cw * sp * cr + sw * sr, sw * sp * cr - cw * sr, cp * cr)
    w = (roll_rate - sp * yaw_rate, cr * pitch_rate + sr * cp * yaw_rate, -sr * pitch_rate + cr * cp * yaw_rate)
    return body, w


def attitude_error(desired: tuple, body: tuple) -> tuple:
    """The SO(3) attitude error e_R = vee(R_d^T R - R^T R_d) / 2 of the desired frame's columns
    ``desired`` and the current one's ``body`` (each nine values, as :func:`body_frame`), from
    A_ij = d_i . b_j."""
    x0, x1, x2, y0, y1, y2, z0, z1, z2 = desired
    bx0, bx1, bx2, by0, by1, by2, bz0, bz1, bz2 = body
    a01 = x0 * by0 + x1 * by1 + x2 * by2
    a02 = x0 * bz0 + x1 * bz1 + x2 * bz2
    a10 = y0 * bx0 + y1 * bx1 + y2 * bx2
    a12 = y0 * bz0 + y1 * bz1 + y2 * bz2
    a20 = z0 * bx0 + z1 * bx1 + z2 * bx2
    a21 = z0 * by0 + z1 * by1 + z2 * by2
    return 0.5 * (a21 - a12), 0.5 * (a02 - a20), 0.5 * (a10 - a01)


def rate_moment(fast_t: tuple, w: tuple, er: tuple, v: tuple, u: tuple, p: tuple) -> tuple:
    """The body moment (N m) of the rate loop: the rate correction k_R / k_w e_R clipped to
    +-max_rate (the same law below the clip), the rate error against ``v``, the gyroscopic
    feedforward of the desired rate ``u`` and the desired angular acceleration ``p`` (body frame).

    Args:
        fast_t: :attr:`FlatnessConstants.fast_t`.
        w: the body rates (rad/s).
        er: the attitude error e_R.
        v: the desired rate of now, in the body frame (rad/s).
        u: the desired rate the feedforward uses (``v``, or a led one; rad/s).
        p: the desired angular acceleration (rad/s^2).

    Returns:
        ``(M_x, M_y, M_z)``.
    """
    q0, q1, q2, kw0, kw1, kw2, ia, ib, ic, rmax = fast_t[10:20]
    w0, w1, w2 = w
    v0, v1, v2 = v
    u0, u1, u2 = u
    e0, e1, e2 = q0 * er[0], q1 * er[1], q2 * er[2]
    e0 = -rmax if -rmax > e0 else (rmax if rmax < e0 else e0)
    e1 = -rmax if -rmax > e1 else (rmax if rmax < e1 else e1)
    e2 = -rmax if -rmax > e2 else (rmax if rmax < e2 else e2)
    d0 = -kw0 * ((w0 - v0) + e0) - (w1 * u2 - w2 * u1) + p[0]
    d1 = -kw1 * ((w1 - v1) + e1) - (w2 * u0 - w0 * u2) + p[1]
    d2 = -kw2 * ((w2 - v2) + e2) - (w0 * u1 - w1 * u0) + p[2]
    iw0, iw1, iw2 = ia * w0, ib * w1, ic * w2
    return (ia * d0 + (w1 * iw2 - w2 * iw1), ib * d1 + (w2 * iw0 - w0 * iw2), ic * d2 + (w0 * iw1 - w1 * iw0))


__all__ = ["FLAT_REFERENCE_SIZE", "FlatnessConstants", "FlatnessGains", "attitude_error", "body_frame", "clamp_force",
           "desired_frame", "flatness_control_floats", "rate_moment"]
