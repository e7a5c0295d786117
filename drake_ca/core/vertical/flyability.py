"""Rotor-thrust feasibility of vertical plans, exact and in closed form.

A vertical plan (:mod:`drake_ca.core.vertical.plan`) has no horizontal acceleration, jerk or snap:
its acceleration is ``a = (0, 0, a_z)`` with ``a_z(t) = role (m / b_peak) b''(t)``. The flat
inverse (:mod:`drake_ca.core.flat_inverse`) then keeps the vehicle level: ``f = m (a + g e_z)``
is vertical, so ``z_b = e_z``; the jerk and the snap are along ``z_b``, so the body rates and
angular accelerations vanish, the moment is zero, and every rotor carries a quarter of the
collective thrust,

    u_i(t) = m (g + a_z(t)) / 4,    i = 1..4.

The plan is feasible when every u_i stays in ``[margin u_max, (1 - margin) u_max]``, i.e.
``-g <= a_z <= (4 u_max / m - 1) g`` with no margin: descending is bounded by free fall
(rotors at 0), climbing by 7 g for the paper's vehicle (rotors at 2 m g). The extremes of
``b''`` are exact (roots of ``b'''``, :func:`drake_ca.core.vertical.plan.vertical_shapes`), so the
predicate is exact, not sampled; ``tests/core/test_vertical.py`` checks it against the flat
inverse of the 3-D plan. The ``step`` profile's extremes are closed-form
(:func:`drake_ca.core.vertical.step.step_acceleration_range`; ``tests/core/test_vertical_step.py``).

Rotor lag (``vehicle.motor_time_constant_s`` = tau > 0; docs/simulation.md, "Rotor lag"). The
predicate is on the *commanded* thrusts, and what it assumes is stated here:

* the flown thrusts stay in the limits whenever the commands do: each rotor's thrust is the
  first-order lag of its saturated command, a weighted average of past commands in
  ``[0, u_max]`` (``tests/systems/test_rotor_lag.py`` flies it);
* the rotors deliver a thrust step when the plan needs it only if it is commanded early: the
  UAV feeds its controller the plan's acceleration tau ahead
  (:class:`~drake_ca.systems.trajectory.PlanTrajectorySource`, ``feedforward_preview_s`` for
  the flatness controller, ``preview_s`` for pd), so the command is
  the plan's thrust profile shifted by tau, with the same extremes, and the push of t2 is
  commanded at t2 - tau. That is after the decision at t1 = t2 - t_r only when
  ``tau <= reaction_time_s`` (:attr:`VerticalFlyability.lag_led`); with a longer lag no vertical
  plan is flyable (the push could not be delivered on time), for every magnitude.

The lag still costs the plan a little: a step commanded tau early reaches 1 - exp(-1) = 63 %
of its size at t2 and the flown offset runs ahead of the plan's by ``a tau^2 / 2``; the
controller's feedback takes it up (the measured tracking errors are in docs/simulation.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from drake_ca.core.config import VerticalEncounterConfig, as_vertical_config
from drake_ca.core.errors import check_range
from drake_ca.core.policy import VC
from drake_ca.core.vertical.plan import vertical_shapes
from drake_ca.core.vertical.step import step_acceleration_range


@dataclass(frozen=True)
class VerticalFlyability:
    """Exact rotor-thrust feasibility of vertical plans (the flyability interface of
    :mod:`drake_ca.core.policy`, ``strategy`` = VC).

    Args:
        config: Vehicle, reaction time and vertical timing (must be the planner's).
        margin_fraction: Fraction of ``u_max`` kept free at both thrust limits.
        lateral: Predicate for the other strategies' rows (e.g.
            :func:`drake_ca.core.lateral.flyability.committed_veto`); None: such rows are an error.
    """

    config: VerticalEncounterConfig = field(default_factory=VerticalEncounterConfig)
    margin_fraction: float = 0.0
    lateral: object = None
    covers_vertical: ClassVar[bool] = True
    """Read by :func:`drake_ca.core.detection.evaluate_at_range` for the ``vc`` family."""

    def __post_init__(self) -> None:
        check_range("margin_fraction", self.margin_fraction, 0.0, 0.5, high_open=True)
        object.__setattr__(self, "config", as_vertical_config(self.config))

    @property
    def lag_led(self) -> bool:
        """The rotor lag can be led by the preview before the push: ``motor_time_constant_s <=
        reaction_time_s`` (always for instant rotors; module docstring)."""
        return self.config.vehicle.motor_time_constant_s <= self.config.reaction_time_s

    def vertical_acceleration_range(self, magnitude, tau_s, role):
        """``(min, max)`` over the plan of a_z (m/s^2), per plan."""
        mag, tau, role = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (magnitude, tau_s, role)))
        if self.config.vertical_profile == "step":
            return step_acceleration_range(mag, tau, role, self.config)
        shape = vertical_shapes(self.config.reaction_time_s / tau, self.config)
        scale = role * mag / (shape.peak * tau**2)
        lo, hi = scale * shape.curvature_min, scale * shape.curvature_max
        return np.minimum(lo, hi), np.maximum(lo, hi)

    def thrust_fractions(self, magnitude, tau_s, role):
        """``(min, max)`` over the plan of each rotor's thrust divided by ``u_max``."""
        veh = self.config.vehicle
        a_lo, a_hi = self.vertical_acceleration_range(magnitude, tau_s, role)
        per = veh.mass_kg / 4.0 / veh.max_rotor_thrust_n
        g = veh.gravity_m_s2
        return per * (g + a_lo), per * (g + a_hi)

    def excess(self, magnitude, tau_s, role) -> np.ndarray:
        """Thrust excess ``max(max u / u_max - 1, -min u / u_max)`` (<= 0: within limits)."""
        lo, hi = self.thrust_fractions(magnitude, tau_s, role)
        return np.maximum(hi - 1.0, -lo)

    def __call__(self, strategy, v1_m_s, magnitude, tau_s, role, **kwargs) -> np.ndarray:
        """True where the plan's rotor thrusts stay inside the limits with the margin (and the
        rotor lag is led, :attr:`lag_led`)."""
        strategy, v1, mag, tau, role = np.broadcast_arrays(*(np.asarray(x) for x in
                                                              (strategy, v1_m_s, magnitude, tau_s, role)))
        vert = strategy == VC
        out = np.zeros(strategy.shape, dtype=bool)
        if np.any(vert) and self.lag_led:
            out[vert] = self.excess(mag[vert].astype(float), tau[vert].astype(float),
                                    role[vert].astype(float)) <= -self.margin_fraction
        if not np.all(vert):
            if self.lateral is None:
                raise ValueError("strategy: VerticalFlyability answers only the vertical strategy (vc) "
                                 "unless a lateral predicate is given")
            rest = ~vert
            extra = {k: np.broadcast_to(v, strategy.shape)[rest] for k, v in kwargs.items() if v is not None}
            out[rest] = np.asarray(self.lateral(strategy[rest], v1[rest], mag[rest], tau[rest], role[rest],
                                                **extra), dtype=bool)
        return out


__all__ = ["VerticalFlyability"]
