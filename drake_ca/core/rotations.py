"""Frames and rotations, in one place (numpy only).

Horizontal frames: a UAV may fly in its own frame, the world rotated about z by its heading
(its yaw-aligned frame, :mod:`drake_ca.systems.world`). Gravity is along z, so the
physics in that frame is the physics in the world; only x-y vectors rotate.

* :func:`frame_to_world_xy`: x-y components expressed in the frame, rotated into the world.
* :func:`world_to_frame_xy`: the inverse, bitwise equal to ``frame_to_world_xy(x, -heading)``
  (``sin`` is odd and negation is exact).

Both take x-y on the *last* axis, ``(..., 2)``, so rows of states, polynomial coefficients
``(segments, order, 2)`` and single vectors all pass unchanged.

3-D attitude, in the conventions of Drake's ``QuadrotorPlant`` (state ``[p, rpy, p_dot,
rpy_dot]``, ``R = Rz(yaw) Ry(pitch) Rx(roll)``, Drake's ``RollPitchYaw``); exact conversions,
no small-angle approximation:

* :func:`rotation_from_rpy`: ``R`` (vectorised over leading axes).
* :func:`desired_roll_pitch_yaw`: the attitude with a given Euler yaw whose body z axis points
  along a force (trim attitudes, initial guesses).
* Euler kinematics: :func:`body_rate_from_rpy_rate` (``w = E(rpy) rpy_dot``, Drake's
  ``CalcAngularVelocityInChildFromRpyDt``), its inverse :func:`rpy_rate_from_body_rate`
  (singular at pitch = +-90 deg), :func:`body_acceleration_from_rpy_ddot`
  (``w_dot = E rpy_ddot + E_dot rpy_dot``) and its inverse
  :func:`rpy_ddot_from_body_acceleration`.
* :func:`euler_rate_to_body_moment`: the body moment that produces a given ``rpy_ddot`` in
  the plant's rotational dynamics ``J w_dot + w x J w = M``.
"""

from __future__ import annotations

import math

import numpy as np

from drake_ca.core.portable import matvec


def frame_to_world_xy(x, heading_rad: float) -> np.ndarray:
    """``(..., 2)`` x-y components in a frame rotated by ``heading_rad``, in the world."""
    x = np.asarray(x, dtype=float)
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    out = np.empty_like(x)
    out[..., 0] = c * x[..., 0] - s * x[..., 1]
    out[..., 1] = s * x[..., 0] + c * x[..., 1]
    return out


def rotate_xy_each(x, heading_rad) -> np.ndarray:
    """``(..., 2)`` x-y vectors, each turned by its own heading ``(...)`` (counter-clockwise):
    :func:`frame_to_world_xy` for a batch of headings (numpy's cos and sin)."""
    x = np.asarray(x, dtype=float)
    c, s = np.cos(heading_rad), np.sin(heading_rad)
    return np.stack([c * x[..., 0] - s * x[..., 1], s * x[..., 0] + c * x[..., 1]], axis=-1)


def world_to_frame_xy(x, heading_rad: float) -> np.ndarray:
    """``(..., 2)`` world x-y components, expressed in a frame rotated by ``heading_rad``."""
    x = np.asarray(x, dtype=float)
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    out = np.empty_like(x)
    out[..., 0] = c * x[..., 0] + s * x[..., 1]
    out[..., 1] = -s * x[..., 0] + c * x[..., 1]
    return out


