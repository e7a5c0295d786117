"""Closed-loop tracking of one reference by one UAV (the flyability ground truth).

:func:`simulate_tracking` builds one UAV (:func:`drake_ca.systems.AddUavToBuilder`) without
geometry or plan input, starts it exactly on the reference in trim, and simulates it with
Drake's default integrator (error-controlled RK3) at the given accuracy.

Measurement: a Simulator *monitor* (one Python call after every integrator step, no logger,
no extra events) reads the plant state, the reference and the commanded rotor thrusts and
keeps running maxima. The integrator's step is capped at ``max_step_s`` (20 ms by default),
so the error is sampled at least at 50 Hz and more often whenever the dynamics force smaller
steps (during maneuvers). The monitor also stops the run early when it diverges: a non-finite
state, an error above ``divergence_bound_m``, or a tilt beyond 90 deg. Simulator exceptions
(e.g. a ValueError from the controller on a NaN state, or an integrator failure) are caught
and reported as divergence.

Saturation figures (both reported): ``peak_rotor_fraction`` is the largest commanded rotor
thrust (before the Saturation) over ``u_max``; above 1 means a rotor was asked for more than
it has. ``saturated_time_fraction`` is the fraction of simulated time during which any
commanded rotor thrust was at (within 1e-6 u_max of) or beyond 0 or ``u_max``
(sample-and-hold between steps). The controller's mixer keeps commands inside the limits,
so the peak fraction is at most 1 and "saturated" means a rotor pinned at a limit.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus
from pydrake.trajectories import PiecewisePolynomial

from drake_ca.core.config import VehicleConfig
from drake_ca.core.errors import check_range
from drake_ca.core.portable import dot
from drake_ca.systems.controller import ControllerGains
from drake_ca.systems.min_snap import min_snap_trajectory
from drake_ca.systems.trajectory import Plan, validate_trajectory
from drake_ca.systems.uav import (
    DEFAULT_ALTITUDE_M,
    DEFAULT_CONTROLLER,
    AddUavToBuilder,
    UavHandles,
    check_controller,
)

UNFLYABLE_THRESHOLD_M = 0.355
"""Tracking error above which a maneuver is unflyable: half the diameter (docs/model.md)."""
DEFAULT_SETTLE_S = 1.0
"""Default simulation time past the trajectory's end."""
DEFAULT_MAX_STEP_S = 0.02
"""Default cap on the integrator step (sets the slowest sampling of the error)."""
_AT_LIMIT_FRACTION = 1e-6
"""A rotor command within this fraction of u_max of 0 or u_max counts as at its limit."""
DEFAULT_DIVERGENCE_BOUND_M = 50.0
"""Tracking error treated as divergence (the run stops there)."""


@dataclass(frozen=True, kw_only=True)
class TrackingResult:
    """Outcome of one tracking simulation (see the module docstring for the definitions)."""

    max_error_m: float
    """Largest 3-D position error |p - p_ref| over the run (up to divergence, if any)."""
    max_horizontal_error_m: float
    """Largest x-y position error over the run."""
    diverged: bool
    reason: str
    """Why the run diverged ("" if it did not)."""
    peak_rotor_fraction: float
    saturated_time_fraction: float
    max_tilt_deg: float
    simulated_time_s: float
    wall_time_s: float
    num_samples: int

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.simulated_time_s / self.wall_time_s if self.wall_time_s > 0 else math.inf


def straight_trajectory(
    *, speed_m_s: float, duration_s: float, heading_rad: float = 0.0
) -> PiecewisePolynomial:
    """Straight level flight from the origin at ``speed_m_s`` (2 rows, x and y)."""
    check_range("duration_s", duration_s, 0.0, math.inf, low_open=True)
    direction = np.array([math.cos(heading_rad), math.sin(heading_rad)])
    ends = np.stack([np.zeros(2), speed_m_s * duration_s * direction], axis=1)
    return PiecewisePolynomial.FirstOrderHold([0.0, duration_s], ends)


def dc_test_maneuver(
    *, phi_deg: float, tau_s: float, speed_m_s: float, reaction_time_s: float = 0.1
) -> PiecewisePolynomial:
    """Min-snap direction change along +x, from the origin at t1 = 0 (2 rows, x and y).

    Waypoints at t1 = 0, t2 = reaction time, t3 = t2 + tau (lateral offset
    tau V tan(phi) to the left, x = V t3), t4 = t3 + tau and t5 = t4 + tau (back on the line on
    schedule), start and end velocity (V, 0). Uses :func:`drake_ca.systems.min_snap.min_snap_trajectory`.
    """

    check_range("tau_s", tau_s, 0.0, math.inf, low_open=True)
    t2 = reaction_time_s
    breaks = np.array([0.0, t2, t2 + tau_s, t2 + 2 * tau_s, t2 + 3 * tau_s])
    offset = tau_s * speed_m_s * math.tan(math.radians(phi_deg))
    waypoints = np.stack([speed_m_s * breaks, np.array([0.0, 0.0, offset, 0.0, 0.0])], axis=1)
    velocity = np.array([speed_m_s, 0.0])
    return min_snap_trajectory(breaks, waypoints, velocity, velocity)


def unflyable(result: TrackingResult, threshold_m: float = UNFLYABLE_THRESHOLD_M) -> bool:
    """True when the run diverged or its 3-D tracking error exceeded ``threshold_m``."""
    return bool(result.diverged or not result.max_error_m <= threshold_m)


