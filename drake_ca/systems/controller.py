"""Cascaded PD controller: position PD with feed-forward -> attitude -> attitude PD -> mixer.

The control law, :func:`control_law_floats` (on Python floats; :func:`pd_control_law` for numpy
input), is tested without Drake; :class:`PdController` is the thin Drake ``LeafSystem`` around
it (continuous, direct feedthrough output, no state). :class:`MemoizedController` is the base
of both tracking controllers (this one and
:class:`drake_ca.systems.flatness_controller.FlatnessController`).

Law, for the plant state ``x = [p, rpy, p_dot, rpy_dot]`` and reference ``[p_r, v_r, a_r]``:

1. ``a_cmd = a_r + kp (p_r - p) + kd (v_r - p_dot)`` (z with the vertical gains); desired force ``f = m (a_cmd + g e_z)``.
2. Clamp ``f``: vertical part in ``[min_collective, max_collective] x 4 u_max``; horizontal part
   limited to the tilt ``max_tilt_deg`` and to ``|f| <= max_collective x 4 u_max`` (altitude
   keeps priority over lateral acceleration; some thrust is left for the moments).
3. Desired attitude: roll and pitch that put body z along ``f`` at the *current* yaw (so a
   yaw error never misdirects the thrust), and the constant ``yaw_ref`` for yaw. Collective
   thrust ``T = f . z_body`` (current body z axis).
4. Attitude PD on the Euler angles, ``rpy_ddot = K_p e - K_d rpy_dot``, written as
   ``K_d (clip(K_p / K_d e, +-max_rate) - rpy_dot)`` (the same law below the rate limit),
   turned into body moments exactly: ``w = E(rpy) rpy_dot``,
   ``w_dot = E rpy_ddot + E_dot rpy_dot``, ``M = I w_dot + w x I w`` (the inverse of
   QuadrotorPlant's rotational dynamics; :mod:`drake_ca.core.rotations`).
5. Mixer: the 4 rotor thrusts for ``T`` and ``M``, kept in ``[0, u_max]``, roll/pitch moment
   first (:meth:`drake_ca.core.airframe.RotorMixer.allocate`, shared with the flatness law).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import partial

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import AbstractParameterIndex, LeafSystem

from drake_ca.core.airframe import RotorMixer
from drake_ca.core.config import NUM_ROTORS, VehicleConfig
from drake_ca.core.errors import check_range
from drake_ca.core.gains import TrackingGains
from drake_ca.systems.plant import STATE_SIZE

REFERENCE_SIZE = 9
"""Reference vector: position, velocity, acceleration in the world frame (3 each)."""


@dataclass(frozen=True, kw_only=True)
class ControllerGains(TrackingGains):
    """Gains and limits of the cascaded PD controller: the shared ones, a rate and a tilt limit.

    The attitude gains act on Euler-angle errors; by default 10 % of 4 u_max is kept for the
    moments (``max_collective_fraction = 0.9``).
    """

    max_collective_fraction: float = 0.9
    """Largest commanded collective thrust as a fraction of 4 u_max (rest left for moments)."""
    max_attitude_rate_rad_s: float = 10.0
    """Largest commanded Euler-angle rate (limits overshoot when the rotors saturate)."""
    max_tilt_deg: float = 75.0
    """Largest commanded tilt of the thrust vector from vertical."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_range("max_attitude_rate_rad_s", self.max_attitude_rate_rad_s, 0.0, math.inf,
                    low_open=True)
        check_range("max_tilt_deg", self.max_tilt_deg, 0.0, 89.0, low_open=True)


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
    max_rate: float
    mixer: RotorMixer
    kp_vertical: float | None = None
    """Altitude loop gains (None: ``kp_position``, ``kd_position``)."""
    kd_vertical: float | None = None
    kp_attitude_t: tuple = field(init=False, repr=False)
    kd_attitude_t: tuple = field(init=False, repr=False)
    attitude_ratio_t: tuple = field(init=False, repr=False)
    inertia_is_diagonal: bool = field(init=False, repr=False)
    inertia_diagonal_t: tuple = field(init=False, repr=False)
    inertia_rows_t: tuple = field(init=False, repr=False)
    fast_t: tuple = field(init=False, repr=False)

    def __post_init__(self) -> None:
        # Python-float copies for the hot path (control_law_floats).
        kp, kd = np.asarray(self.kp_attitude, float), np.asarray(self.kd_attitude, float)
        inertia = np.asarray(self.inertia_kg_m2, dtype=float)
        put = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        put("kp_attitude_t", tuple(kp.tolist()))
        put("kd_attitude_t", tuple(kd.tolist()))
        put("attitude_ratio_t", tuple((kp / kd).tolist()))
        put("inertia_is_diagonal", bool(np.all(inertia == np.diag(np.diag(inertia)))))
        put("inertia_diagonal_t", tuple(np.diag(inertia).tolist()))
        put("inertia_rows_t", tuple(tuple(row) for row in inertia.tolist()))
        put("fast_t", (
            self.kp_position, self.kd_position, self.mass_kg, self.gravity_m_s2,
            self.min_force_z_n, self.max_force_n, self.max_force_n**2, self.tan_max_tilt,
            self.yaw_reference_rad, *self.attitude_ratio_t, *self.kd_attitude_t,
            self.max_rate, self.inertia_is_diagonal, *self.inertia_diagonal_t,
            self.kp_position if self.kp_vertical is None else self.kp_vertical,
            self.kd_position if self.kd_vertical is None else self.kd_vertical))

    @classmethod
    def create(
        cls, *, vehicle: VehicleConfig, gains: ControllerGains, yaw_reference_rad: float
    ) -> ControlLawConstants:
        """Precompute the law's constants from the vehicle, gains and yaw reference."""
        check_range("yaw_reference_rad", yaw_reference_rad, -4.0 * math.pi, 4.0 * math.pi)
        min_force_z_n, max_force_n = gains.force_bounds_n(vehicle)
        kp_vertical, kd_vertical = gains.vertical_gains
        return cls(
            mass_kg=vehicle.mass_kg,
            gravity_m_s2=vehicle.gravity_m_s2,
            inertia_kg_m2=np.asarray(vehicle.inertia_kg_m2, dtype=float),
            yaw_reference_rad=float(yaw_reference_rad),
            kp_position=gains.position_kp_1_s2,
            kd_position=gains.position_kd_1_s,
            kp_attitude=np.array([gains.attitude_kp_1_s2] * 2 + [gains.yaw_kp_1_s2]),
            kd_attitude=np.array([gains.attitude_kd_1_s] * 2 + [gains.yaw_kd_1_s]),
            min_force_z_n=min_force_z_n,
            max_force_n=max_force_n,
            tan_max_tilt=math.tan(math.radians(gains.max_tilt_deg)),
            max_rate=gains.max_attitude_rate_rad_s,
            mixer=RotorMixer.from_vehicle(vehicle),
            kp_vertical=kp_vertical,
            kd_vertical=kd_vertical,
        )


