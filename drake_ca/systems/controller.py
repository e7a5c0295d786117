"""Cascaded PD controller: position PD with feed-forward -> attitude -> attitude PD -> mixer.

The control law is a plain numpy function, :func:`pd_control_law`, tested without Drake;
:class:`PdController` is the thin Drake ``LeafSystem`` around it (continuous, direct
feedthrough output, no state).

Law, for the plant state ``x = [p, rpy, p_dot, rpy_dot]`` and reference ``[p_r, v_r, a_r]``:

1. ``a_cmd = a_r + kp (p_r - p) + kd (v_r - p_dot)``; desired force ``f = m (a_cmd + g e_z)``.
2. Clamp ``f``: vertical part in ``[min_collective, max_collective] x 4 u_max``; horizontal part
   limited to the tilt ``max_tilt_deg`` and to ``|f| <= max_collective x 4 u_max`` (altitude
   keeps priority over lateral acceleration; some thrust is left for the moments).
3. Desired attitude: roll and pitch that put body z along ``f`` at the *current* yaw (so a
   yaw error never misdirects the thrust), and the constant ``yaw_ref`` for yaw. Collective thrust ``T = f . z_body`` (current body z axis).
4. Attitude PD on the Euler angles, ``rpy_ddot = K_p e - K_d rpy_dot``, written as
   ``K_d (clip(K_p / K_d e, +-max_rate) - rpy_dot)`` (the same law below the rate limit), turned into body
   moments exactly: ``w = E(rpy) rpy_dot``, ``w_dot = E rpy_ddot + E_dot rpy_dot``,
   ``M = I w_dot + w x I w`` (the inverse of QuadrotorPlant's rotational dynamics).
5. Mixer: solve ``T = sum u``, ``Mx = L (u1 - u3)``, ``My = L (u2 - u0)``,
   ``Mz = kM (u0 - u1 + u2 - u3)`` for the 4 rotor thrusts, moments first (:func:`mix`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_ca.config import VehicleConfig
from drake_ca.errors import check_range
from drake_ca.systems.plant import NUM_ROTORS, STATE_SIZE

REFERENCE_SIZE = 9
"""Reference vector: position, velocity, acceleration in the world frame (3 each)."""


@dataclass(frozen=True, kw_only=True)
class ControllerGains:
    """Gains and limits of the cascaded PD controller (natural frequency^2 and 2 zeta wn)."""

    position_kp_1_s2: float = 25.0
    """Position error to commanded acceleration (wn = 5 rad/s)."""
    position_kd_1_s: float = 10.0
    """Velocity error to commanded acceleration (critically damped)."""
    attitude_kp_1_s2: float = 900.0
    """Roll/pitch error to angular acceleration (wn = 30 rad/s)."""
    attitude_kd_1_s: float = 60.0
    """Roll/pitch rate damping (critically damped)."""
    yaw_kp_1_s2: float = 100.0
    """Yaw error to yaw acceleration (wn = 10 rad/s)."""
    yaw_kd_1_s: float = 20.0
    """Yaw rate damping (critically damped)."""
    max_attitude_rate_rad_s: float = 10.0
    """Largest commanded Euler-angle rate (limits overshoot when the rotors saturate)."""
    max_tilt_deg: float = 75.0
    """Largest commanded tilt of the thrust vector from vertical."""
    max_collective_fraction: float = 0.9
    """Largest commanded collective thrust as a fraction of 4 u_max (rest left for moments)."""
    min_collective_fraction: float = 0.02
    """Smallest commanded vertical force as a fraction of 4 u_max (keeps the attitude defined)."""

    def __post_init__(self) -> None:
        for name in ("position_kp_1_s2", "position_kd_1_s", "attitude_kp_1_s2",
                     "attitude_kd_1_s", "yaw_kp_1_s2", "yaw_kd_1_s"):
            check_range(name, getattr(self, name), 0.0, math.inf, low_open=True)
        check_range("max_attitude_rate_rad_s", self.max_attitude_rate_rad_s, 0.0, math.inf,
                    low_open=True)
        check_range("max_tilt_deg", self.max_tilt_deg, 0.0, 89.0, low_open=True)
        check_range("max_collective_fraction", self.max_collective_fraction, 0.0, 1.0,
                    low_open=True)
        check_range("min_collective_fraction", self.min_collective_fraction, 0.0,
                    self.max_collective_fraction, high_open=True)


@dataclass(frozen=True)
class ControlLawConstants:
    """Everything :func:`pd_control_law` needs, precomputed once (build with :meth:`create`)."""

    mass_kg: float
    gravity_m_s2: float
    inertia_kg_m2: np.ndarray
    yaw_reference_rad: float
    kp_position: float
    kd_position: float
    kp_attitude: np.ndarray
    kd_attitude: np.ndarray
    min_force_z_n: float
    max_force_n: float
    tan_max_tilt: float
    max_rotor_n: float
    max_rate: float
    inverse_mixer: np.ndarray

    @classmethod
    def create(
        cls, *, vehicle: VehicleConfig, gains: ControllerGains, yaw_reference_rad: float
    ) -> ControlLawConstants:
        """Precompute the law's constants from the vehicle, gains and yaw reference."""
        check_range("yaw_reference_rad", yaw_reference_rad, -4.0 * math.pi, 4.0 * math.pi)
        arm, k_m = vehicle.arm_length_m, vehicle.yaw_moment_coefficient_m
        mixer = np.array([[1.0, 1.0, 1.0, 1.0],
                          [0.0, arm, 0.0, -arm],
                          [-arm, 0.0, arm, 0.0],
                          [k_m, -k_m, k_m, -k_m]])
        total_n = NUM_ROTORS * vehicle.max_rotor_thrust_n
        return cls(
            mass_kg=vehicle.mass_kg,
            gravity_m_s2=vehicle.gravity_m_s2,
            inertia_kg_m2=np.asarray(vehicle.inertia_kg_m2, dtype=float),
            yaw_reference_rad=float(yaw_reference_rad),
            kp_position=gains.position_kp_1_s2,
            kd_position=gains.position_kd_1_s,
            kp_attitude=np.array([gains.attitude_kp_1_s2] * 2 + [gains.yaw_kp_1_s2]),
            kd_attitude=np.array([gains.attitude_kd_1_s] * 2 + [gains.yaw_kd_1_s]),
            min_force_z_n=gains.min_collective_fraction * total_n,
            max_force_n=gains.max_collective_fraction * total_n,
            tan_max_tilt=math.tan(math.radians(gains.max_tilt_deg)),
            max_rotor_n=vehicle.max_rotor_thrust_n,
            max_rate=gains.max_attitude_rate_rad_s,
            inverse_mixer=np.linalg.inv(mixer),
        )