def rotation_from_rpy(rpy) -> np.ndarray:
    """``R = Rz(yaw) Ry(pitch) Rx(roll)`` (3x3; ``(..., 3)`` input gives ``(..., 3, 3)``)."""
    rpy = np.asarray(rpy, dtype=float)
    sr, cr = np.sin(rpy[..., 0]), np.cos(rpy[..., 0])
    sp, cp = np.sin(rpy[..., 1]), np.cos(rpy[..., 1])
    sy, cy = np.sin(rpy[..., 2]), np.cos(rpy[..., 2])
    rows = [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def desired_roll_pitch_yaw(force_n, yaw_rad: float) -> np.ndarray:
    """Roll-pitch-yaw (Drake's R = Rz Ry Rx) with Euler yaw ``yaw_rad`` and body z along force.

    With ``f' = Rz(-yaw) f / |f|`` and ``Ry(pitch) Rx(roll) e_z = [sp cr, -sr, cp cr]``:
    ``roll = atan2(-f'_y, hypot(f'_x, f'_z))`` and ``pitch = atan2(f'_x, f'_z)``.
    """
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    fx = cy * force_n[0] + sy * force_n[1]
    fy = -sy * force_n[0] + cy * force_n[1]
    fz = force_n[2]
    return np.array([math.atan2(-fy, math.hypot(fx, fz)), math.atan2(fx, fz), yaw_rad])


def body_rate_from_rpy_rate(rpy, rpy_dot) -> np.ndarray:
    """Body angular velocity ``w = E(rpy) rpy_dot`` (Drake's CalcAngularVelocityInChildFromRpyDt)."""
    rpy, rd = np.asarray(rpy, dtype=float), np.asarray(rpy_dot, dtype=float)
    sr, cr = np.sin(rpy[..., 0]), np.cos(rpy[..., 0])
    sp, cp = np.sin(rpy[..., 1]), np.cos(rpy[..., 1])
    r, p, y = rd[..., 0], rd[..., 1], rd[..., 2]
    return np.stack([r - sp * y, cr * p + sr * cp * y, -sr * p + cr * cp * y], axis=-1)


def rpy_rate_from_body_rate(rpy, w) -> np.ndarray:
    """Inverse of :func:`body_rate_from_rpy_rate` (singular at pitch = +-90 deg)."""
    rpy, w = np.asarray(rpy, dtype=float), np.asarray(w, dtype=float)
    sr, cr = np.sin(rpy[..., 0]), np.cos(rpy[..., 0])
    sp, cp = np.sin(rpy[..., 1]), np.cos(rpy[..., 1])
    wx, wy, wz = w[..., 0], w[..., 1], w[..., 2]
    yd = (sr * wy + cr * wz) / cp
    return np.stack([wx + sp * yd, cr * wy - sr * wz, yd], axis=-1)


def body_acceleration_from_rpy_ddot(rpy, rpy_dot, rpy_ddot) -> np.ndarray:
    """``w_dot = E rpy_ddot + E_dot rpy_dot`` (the time derivative of the body rate)."""
    rpy = np.asarray(rpy, dtype=float)
    rd_, dd = np.asarray(rpy_dot, dtype=float), np.asarray(rpy_ddot, dtype=float)
    sr, cr = np.sin(rpy[..., 0]), np.cos(rpy[..., 0])
    sp, cp = np.sin(rpy[..., 1]), np.cos(rpy[..., 1])
    rd, pd, yd = rd_[..., 0], rd_[..., 1], rd_[..., 2]
    rdd, pdd, ydd = dd[..., 0], dd[..., 1], dd[..., 2]
    return np.stack([
        rdd - sp * ydd - cp * pd * yd,
        cr * pdd + sr * cp * ydd - sr * rd * pd + (cr * cp * rd - sr * sp * pd) * yd,
        -sr * pdd + cr * cp * ydd - cr * rd * pd - (sr * cp * rd + cr * sp * pd) * yd,
    ], axis=-1)


def rpy_ddot_from_body_acceleration(rpy, rpy_dot, w_dot) -> np.ndarray:
    """Inverse of :func:`body_acceleration_from_rpy_ddot`: the rpy_ddot the plant integrates."""
    zero = np.zeros_like(np.asarray(rpy_dot, dtype=float))
    bias = body_acceleration_from_rpy_ddot(rpy, rpy_dot, zero)
    return rpy_rate_from_body_rate(rpy, np.asarray(w_dot, dtype=float) - bias)


def euler_rate_to_body_moment(rpy, rpy_dot, rpy_ddot, inertia: np.ndarray) -> np.ndarray:
    """Body moment (3,) that produces ``rpy_ddot`` in QuadrotorPlant's rotational dynamics.

    ``M = J w_dot + w x J w`` with ``w`` from :func:`body_rate_from_rpy_rate` and ``w_dot``
    from :func:`body_acceleration_from_rpy_ddot`, for one attitude (3-vectors).
    """
    inertia = np.asarray(inertia, dtype=float)
    w = body_rate_from_rpy_rate(rpy, rpy_dot)
    w_dot = body_acceleration_from_rpy_ddot(rpy, rpy_dot, rpy_ddot)
    return matvec(inertia, w_dot) + np.cross(w, matvec(inertia, w))


__all__ = [
    "body_acceleration_from_rpy_ddot",
    "body_rate_from_rpy_rate",
    "desired_roll_pitch_yaw",
    "euler_rate_to_body_moment",
    "frame_to_world_xy",
    "rotate_xy_each",
    "rotation_from_rpy",
    "rpy_ddot_from_body_acceleration",
    "rpy_rate_from_body_rate",
    "world_to_frame_xy",
]