def pd_control_law(state: np.ndarray, reference: np.ndarray, c: ControlLawConstants) -> np.ndarray:
    """Rotor thrusts [N] (4) for a plant state (12) and a reference [p, v, a] (9).

    The arithmetic runs on Python floats (:func:`control_law_floats`); numpy calls on
    3-vectors cost about 1 us each and dominated the simulation time.

    Raises:
        ValueError: ``state`` or ``reference`` has a non-finite element.
    """
    s = np.asarray(state, dtype=float).tolist()
    r = np.asarray(reference, dtype=float).tolist()
    return np.array(control_law_floats(s, r, c))


def _raise_not_finite(state, reference) -> None:
    raise ValueError(
        f"controller input is not finite: state={np.asarray(state)!r}, "
        f"reference={np.asarray(reference)!r}; finite values are required"
    )


def control_law_floats(s: list, r: list, c: ControlLawConstants) -> tuple:
    """:func:`pd_control_law` on lists of floats (12 and 9); returns 4 floats.

    Steps 1-5 of the module docstring, written out in scalars: it runs for every UAV at every
    integrator stage (numpy calls on 3-vectors cost about 1 us each).
    ``max(a, b)`` is spelled ``b if b > a else a`` (the same value, also for signed zeros).
    """
    if not math.isfinite(sum(s) + sum(r)):
        if not (all(map(math.isfinite, s)) and all(map(math.isfinite, r))):
            _raise_not_finite(s, r)
    (kp, kd, m, g, fz_lo, f_hi, f_hi2, tan_tilt, yaw_ref, q0, q1, q2, kd0, kd1, kd2, rmax,
     diagonal, ia, ib, ic, kpz, kdz) = c.fast_t
    s0, s1, s2, roll, pitch, yaw, s6, s7, s8, rd, pd, yd = s
    # 1. commanded acceleration and desired force
    fx = m * ((r[6] + kp * (r[0] - s0)) + kd * (r[3] - s6))
    fy = m * ((r[7] + kp * (r[1] - s1)) + kd * (r[4] - s7))
    fz = m * (((r[8] + kpz * (r[2] - s2)) + kdz * (r[5] - s8)) + g)
    # 2. clamp (vertical first, then horizontal by tilt and total thrust)
    fz = fz_lo if fz_lo > fz else fz
    fz = f_hi if f_hi < fz else fz
    fh = math.hypot(fx, fy)
    rest = f_hi2 - fz**2
    rest = math.sqrt(0.0 if 0.0 > rest else rest)
    fh_max = fz * tan_tilt
    fh_max = rest if rest < fh_max else fh_max
    if fh > fh_max:
        k = fh_max / fh
        fx, fy = fx * k, fy * k
    # 3. desired attitude at the current yaw
    cy, sy = math.cos(yaw), math.sin(yaw)
    bx = cy * fx + sy * fy
    by = -sy * fx + cy * fy
    pi, two_pi = math.pi, 2.0 * math.pi
    # 4. rate-limited attitude PD, exact conversion to body moments
    e = ((math.atan2(-by, math.hypot(bx, fz)) - roll) + pi) % two_pi - pi
    e = q0 * e
    e = -rmax if -rmax > e else e
    rdd = kd0 * ((rmax if rmax < e else e) - rd)
    e = ((math.atan2(bx, fz) - pitch) + pi) % two_pi - pi
    e = q1 * e
    e = -rmax if -rmax > e else e
    pdd = kd1 * ((rmax if rmax < e else e) - pd)
    e = ((yaw_ref - yaw) + pi) % two_pi - pi
    e = q2 * e
    e = -rmax if -rmax > e else e
    ydd = kd2 * ((rmax if rmax < e else e) - yd)
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    w0, w1, w2 = rd - sp * yd, cr * pd + sr * cp * yd, -sr * pd + cr * cp * yd
    d0 = rdd - sp * ydd - cp * pd * yd
    d1 = cr * pdd + sr * cp * ydd - sr * rd * pd + (cr * cp * rd - sr * sp * pd) * yd
    d2 = -sr * pdd + cr * cp * ydd - cr * rd * pd - (sr * cp * rd + cr * sp * pd) * yd
    if diagonal:
        iw0, iw1, iw2 = ia * w0, ib * w1, ic * w2
        mx0, mx1, mx2 = ia * d0, ib * d1, ic * d2
    else:
        (i00, i01, i02), (i10, i11, i12), (i20, i21, i22) = c.inertia_rows_t
        iw0, iw1, iw2 = (i00 * w0 + i01 * w1 + i02 * w2, i10 * w0 + i11 * w1 + i12 * w2,
                         i20 * w0 + i21 * w1 + i22 * w2)
        mx0, mx1, mx2 = (i00 * d0 + i01 * d1 + i02 * d2, i10 * d0 + i11 * d1 + i12 * d2,
                         i20 * d0 + i21 * d1 + i22 * d2)
    mx0 += w1 * iw2 - w2 * iw1
    mx1 += w2 * iw0 - w0 * iw2
    mx2 += w0 * iw1 - w1 * iw0
    # collective thrust along the current body z axis
    thrust = fx * (cy * sp * cr + sy * sr) + fy * (sy * sp * cr - cy * sr) + fz * (cp * cr)
    thrust = 0.0 if 0.0 > thrust else thrust
    thrust = f_hi if f_hi < thrust else thrust
    return c.mixer.allocate(thrust, mx0, mx1, mx2)