def clamp_force(force_n: np.ndarray, c: ControlLawConstants) -> np.ndarray:
    """Clamp a desired force: vertical first, then horizontal by tilt and total thrust."""
    fz = min(max(force_n[2], c.min_force_z_n), c.max_force_n)
    fh = math.hypot(force_n[0], force_n[1])
    fh_max = min(fz * c.tan_max_tilt, math.sqrt(max(c.max_force_n**2 - fz**2, 0.0)))
    scale = fh_max / fh if fh > fh_max else 1.0
    return np.array([force_n[0] * scale, force_n[1] * scale, fz])


def _cross(a, b) -> tuple[float, float, float]:
    """Cross product of two 3-sequences as floats (np.cross costs ~10 us per call)."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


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


def body_z_axis(rpy) -> tuple[float, float, float]:
    """Third column of R = Rz(yaw) Ry(pitch) Rx(roll): the body z axis in the world frame."""
    sr, cr = math.sin(rpy[0]), math.cos(rpy[0])
    sp, cp = math.sin(rpy[1]), math.cos(rpy[1])
    sy, cy = math.sin(rpy[2]), math.cos(rpy[2])
    return (cy * sp * cr + sy * sr, sy * sp * cr - cy * sr, cp * cr)


def euler_rate_to_body_moment(rpy, rpy_dot, rpy_ddot, inertia: np.ndarray) -> np.ndarray:
    """Body moment that produces ``rpy_ddot`` in QuadrotorPlant's rotational dynamics.

    With ``w = E(rpy) rpy_dot`` (DRAKE-NOTES), ``M = I (E rpy_ddot + E_dot rpy_dot) + w x I w``.
    """
    sr, cr = math.sin(rpy[0]), math.cos(rpy[0])
    sp, cp = math.sin(rpy[1]), math.cos(rpy[1])
    rd, pd, yd = rpy_dot[0], rpy_dot[1], rpy_dot[2]
    rdd, pdd, ydd = rpy_ddot[0], rpy_ddot[1], rpy_ddot[2]
    w = np.array([rd - sp * yd, cr * pd + sr * cp * yd, -sr * pd + cr * cp * yd])
    w_dot = np.array([
        rdd - sp * ydd - cp * pd * yd,
        cr * pdd + sr * cp * ydd - sr * rd * pd + (cr * cp * rd - sr * sp * pd) * yd,
        -sr * pdd + cr * cp * ydd - cr * rd * pd - (sr * cp * rd + cr * sp * pd) * yd,
    ])
    return inertia @ w_dot + np.array(_cross(w, inertia @ w))


def pd_control_law(state: np.ndarray, reference: np.ndarray, c: ControlLawConstants) -> np.ndarray:
    """Rotor thrusts [N] (4) for a plant state (12) and a reference [p, v, a] (9).

    Raises:
        ValueError: ``state`` or ``reference`` has a non-finite element.
    """
    if not (np.isfinite(state).all() and np.isfinite(reference).all()):
        raise ValueError(
            f"controller input is not finite: state={np.asarray(state)!r}, "
            f"reference={np.asarray(reference)!r}; finite values are required"
        )
    a_cmd = (reference[6:9] + c.kp_position * (reference[0:3] - state[0:3])
             + c.kd_position * (reference[3:6] - state[6:9]))
    a_cmd[2] += c.gravity_m_s2
    force = clamp_force(c.mass_kg * a_cmd, c)
    rpy = state[3:6]
    rpy_des = desired_roll_pitch_yaw(force, rpy[2])
    rpy_des[2] = c.yaw_reference_rad
    error = rpy_des - rpy
    error = (error + math.pi) % (2.0 * math.pi) - math.pi
    rate_des = np.clip(c.kp_attitude / c.kd_attitude * error, -c.max_rate, c.max_rate)
    rpy_ddot = c.kd_attitude * (rate_des - state[9:12])
    moment = euler_rate_to_body_moment(rpy, state[9:12], rpy_ddot, c.inertia_kg_m2)
    z_b = body_z_axis(rpy)
    thrust = force[0] * z_b[0] + force[1] * z_b[1] + force[2] * z_b[2]
    thrust = min(max(thrust, 0.0), c.max_force_n)
    return mix(thrust, moment, c)


def mix(thrust_n: float, moment_n_m, c: ControlLawConstants) -> np.ndarray:
    """Rotor thrusts for a collective thrust and body moment, kept in ``[0, u_max]``.

    Priorities: roll/pitch moment, then collective, then yaw moment. The roll/pitch rotor
    differences are scaled down only if they alone span more than ``u_max``; the collective is
    shifted as little as needed to fit them ("air mode"); the yaw differences (which need
    large thrust differences since kM is small) get whatever room is left. The rotor
    Saturation then never distorts the roll/pitch moment.
    """
    rp = c.inverse_mixer[:, 1:3] @ np.asarray(moment_n_m[0:2])
    yaw = c.inverse_mixer[:, 3] * moment_n_m[2]
    span = float(rp.max() - rp.min())
    if span > c.max_rotor_n:
        rp *= c.max_rotor_n / span
    base = min(max(0.25 * thrust_n, -float(rp.min())), c.max_rotor_n - float(rp.max()))
    u = base + rp
    scale = 1.0
    for ui, yi in zip(u, yaw, strict=True):
        if ui + scale * yi > c.max_rotor_n:
            scale = (c.max_rotor_n - ui) / yi
        elif ui + scale * yi < 0.0:
            scale = -ui / yi
    return u + max(scale, 0.0) * yaw


class PdController(LeafSystem):
    """Drake wrapper of :func:`pd_control_law`.

    Input ports: ``"state"`` (12, QuadrotorPlant state), ``"reference"`` (9: p, v, a).
    Output port: ``"propeller_force"`` (4 rotor thrusts in newtons, before saturation).
    """

    def __init__(
        self, *, vehicle: VehicleConfig, gains: ControllerGains, yaw_reference_rad: float
    ) -> None:
        super().__init__()
        self._constants = ControlLawConstants.create(
            vehicle=vehicle, gains=gains, yaw_reference_rad=yaw_reference_rad
        )
        self._state_port = self.DeclareVectorInputPort("state", STATE_SIZE)
        self._reference_port = self.DeclareVectorInputPort("reference", REFERENCE_SIZE)
        self._output_port = self.DeclareVectorOutputPort(
            "propeller_force", NUM_ROTORS, self._calc_propeller_force
        )

    @property
    def constants(self) -> ControlLawConstants:
        """The precomputed constants of the law."""
        return self._constants

    def _calc_propeller_force(self, context, output) -> None:
        state = self._state_port.Eval(context)
        reference = self._reference_port.Eval(context)
        output.SetFromVector(pd_control_law(state, reference, self._constants))
