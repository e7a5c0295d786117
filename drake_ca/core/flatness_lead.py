"""The flatness law with a rotor lag's lead: the feedforward of ``t + tau``, the targets of ``t``.

A rotor whose thrust lags its command by tau (``tau u' + u = u_cmd``) delivers the thrust of a
command about tau late, so the commanded collective thrust and body moment should be the ones the
plan needs tau later. Feeding the whole law the plan's acceleration, jerk and snap of ``t + tau``
(what :class:`~drake_ca.systems.trajectory.PlanTrajectorySource` with ``preview_s`` does) leads
those, but it also leads the attitude the law steers to: the desired frame ``R_d`` comes from the
acceleration of ``t + tau``, so the attitude loop pulls the airframe tau ahead of the plan, the
lateral acceleration runs tau early and the position loop has to take the error back. Near hover,
one axis, with the attitude loop's feedforward ``theta_r''`` and targets ``theta_r, theta_r'`` all
of ``t + tau``::

    (tau s + 1) s^2 Theta = (s^2 + kd s + kp) e^(s tau) Theta_r - (kd s + kp) Theta
    =>  Theta / Theta_r = 1 + tau s + O(s^2)          (the attitude leads by tau)

while with only the feedforward of ``t + tau`` and the targets of ``t``::

    (tau s + 1) s^2 Theta = s^2 e^(s tau) Theta_r + (kd s + kp) (Theta_r - Theta)
    =>  Theta / Theta_r = 1 + (tau^2 / 2) s^4 / kp + O(s^5).

:func:`flatness_lead_floats` is that split: the force ``f = m (a_r + kp e_p + kd e_v + g e_z)``
with the acceleration of ``t`` sets ``R_d`` and the desired rate ``w_d`` (from the jerk of ``t``),
which the attitude errors ``e_R``, ``e_w`` are measured against; the same feedback with the
acceleration of ``t + tau`` gives the collective thrust ``T = f_ahead . z_b``; and the angular
acceleration feedforward ``R^T R_d w_dot_d - w x (R^T R_d w_d)`` is the one of ``t + tau``
(``R_d``, ``w_d`` and ``w_dot_d`` from the acceleration, jerk and snap then). Clamps, gains and the
moment ``M = J w_dot + w x J w`` are :func:`~drake_ca.core.flatness_law.flatness_control_floats`'s;
with the feedforward of ``t`` itself it is that law (tested to rounding). Python floats, as the
law: it runs for every lagged UAV at every integrator stage.
"""

from __future__ import annotations

import math

from drake_ca.core.flatness_law import FlatnessConstants

FEEDFORWARD_SIZE = 9
"""The lead's input: the plan's acceleration, jerk and snap at ``t + tau`` (world frame, 3 each)."""


def _force(fx, fy, fz, fz_lo, f_hi, f_hi2):
    """The law's clamps: vertical first, then the horizontal part to |f| <= f_hi."""
    fz = fz_lo if fz_lo > fz else fz
    fz = f_hi if f_hi < fz else fz
    fh2 = fx * fx + fy * fy
    rest2 = f_hi2 - fz * fz
    if fh2 > rest2:
        k = math.sqrt(rest2 / fh2) if rest2 > 0.0 else 0.0
        fx, fy = fx * k, fy * k
        fh2 = fx * fx + fy * fy
    return fx, fy, fz, math.sqrt(fh2 + fz * fz)


def _desired(fx, fy, fz, fn, cy, sy, m, j, sn, euler_yaw):
    """Desired frame columns (x, y, z), rate and angular acceleration for a force, jerk and snap."""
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


def _to_world(frame, v):
    x0, x1, x2, y0, y1, y2, z0, z1, z2 = frame
    return (v[0] * x0 + v[1] * y0 + v[2] * z0, v[0] * x1 + v[1] * y1 + v[2] * z1,
            v[0] * x2 + v[1] * y2 + v[2] * z2)