class MemoizedController(LeafSystem):
    """The ports and the call memo shared by the tracking controllers.

    Input ports: ``"state"`` (12, QuadrotorPlant state), ``"reference"`` (``reference_size``)
    and, with ``feedforward_size``, ``"feedforward"`` (the lead of a lagged UAV, :meth:`_led_law`).
    ``planned=True`` replaces the reference (and feedforward) inputs with one abstract ``"plan"``
    input, a :class:`~drake_ca.systems.trajectory.PlanTrajectorySource`'s ``"current_plan"``: the
    controller reads the same floats from it at the context's time, without the round trip
    through the vector ports (a UAV diagram's wiring; the vector ports stay the source's outputs).
    Output port: ``"propeller_force"`` (4 rotor thrusts in newtons, before saturation),
    continuous with direct feedthrough; a subclass supplies the law as :meth:`_law` on lists of
    floats.

    The law's constants (:meth:`constants_of`) are an abstract parameter of the context, made by
    ``make_constants(yaw_reference_rad)``: :meth:`SetYawReference` turns the nose of one context's
    UAV (a world-frame diagram flown again at another heading), and a context at its defaults flies
    the ``yaw_reference_rad`` the controller was built with.
    """

    def __init__(self, *, reference_size: int, make_constants, yaw_reference_rad: float,
                 feedforward_size: int = 0, planned: bool = False) -> None:
        super().__init__()
        self._make_constants = make_constants
        self._constants = make_constants(yaw_reference_rad=float(yaw_reference_rad))
        self._constants_index = self.DeclareAbstractParameter(AbstractValue.Make(self._constants))
        self._state_port = self.DeclareVectorInputPort("state", STATE_SIZE)
        self._reference_port = self._feedforward_port = self._plan_port = None
        self._reference_size, self._led = reference_size, bool(feedforward_size)
        if planned:
            self._plan_port = self.DeclareAbstractInputPort("plan", AbstractValue.Make(object()))
            inputs, calc = [self._state_port, self._plan_port], self._calc_planned_force
        else:
            self._reference_port = self.DeclareVectorInputPort("reference", reference_size)
            inputs = [self._state_port, self._reference_port]
            if feedforward_size:
                self._feedforward_port = self.DeclareVectorInputPort("feedforward", feedforward_size)
                inputs.append(self._feedforward_port)
            calc = self._calc_led_force if feedforward_size else self._calc_propeller_force
        # Exact prerequisites: the inputs only (not time), and the time for the planned reference.
        tickets = ({self.input_port_ticket(p.get_index()) for p in inputs} | ({self.time_ticket()} if planned else set())
                   | {self.abstract_parameter_ticket(AbstractParameterIndex(self._constants_index))})
        self._output_port = self.DeclareVectorOutputPort("propeller_force", NUM_ROTORS, calc,
                                                         prerequisites_of_calc=tickets)
        self._last_state = self._last_reference = self._last_feedforward = self._last_constants = None
        self._last_u = None

    @property
    def constants(self):
        """The law's constants at the yaw reference the controller was built with (a default context's)."""
        return self._constants

    def constants_of(self, context):
        """The law's constants in ``context`` (this system's own context)."""
        return context.get_abstract_parameter(self._constants_index).get_value()

    def SetYawReference(self, context, yaw_reference_rad: float) -> None:
        """Fly ``context`` (this system's own) with the nose at ``yaw_reference_rad`` (rad)."""
        context.get_mutable_abstract_parameter(self._constants_index).set_value(
            self._make_constants(yaw_reference_rad=float(yaw_reference_rad)))

    def _law(self, state: list, reference: list, constants) -> tuple:
        raise NotImplementedError

    def _led_law(self, state: list, reference: list, feedforward: list, constants) -> tuple:
        raise NotImplementedError

    def _calc_led_force(self, context, output) -> None:
        # As _calc_propeller_force, with the optional "feedforward" input in the memo.
        state = self._state_port.Eval(context).tolist()
        reference = self._reference_port.Eval(context).tolist() + self._feedforward_port.Eval(context).tolist()
        constants = context.get_abstract_parameter(self._constants_index).get_value()
        if state != self._last_state or reference != self._last_reference or constants is not self._last_constants:
            n = self._reference_size
            self._last_u = self._led_law(state, reference[:n], reference[n:], constants)
            self._last_state, self._last_reference, self._last_constants = state, reference, constants
        output.SetFromVector(self._last_u)

    def _calc_propeller_force(self, context, output) -> None:
        # Memo of the last call: a Simulator monitor evaluating this port after a step asks
        # for exactly the inputs of the next step's first stage (same output, computed once).
        # The law's 4-tuple goes to the port as it is (pybind takes a short tuple faster than
        # an array made of it).
        state = self._state_port.Eval(context).tolist()
        reference = self._reference_port.Eval(context).tolist()
        constants = context.get_abstract_parameter(self._constants_index).get_value()
        if state != self._last_state or reference != self._last_reference or constants is not self._last_constants:
            self._last_u = self._law(state, reference, constants)
            self._last_state, self._last_reference, self._last_constants = state, reference, constants
        output.SetFromVector(self._last_u)

    def _calc_planned_force(self, context, output) -> None:
        # As the two above, the reference (and feedforward) from the plan input at this time
        # (EvalAbstract: 0.3 us below the abstract port's Eval).
        state = self._state_port.Eval(context).tolist()
        plan, t = self._plan_port.EvalAbstract(context).get_value(), context.get_time()
        reference, feedforward = plan.reference(t), plan.feedforward(t) if self._led else None
        constants = context.get_abstract_parameter(self._constants_index).get_value()
        if (state != self._last_state or reference != self._last_reference or feedforward != self._last_feedforward
                or constants is not self._last_constants):
            self._last_u = (self._led_law(state, reference, feedforward, constants) if self._led
                            else self._law(state, reference, constants))
            self._last_state, self._last_reference, self._last_feedforward = state, reference, feedforward
            self._last_constants = constants
        output.SetFromVector(self._last_u)


class PdController(MemoizedController):
    """Drake wrapper of :func:`pd_control_law` (reference: 9, p, v, a)."""

    def __init__(
        self, *, vehicle: VehicleConfig, gains: ControllerGains, yaw_reference_rad: float, planned: bool = False
    ) -> None:
        super().__init__(reference_size=REFERENCE_SIZE, planned=planned, yaw_reference_rad=yaw_reference_rad,
                         make_constants=partial(ControlLawConstants.create, vehicle=vehicle, gains=gains))

    def _law(self, state: list, reference: list, constants: ControlLawConstants) -> tuple:
        return control_law_floats(state, reference, constants)
