"""Gains and limits shared by the two tracking controllers (numpy only).

:class:`TrackingGains` holds what the cascaded PD (:class:`drake_ca.systems.controller.ControllerGains`)
and the flatness law (:class:`drake_ca.core.flatness_law.FlatnessGains`) both have: the position
loop (horizontal, and vertical when it is given apart), the attitude and yaw loops, and the
bounds on the commanded force. Each controller's gains derive from it and add their own limits.
Gains are written as natural frequency squared (``kp = wn^2``) and twice the damping ratio times
it (``kd = 2 zeta wn``).

**Gains for lagging rotors** (:meth:`TrackingGains.for_rotor_lag`). The defaults were tuned for
rotors that change thrust at once. With a first-order rotor lag of time constant tau (each
rotor's thrust obeys ``tau u' + u = u_cmd``) every loop whose actuator is a rotor thrust, the
roll/pitch loop, the yaw loop (the drag torques) and the altitude loop (the collective), is near
trim a double integrator behind that lag under PD feedback::

    e'' = u,   tau u' + u = -kp e - kd e'   =>   tau s^3 + s^2 + kd s + kp = 0.

Routh-Hurwitz for a cubic ``a3 s^3 + a2 s^2 + a1 s + a0`` with positive coefficients: stable iff
``a2 a1 > a3 a0``, here ``kd > tau kp``. So a loop is stable for every time constant below
``kd / kp``, and its **lag margin** ``m = kd / (tau kp)`` (:func:`lag_margin`) is the factor by
which the vehicle's tau may grow before the loop goes unstable. The attitude defaults
(900 1/s^2, 60 1/s) have ``kd / kp`` = 66.7 ms: the Crazyflie's 72 ms is outside it (m = 0.93), and
at 50 ms the margin is 1.33 with a least damping ratio of 0.06.

The rule: scale each lagged loop by ``c = min(1, kd / (LAG_MARGIN tau kp))`` (:func:`lag_scale`),
``kp -> c^2 kp`` and ``kd -> c kd``. That keeps the loop's damping ratio ``kd / (2 sqrt(kp))``,
divides its natural frequency by ``1 / c`` and multiplies its margin by ``1 / c``, so every
lagged loop has a margin of at least ``LAG_MARGIN`` = 3 (exactly 3 when it had to be slowed;
c = 1, the loop unchanged, when it already had 3). With ``c < 1`` and ``x = s tau`` the loop's
polynomial is ``x^3 + x^2 + (4 zeta^2 / 3) x + 4 zeta^2 / 9``, the same for every vehicle: for the
critically damped defaults (zeta = 1) its roots are ``-0.407`` and ``-0.296 +- 1.002 j`` (in
units of 1 / tau), a least damping ratio of 0.284, a phase margin of 26.6 deg. A margin of 2 would
leave 0.16 and 16.5 deg; 4 would give 0.39 and 33.8 deg but slow the loops by another 25 %.

**The position loop.** The horizontal position loop acts through the attitude (a tilt is a
lateral acceleration), so it must stay well below the attitude loop's bandwidth; the defaults
put it 6 times lower (5 against 30 rad/s). The horizontal position gains take the attitude
loop's ``c`` and keep that ratio. Near hover the lateral channel is then
``tau s^5 + s^4 + kd_a s^3 + kp_a s^2 + kp_a kd_p s + kp_a kp_p`` (attitude a, position p), which
with the scaled gains is stable up to 2.56 tau with a least damping ratio of 0.31
(``tests/core/test_lag_gains.py`` checks both). Without the position scaling the cascade is
unstable (the Crazyflie's attitude loop would sit at 9 rad/s against a 5 rad/s position loop).
The vertical position loop drives the collective directly, one lag and no attitude in between,
so it gets a ``c`` of its own from its own gains (the defaults' ``kd / kp`` = 0.4 s leaves it
unchanged for every preset, tau <= 72 ms; it is kept apart in ``vertical_kp_1_s2`` and
``vertical_kd_1_s``).

With tau = 0 :meth:`~TrackingGains.for_rotor_lag` returns the gains themselves, so the paper's
vehicle and every other instant-rotor vehicle flies the defaults bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from drake_ca.core.config import NUM_ROTORS, VehicleConfig
from drake_ca.core.errors import check_range

_POSITIVE_GAINS = ("position_kp_1_s2", "position_kd_1_s", "attitude_kp_1_s2", "attitude_kd_1_s",
                   "yaw_kp_1_s2", "yaw_kd_1_s")
LAG_MARGIN = 3.0
"""The lag margin every lagged loop keeps (module docstring): stable up to 3 x the vehicle's tau."""
MAX_TIME_CONSTANT_S = 1.0
"""Largest rotor time constant the gains are scaled for (``VehicleConfig``'s own bound)."""


def lag_margin(kp: float, kd: float, tau_s: float) -> float:
    """``kd / (tau kp)``: the factor by which tau may grow before ``tau s^3 + s^2 + kd s + kp``
    loses stability (inf for tau = 0)."""
    check_range("tau_s", tau_s, 0.0, MAX_TIME_CONSTANT_S)
    return math.inf if tau_s == 0.0 else kd / (tau_s * kp)