def flatness_lead_floats(s, r, ff, c: FlatnessConstants) -> tuple:
    """Collective thrust and body moment ``(T, Mx, My, Mz)`` (module docstring).

    Args:
        s: Plant state ``[p, rpy, p_dot, rpy_dot]`` (12 floats).
        r: The plan's ``[p, v, a, j, s]`` at ``t`` (15).
        ff: The plan's ``[a, j, s]`` at ``t + tau`` (9).
        c: The law's constants.

    Raises:
        ValueError: a non-finite input.
    """
    if not math.isfinite(sum(s) + sum(r) + sum(ff)):
        raise ValueError(f"controller input is not finite: state={s!r}, reference={r!r}, "
                         f"feedforward={ff!r}; finite values are required")
    (kp, kd, m, g, fz_lo, f_hi, f_hi2, t_hi, cy, sy, q0, q1, q2, kw0, kw1, kw2,
     ia, ib, ic, rmax, euler_yaw, kpz, kdz) = c.fast_t
    s0, s1, s2, roll, pitch, yaw, s6, s7, s8, rd, pd, yd = s
    bx_ = kp * (r[0] - s0) + kd * (r[3] - s6)
    by_ = kp * (r[1] - s1) + kd * (r[4] - s7)
    bz_ = kpz * (r[2] - s2) + kdz * (r[5] - s8)
    fx, fy, fz, fn = _force(m * (r[6] + bx_), m * (r[7] + by_), m * (r[8] + bz_ + g), fz_lo, f_hi, f_hi2)
    ax, ay, az, an = _force(m * (ff[0] + bx_), m * (ff[1] + by_), m * (ff[2] + bz_ + g), fz_lo, f_hi, f_hi2)
    now, wd, _ = _desired(fx, fy, fz, fn, cy, sy, m, r[9:12], r[12:15], euler_yaw)
    ahead, wd_a, ad_a = _desired(ax, ay, az, an, cy, sy, m, ff[3:6], ff[6:9], euler_yaw)
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    sw, cw = math.sin(yaw), math.cos(yaw)
    bx0, bx1, bx2 = cw * cp, sw * cp, -sp
    by0, by1, by2 = cw * sp * sr - sw * cr, sw * sp * sr + cw * cr, cp * sr
    bz0, bz1, bz2 = cw * sp * cr + sw * sr, sw * sp * cr - cw * sr, cp * cr
    thrust = ax * bz0 + ay * bz1 + az * bz2  # the collective of t + tau, along the current body z
    thrust = 0.0 if 0.0 > thrust else thrust
    thrust = t_hi if t_hi < thrust else thrust
    x0, x1, x2, y0, y1, y2, z0, z1, z2 = now
    a01 = x0 * by0 + x1 * by1 + x2 * by2
    a02 = x0 * bz0 + x1 * bz1 + x2 * bz2
    a10 = y0 * bx0 + y1 * bx1 + y2 * bx2
    a12 = y0 * bz0 + y1 * bz1 + y2 * bz2
    a20 = z0 * bx0 + z1 * bx1 + z2 * bx2
    a21 = z0 * by0 + z1 * by1 + z2 * by2
    er0, er1, er2 = 0.5 * (a21 - a12), 0.5 * (a02 - a20), 0.5 * (a10 - a01)

    def body(v):
        return (bx0 * v[0] + bx1 * v[1] + bx2 * v[2], by0 * v[0] + by1 * v[1] + by2 * v[2],
                bz0 * v[0] + bz1 * v[1] + bz2 * v[2])

    v0, v1, v2 = body(_to_world(now, wd))          # desired rate of t (the rate error)
    u0, u1, u2 = body(_to_world(ahead, wd_a))      # desired rate of t + tau (feedforward)
    p0, p1, p2 = body(_to_world(ahead, ad_a))      # desired angular acceleration of t + tau
    w0, w1, w2 = rd - sp * yd, cr * pd + sr * cp * yd, -sr * pd + cr * cp * yd
    e0, e1, e2 = q0 * er0, q1 * er1, q2 * er2
    e0 = -rmax if -rmax > e0 else (rmax if rmax < e0 else e0)
    e1 = -rmax if -rmax > e1 else (rmax if rmax < e1 else e1)
    e2 = -rmax if -rmax > e2 else (rmax if rmax < e2 else e2)
    d0 = -kw0 * ((w0 - v0) + e0) - (w1 * u2 - w2 * u1) + p0
    d1 = -kw1 * ((w1 - v1) + e1) - (w2 * u0 - w0 * u2) + p1
    d2 = -kw2 * ((w2 - v2) + e2) - (w0 * u1 - w1 * u0) + p2
    iw0, iw1, iw2 = ia * w0, ib * w1, ic * w2
    return (thrust, ia * d0 + (w1 * iw2 - w2 * iw1), ib * d1 + (w2 * iw0 - w0 * iw2),
            ic * d2 + (w0 * iw1 - w1 * iw0))


__all__ = ["FEEDFORWARD_SIZE", "flatness_lead_floats"]
