"""Gains and limits shared by the two tracking controllers (numpy only).

:class:`TrackingGains` holds what the cascaded PD (:class:`drake_ca.systems.controller.ControllerGains`)
and the flatness law (:class:`drake_ca.core.flatness_law.FlatnessGains`) both have: the position
loop, the attitude and yaw loops, and the bounds on the commanded force. Each controller's gains
derive from it and add their own limits. Gains are written as natural frequency squared
(``kp = wn^2``) and twice the damping ratio times it (``kd = 2 zeta wn``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from drake_ca.core.config import NUM_ROTORS, VehicleConfig
from drake_ca.core.errors import check_range

_POSITIVE_GAINS = ("position_kp_1_s2", "position_kd_1_s", "attitude_kp_1_s2", "attitude_kd_1_s",
                   "yaw_kp_1_s2", "yaw_kd_1_s")


@dataclass(frozen=True, kw_only=True)
class TrackingGains:
    """Gains and force bounds of a tracking controller (subclassed by each controller)."""

    position_kp_1_s2: float = 25.0
    """Position error to commanded acceleration (wn = 5 rad/s)."""
    position_kd_1_s: float = 10.0
    """Velocity error to commanded acceleration (critically damped)."""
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

    def __post_init__(self) -> None:
        for name in _POSITIVE_GAINS:
            check_range(name, getattr(self, name), 0.0, math.inf, low_open=True)
        check_range("max_collective_fraction", self.max_collective_fraction, 0.0, 1.0,
                    low_open=True)
        check_range("min_collective_fraction", self.min_collective_fraction, 0.0,
                    self.max_collective_fraction, high_open=True)

    def force_bounds_n(self, vehicle: VehicleConfig) -> tuple[float, float]:
        """``(smallest vertical force, largest force)`` in N: the two fractions of 4 u_max."""
        total_n = NUM_ROTORS * vehicle.max_rotor_thrust_n
        return self.min_collective_fraction * total_n, self.max_collective_fraction * total_n


__all__ = ["TrackingGains"]
