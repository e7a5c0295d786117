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

from drake_ca.core.flatness_law import (
    FlatnessConstants,
    attitude_error,
    body_frame,
    clamp_force,
    desired_frame,
    rate_moment,
)

FEEDFORWARD_SIZE = 9
"""The lead's input: the plan's acceleration, jerk and snap at ``t + tau`` (world frame, 3 each)."""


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
    fx, fy, fz, fn = clamp_force(m * (r[6] + bx_), m * (r[7] + by_), m * (r[8] + bz_ + g), fz_lo, f_hi, f_hi2)
    ax, ay, az, an = clamp_force(m * (ff[0] + bx_), m * (ff[1] + by_), m * (ff[2] + bz_ + g), fz_lo, f_hi, f_hi2)
    now, wd, _ = desired_frame(fx, fy, fz, fn, cy, sy, m, r[9:12], r[12:15], euler_yaw)
    ahead, wd_a, ad_a = desired_frame(ax, ay, az, an, cy, sy, m, ff[3:6], ff[6:9], euler_yaw)
    body, w = body_frame(roll, pitch, yaw, rd, pd, yd)
    bx0, bx1, bx2, by0, by1, by2, bz0, bz1, bz2 = body
    thrust = ax * bz0 + ay * bz1 + az * bz2  # the collective of t + tau, along the current body z
    thrust = 0.0 if 0.0 > thrust else thrust
    thrust = t_hi if t_hi < thrust else thrust
    er0, er1, er2 = attitude_error(now, body)

    def body(v):
        return (bx0 * v[0] + bx1 * v[1] + bx2 * v[2], by0 * v[0] + by1 * v[1] + by2 * v[2],
                bz0 * v[0] + bz1 * v[1] + bz2 * v[2])

    v0, v1, v2 = body(_to_world(now, wd))          # desired rate of t (the rate error)
    u0, u1, u2 = body(_to_world(ahead, wd_a))      # desired rate of t + tau (feedforward)
    p0, p1, p2 = body(_to_world(ahead, ad_a))      # desired angular acceleration of t + tau
    return (thrust, *rate_moment(c.fast_t, w, (er0, er1, er2), (v0, v1, v2), (u0, u1, u2), (p0, p1, p2)))


__all__ = ["FEEDFORWARD_SIZE", "flatness_lead_floats"]
