"""The X airframe on Drake's "+" ``QuadrotorPlant``: nose offset, yaw reference and the mixer.

Drake's plant has its rotors in a "+" on the body axes: rotor 0 at +x, 1 at +y, 2 at -x, 3 at
-y, each ``L = vehicle.arm_length_m`` from the centre. With ``kF = 1`` (the inputs are rotor
thrusts ``u`` in newtons) the plant's collective thrust and body moment are::

    T = u0 + u1 + u2 + u3,  Mx = L (u1 - u3),  My = L (u2 - u0),  Mz = kM (u0 - u1 + u2 - u3)

with ``kM = vehicle.yaw_moment_coefficient_m``. The project's X airframe *is* that plant, with
its nose on the body diagonal between rotor 0 and rotor 1 (:data:`NOSE_YAW_OFFSET_RAD`, 45 deg
about body z); seen from the nose the rotors form an X. The offset is a yaw offset only: each
UAV holds the plant yaw ``heading - 45 deg`` (:func:`yaw_reference_for_heading`), so the mixer
is the plant's own and the inertia is the same for both readings (:mod:`drake_ca.core.config`).

:class:`RotorMixer` is that mixer, built from the vehicle (:meth:`RotorMixer.from_vehicle`, as
rotorpy's ``SE3Control`` builds its mixer from ``quad_params``), in both directions:

* :meth:`RotorMixer.unmix`: the exact inverse, vectorised, no limits (the flat inverse,
  :mod:`drake_ca.core.flat_inverse`);
* :meth:`RotorMixer.allocate`: rotor thrusts kept in ``[0, u_max]`` with priorities, on Python
  floats (both tracking controllers call it at every integrator stage).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from drake_ca.core.portable import solve_small

if TYPE_CHECKING:
    from drake_ca.core.config import VehicleConfig

NOSE_YAW_OFFSET_RAD = math.pi / 4.0
"""Angle of the nose from body +x (rotor 0) towards body +y (rotor 1)."""


def yaw_reference_for_heading(heading_rad: float) -> float:
    """Return the plant yaw that puts the X airframe's nose along ``heading_rad``.

    Args:
        heading_rad: Direction of flight in the world x-y plane, from +x, counter-clockwise.

    Returns:
        ``heading_rad - 45 deg``, wrapped to [-pi, pi).
    """
    yaw = heading_rad - NOSE_YAW_OFFSET_RAD
    return (yaw + math.pi) % (2.0 * math.pi) - math.pi


def _yaw_scale(scale: float, u: float, y: float, umax: float) -> float:
    """The yaw share's scale after one rotor (command ``u``, yaw share ``y``) keeps it in [0, umax];
    a rotor with no yaw share leaves it (a rounding-level u < 0 is the Saturation's)."""
    if y != 0.0:
        if u + scale * y > umax:
            return (umax - u) / y
        if u + scale * y < 0.0:
            return -u / y
    return scale


@dataclass(frozen=True, kw_only=True)
class RotorMixer:
    """Collective thrust and body moment <-> the 4 rotor thrusts of the "+" plant.

    Build with :meth:`from_vehicle`. Compared and hashed by its three parameters.
    """

    arm_m: float
    """Centre to rotor centre (Drake's L)."""
    yaw_moment_coefficient_m: float
    """Rotor drag torque per newton of thrust (Drake's kM)."""
    max_rotor_thrust_n: float
    """Per-rotor thrust limit u_max (the lower limit is 0)."""
    matrix: np.ndarray = field(init=False, repr=False, compare=False)
    """(4, 4): ``[T, Mx, My, Mz] = matrix @ u`` (module docstring)."""
    inverse: np.ndarray = field(init=False, repr=False, compare=False)
    """(4, 4): the inverse of ``matrix`` (:func:`drake_ca.core.portable.solve_small`); :meth:`allocate` uses its columns."""
    roll_pitch_t: tuple = field(init=False, repr=False, compare=False)
    yaw_t: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        arm, k_m = self.arm_m, self.yaw_moment_coefficient_m
        matrix = np.array([[1.0, 1.0, 1.0, 1.0],
                           [0.0, arm, 0.0, -arm],
                           [-arm, 0.0, arm, 0.0],
                           [k_m, -k_m, k_m, -k_m]])
        # Gauss-Jordan in Python floats, not LAPACK: its inverse is the same bits on every CPU
        # (a LAPACK kernel's rounding of the zero shares changes flown runs in the last bits).
        inverse = solve_small(matrix, np.eye(4))
        put = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        put("matrix", matrix)
        put("inverse", inverse)
        # Python-float copies for the hot path (allocate).
        put("roll_pitch_t", tuple(tuple(row) for row in inverse[:, 1:3].tolist()))
        put("yaw_t", tuple(inverse[:, 3].tolist()))

    @classmethod
    def from_vehicle(cls, vehicle: VehicleConfig) -> RotorMixer:
        """The mixer of ``vehicle`` (arm length, kM, rotor thrust limit)."""
        return cls(arm_m=vehicle.arm_length_m,
                   yaw_moment_coefficient_m=vehicle.yaw_moment_coefficient_m,
                   max_rotor_thrust_n=vehicle.max_rotor_thrust_n)

    def unmix(self, thrust_n, moment_n_m) -> np.ndarray:
        """Rotor thrusts (..., 4) for a collective thrust and body moment (exact, no limits)."""
        moment = np.asarray(moment_n_m, dtype=float)
        t = np.asarray(thrust_n, dtype=float)
        k_m, arm = self.yaw_moment_coefficient_m, self.arm_m
        even, odd = 0.5 * (t + moment[..., 2] / k_m), 0.5 * (t - moment[..., 2] / k_m)
        mx, my = moment[..., 0] / arm, moment[..., 1] / arm
        return np.stack([0.5 * (even - my), 0.5 * (odd + mx), 0.5 * (even + my),
                         0.5 * (odd - mx)], axis=-1)

    def allocate(self, thrust_n: float, mx: float, my: float, mz: float) -> tuple:
        """Rotor thrusts (4 floats) for a collective thrust and body moment, in ``[0, u_max]``.

        Priorities: roll/pitch moment, then collective, then yaw moment. The roll/pitch rotor
        differences are scaled down only if they alone span more than ``u_max``; the collective
        is shifted as little as needed to fit them ("air mode"); the yaw differences (which
        need large thrust differences since kM is small) get whatever room is left. The rotor
        Saturation then never distorts the roll/pitch moment. Written on Python floats: it runs
        for every UAV at every integrator stage.
        """
        umax = self.max_rotor_thrust_n
        (a0, b0), (a1, b1), (a2, b2), (a3, b3) = self.roll_pitch_t
        r0, r1, r2, r3 = a0 * mx + b0 * my, a1 * mx + b1 * my, a2 * mx + b2 * my, a3 * mx + b3 * my
        lo, hi = min(r0, r1, r2, r3), max(r0, r1, r2, r3)
        if hi - lo > umax:
            k = umax / (hi - lo)
            r0, r1, r2, r3 = r0 * k, r1 * k, r2 * k, r3 * k
            lo, hi = min(r0, r1, r2, r3), max(r0, r1, r2, r3)
        base = 0.25 * thrust_n  # the collective's share per rotor (column 0 of the inverse)
        base = -lo if -lo > base else base
        base = umax - hi if umax - hi < base else base
        u0, u1, u2, u3 = base + r0, base + r1, base + r2, base + r3
        y0, y1, y2, y3 = self.yaw_t
        y0, y1, y2, y3 = y0 * mz, y1 * mz, y2 * mz, y3 * mz
        # The yaw share's scale, rotor by rotor (in order: each rotor's bound sees the scale so far).
        scale = _yaw_scale(1.0, u0, y0, umax)
        scale = _yaw_scale(scale, u1, y1, umax)
        scale = _yaw_scale(scale, u2, y2, umax)
        scale = _yaw_scale(scale, u3, y3, umax)
        scale = 0.0 if 0.0 > scale else scale
        return (u0 + scale * y0, u1 + scale * y1, u2 + scale * y2, u3 + scale * y3)

    def mix(self, thrust_n: float, moment_n_m) -> np.ndarray:
        """:meth:`allocate` for a thrust and a moment 3-sequence; returns a (4,) array."""
        m = [float(x) for x in moment_n_m]
        return np.array(self.allocate(float(thrust_n), m[0], m[1], m[2]))


__all__ = ["NOSE_YAW_OFFSET_RAD", "RotorMixer", "yaw_reference_for_heading"]