def lag_scale(kp: float, kd: float, tau_s: float, margin: float = LAG_MARGIN) -> float:
    """The frequency scale ``c`` in (0, 1] that gives the loop ``(c^2 kp, c kd)`` a lag margin of
    at least ``margin`` (1: the loop already has it)."""
    check_range("margin", margin, 1.0, math.inf, low_open=True, high_open=True)
    return min(1.0, lag_margin(kp, kd, tau_s) / margin)


def _scaled(kp: float, kd: float, c: float) -> tuple[float, float]:
    return (kp, kd) if c == 1.0 else (c * c * kp, c * kd)


@dataclass(frozen=True, kw_only=True)
class TrackingGains:
    """Gains and force bounds of a tracking controller (subclassed by each controller)."""

    position_kp_1_s2: float = 25.0
    """Position error to commanded acceleration (wn = 5 rad/s); horizontal, and vertical unless
    ``vertical_kp_1_s2`` is given."""
    position_kd_1_s: float = 10.0
    """Velocity error to commanded acceleration (critically damped); as ``position_kp_1_s2``."""
    attitude_kp_1_s2: float = 900.0
    """Roll/pitch error to angular acceleration (wn = 30 rad/s)."""
    attitude_kd_1_s: float = 60.0
    """Roll/pitch rate damping (critically damped)."""
    yaw_kp_1_s2: float = 100.0
    """Yaw error to angular acceleration (wn = 10 rad/s)."""
    yaw_kd_1_s: float = 20.0
    """Yaw rate damping (critically damped)."""
    max_collective_fraction: float = 1.0
    """Largest commanded force |f| as a fraction of 4 u_max (1: only the rotors limit it)."""
    min_collective_fraction: float = 0.02
    """Smallest commanded vertical force as a fraction of 4 u_max (keeps the attitude defined)."""
    vertical_kp_1_s2: float | None = None
    """Altitude error to commanded acceleration (None: ``position_kp_1_s2``)."""
    vertical_kd_1_s: float | None = None
    """Climb-rate error to commanded acceleration (None: ``position_kd_1_s``)."""

    def __post_init__(self) -> None:
        for name in _POSITIVE_GAINS:
            check_range(name, getattr(self, name), 0.0, math.inf, low_open=True)
        for name in ("vertical_kp_1_s2", "vertical_kd_1_s"):
            if getattr(self, name) is not None:
                check_range(name, getattr(self, name), 0.0, math.inf, low_open=True)
        check_range("max_collective_fraction", self.max_collective_fraction, 0.0, 1.0,
                    low_open=True)
        check_range("min_collective_fraction", self.min_collective_fraction, 0.0,
                    self.max_collective_fraction, high_open=True)

    @property
    def vertical_gains(self) -> tuple[float, float]:
        """``(kp, kd)`` of the altitude loop: the vertical gains, or the position gains."""
        kp = self.position_kp_1_s2 if self.vertical_kp_1_s2 is None else self.vertical_kp_1_s2
        kd = self.position_kd_1_s if self.vertical_kd_1_s is None else self.vertical_kd_1_s
        return kp, kd

    def force_bounds_n(self, vehicle: VehicleConfig) -> tuple[float, float]:
        """``(smallest vertical force, largest force)`` in N: the two fractions of 4 u_max."""
        total_n = NUM_ROTORS * vehicle.max_rotor_thrust_n
        return self.min_collective_fraction * total_n, self.max_collective_fraction * total_n

    def lag_margins(self, tau_s: float) -> dict[str, float]:
        """The lag margin ``kd / (tau kp)`` of the attitude, yaw and altitude loops at ``tau_s``."""
        return {"attitude": lag_margin(self.attitude_kp_1_s2, self.attitude_kd_1_s, tau_s),
                "yaw": lag_margin(self.yaw_kp_1_s2, self.yaw_kd_1_s, tau_s),
                "vertical": lag_margin(*self.vertical_gains, tau_s)}

    def for_rotor_lag(self, tau_s: float, *, margin: float = LAG_MARGIN) -> TrackingGains:
        """These gains for rotors that lag by ``tau_s`` (module docstring): each lagged loop
        scaled to a lag margin of at least ``margin``, the horizontal position loop with the
        attitude loop. ``self`` itself when tau = 0; otherwise a copy of the same class.
        """
        check_range("tau_s", tau_s, 0.0, MAX_TIME_CONSTANT_S)
        if tau_s == 0.0:
            return self
        c_att = lag_scale(self.attitude_kp_1_s2, self.attitude_kd_1_s, tau_s, margin)
        c_yaw = lag_scale(self.yaw_kp_1_s2, self.yaw_kd_1_s, tau_s, margin)
        kz, dz = self.vertical_gains
        kz, dz = _scaled(kz, dz, lag_scale(kz, dz, tau_s, margin))
        ka, da = _scaled(self.attitude_kp_1_s2, self.attitude_kd_1_s, c_att)
        ky, dy = _scaled(self.yaw_kp_1_s2, self.yaw_kd_1_s, c_yaw)
        kp, kd = _scaled(self.position_kp_1_s2, self.position_kd_1_s, c_att)
        return replace(self, position_kp_1_s2=kp, position_kd_1_s=kd, attitude_kp_1_s2=ka,
                       attitude_kd_1_s=da, yaw_kp_1_s2=ky, yaw_kd_1_s=dy,
                       vertical_kp_1_s2=kz, vertical_kd_1_s=dz)


__all__ = ["LAG_MARGIN", "TrackingGains", "lag_margin", "lag_scale"]