class _TrackingMonitor:
    """Running maxima of tracking error, tilt and rotor commands, read after every step."""

    def __init__(self, handles: UavHandles, u_max_n: float, bound_m: float) -> None:
        self._h, self._u_max, self._bound = handles, u_max_n, bound_m
        self._lo, self._hi = _AT_LIMIT_FRACTION * u_max_n, (1.0 - _AT_LIMIT_FRACTION) * u_max_n
        self.max_error = self.max_horizontal = self.peak = self.max_tilt = 0.0
        self.saturated_time = 0.0
        self.samples = 0
        self.reason = ""
        self._t_prev = None
        self._saturated_prev = False

    def __call__(self, root_context) -> EventStatus:
        h = self._h
        x = h.plant.GetMyContextFromRoot(root_context).get_continuous_state_vector().CopyToVector()
        ref = h.reference_port.Eval(h.source.GetMyContextFromRoot(root_context))
        u = h.propeller_force_port.Eval(h.controller.GetMyContextFromRoot(root_context))
        t = root_context.get_time()
        if self._t_prev is not None and self._saturated_prev:
            self.saturated_time += t - self._t_prev
        self._t_prev = t
        self._saturated_prev = bool(np.any(u >= self._hi) or np.any(u <= self._lo))
        self.samples += 1
        err = x[0:3] - ref[0:3]
        e3, eh = math.sqrt(float(dot(err, err))), math.hypot(err[0], err[1])
        cos_tilt = math.cos(x[3]) * math.cos(x[4])
        if not (np.all(np.isfinite(x)) and math.isfinite(e3)):
            self.reason = "non-finite state"
        else:
            self.max_error, self.max_horizontal = max(self.max_error, e3), max(self.max_horizontal, eh)
            self.peak = max(self.peak, float(np.max(u)) / self._u_max)
            self.max_tilt = max(self.max_tilt, math.degrees(math.acos(min(1.0, max(-1.0, cos_tilt)))))
            if e3 > self._bound:
                self.reason = f"tracking error {e3:.3g} m above {self._bound:g} m"
            elif cos_tilt < 0.0:
                self.reason = "tilt beyond 90 deg"
        if self.reason:
            return EventStatus.ReachedTermination(h.plant, self.reason)
        return EventStatus.Succeeded()


def simulate_tracking(
    trajectory: PiecewisePolynomial,
    *,
    vehicle: VehicleConfig = VehicleConfig(),  # noqa: B008 (frozen, immutable)
    gains: ControllerGains = ControllerGains(),  # noqa: B008 (frozen, immutable)
    t_end_s: float | None = None,
    altitude_m: float = DEFAULT_ALTITUDE_M,
    accuracy: float = 1e-3,
    max_step_s: float = DEFAULT_MAX_STEP_S,
    divergence_bound_m: float = DEFAULT_DIVERGENCE_BOUND_M,
    controller: str = DEFAULT_CONTROLLER,
) -> TrackingResult:
    """Simulate one UAV tracking ``trajectory`` from exactly on it, in trim, at its start.

    Args:
        trajectory: Reference, 2 rows (x, y at ``altitude_m``) or 3 rows; extrapolated as
            straight flight past its end.
        vehicle: Vehicle parameters.
        gains: Gains of the ``pd`` controller.
        t_end_s: End of the simulation; default the trajectory's end + 1 s.
        altitude_m: z of a 2-row reference.
        accuracy: Integrator accuracy (default RK3, error controlled).
        max_step_s: Cap on the integrator step (the error is sampled after every step).
        divergence_bound_m: Tracking error treated as divergence (stops the run).
        controller: ``"pd"`` or ``"flatness"`` (:func:`drake_ca.systems.uav.AddUavToBuilder`).

    Returns:
        The :class:`TrackingResult`; a diverging run is reported, never raised.

    Raises:
        ValueError: A non-finite or badly shaped trajectory, or an argument out of range.
    """
    check_controller(controller)
    validate_trajectory(trajectory)
    t0 = trajectory.start_time()
    if t_end_s is None:
        t_end_s = trajectory.end_time() + DEFAULT_SETTLE_S
    check_range("t_end_s", t_end_s, t0, math.inf, low_open=True)
    check_range("accuracy", accuracy, 0.0, 1.0, low_open=True, high_open=True)
    check_range("max_step_s", max_step_s, 0.0, math.inf, low_open=True)
    check_range("divergence_bound_m", divergence_bound_m, 0.0, math.inf, low_open=True)
    builder = DiagramBuilder()
    handles = AddUavToBuilder(
        builder, name="uav", vehicle=vehicle, gains=gains,
        initial_plan=Plan(0, trajectory), altitude_m=altitude_m, plan_input=False,
        controller=controller,
    )
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    context.SetTime(t0)
    handles.SetStateOnReference(context)
    simulator.get_mutable_integrator().set_target_accuracy(accuracy)
    simulator.get_mutable_integrator().set_maximum_step_size(max_step_s)
    monitor = _TrackingMonitor(handles, vehicle.max_rotor_thrust_n, divergence_bound_m)
    simulator.set_monitor(monitor)
    start = time.perf_counter()
    try:
        simulator.AdvanceTo(t_end_s)
    except (RuntimeError, ValueError) as exc:
        monitor.reason = monitor.reason or f"simulation failed: {exc}"
    wall = time.perf_counter() - start
    t_reached = context.get_time()
    diverged = bool(monitor.reason)
    return TrackingResult(
        max_error_m=monitor.max_error,
        max_horizontal_error_m=monitor.max_horizontal,
        diverged=diverged,
        reason=monitor.reason,
        peak_rotor_fraction=monitor.peak,
        saturated_time_fraction=monitor.saturated_time / max(t_reached - t0, 1e-12),
        max_tilt_deg=monitor.max_tilt,
        simulated_time_s=t_reached - t0,
        wall_time_s=wall,
        num_samples=monitor.samples,
    )
