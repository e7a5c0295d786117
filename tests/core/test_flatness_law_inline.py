"""The flatness law written out in one body is its steps' composition, bit for bit.

``flatness_control_floats`` writes out ``clamp_force``, ``desired_frame``, ``body_frame``,
``attitude_error`` and ``rate_moment`` (those stay for ``core/flatness_lead.py``) for speed; this
holds the two copies together on random states and references, for every vehicle preset.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from drake_ca.core.flatness_law import (
    FlatnessConstants,
    FlatnessGains,
    attitude_error,
    body_frame,
    clamp_force,
    desired_frame,
    flatness_control_floats,
    rate_moment,
)
from drake_ca.core.vehicles import PRESETS


def _composed(s, r, c: FlatnessConstants) -> tuple:
    """The law as the composition of its steps (the code before it was written out in one body)."""
    if not math.isfinite(sum(s) + sum(r)):
        raise ValueError(f"controller input is not finite: state={s!r}, reference={r!r}; "
                         "finite values are required")
    (kp, kd, m, g, fz_lo, f_hi, f_hi2, t_hi, cy, sy, q0, q1, q2, kw0, kw1, kw2,
     ia, ib, ic, rmax, euler_yaw, kpz, kdz) = c.fast_t
    s0, s1, s2, roll, pitch, yaw, s6, s7, s8, rd, pd, yd = s
    # 1. desired force, clamped (vertical first)
    fx = m * ((r[6] + kp * (r[0] - s0)) + kd * (r[3] - s6))
    fy = m * ((r[7] + kp * (r[1] - s1)) + kd * (r[4] - s7))
    fz = m * (((r[8] + kpz * (r[2] - s2)) + kdz * (r[5] - s8)) + g)
    fx, fy, fz, fn = clamp_force(fx, fy, fz, fz_lo, f_hi, f_hi2)
    # 2. desired frame at the yaw reference, R_d = Rz(psi) Ry(theta) Rx(phi), and 3. the
    # feedforward rate and angular acceleration from jerk and snap on it
    desired, (wdx, wdy, wdz), (adx, ady, adz) = desired_frame(fx, fy, fz, fn, cy, sy, m, r[9:12], r[12:15],
                                                              euler_yaw)
    x0, x1, x2, y0, y1, y2, z0, z1, z2 = desired
    # current frame R = Rz(yaw) Ry(pitch) Rx(roll)
    body, w = body_frame(roll, pitch, yaw, rd, pd, yd)
    bx0, bx1, bx2, by0, by1, by2, bz0, bz1, bz2 = body
    # 4. collective thrust along the current body z
    thrust = fx * bz0 + fy * bz1 + fz * bz2
    thrust = 0.0 if 0.0 > thrust else thrust
    thrust = t_hi if t_hi < thrust else thrust
    # 5. SO(3) errors and moment
    er0, er1, er2 = attitude_error((x0, x1, x2, y0, y1, y2, z0, z1, z2), body)
    # desired angular velocity / acceleration in world, then in the current body frame
    W0 = wdx * x0 + wdy * y0 + wdz * z0
    W1 = wdx * x1 + wdy * y1 + wdz * z1
    W2 = wdx * x2 + wdy * y2 + wdz * z2
    A0 = adx * x0 + ady * y0 + adz * z0
    A1 = adx * x1 + ady * y1 + adz * z1
    A2 = adx * x2 + ady * y2 + adz * z2
    v0, v1, v2 = bx0 * W0 + bx1 * W1 + bx2 * W2, by0 * W0 + by1 * W1 + by2 * W2, bz0 * W0 + bz1 * W1 + bz2 * W2
    p0, p1, p2 = bx0 * A0 + bx1 * A1 + bx2 * A2, by0 * A0 + by1 * A1 + by2 * A2, bz0 * A0 + bz1 * A1 + bz2 * A2
    return (thrust, *rate_moment(c.fast_t, w, (er0, er1, er2), (v0, v1, v2), (v0, v1, v2),
                                 (p0, p1, p2)))


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_the_written_out_law_is_its_steps_composition_bit_for_bit(name):
    rng = np.random.default_rng(11)
    for yaw in (0.0, 0.7, -2.9):
        c = FlatnessConstants.create(vehicle=PRESETS[name].vehicle_config(), gains=FlatnessGains(),
                                     yaw_reference_rad=yaw)
        for scale in (1e-3, 1.0, 30.0):
            for _ in range(100):
                s = (rng.standard_normal(12) * scale).tolist()
                s[3:6] = (rng.uniform(-1.2, 1.2, 3)).tolist()  # roll, pitch, yaw away from gimbal lock
                r = (rng.standard_normal(15) * scale).tolist()
                new, ref = flatness_control_floats(s, r, c), _composed(s, r, c)
                assert [repr(x) for x in new] == [repr(x) for x in ref]
                assert all(math.isfinite(x) for x in new)
