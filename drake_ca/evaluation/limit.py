"""The vehicle's physical limit: the smallest detection range some control of both UAVs survives.

For an approach angle theta the two UAVs start as in :func:`drake_ca.core.encounter.standard_encounter`
(straight trimmed flight at cruise speed on a collision course, X airframe nose along the track).
A UAV detects the other at range ``r``, flies straight for the reaction time, and then *any*
rotor command in ``[0, 2 m g]`` per rotor is allowed. The limit is the smallest ``r`` for which
some command of both Drake ``QuadrotorPlant``\\ s keeps their 3-D separation at or above
``required_separation_m`` (d_col + separation margin) for all time. ``docs/limit.md`` documents the
formulation, the symmetry argument, the solver settings and the measured table.

Formulation (one nonlinear program per start, :mod:`drake_ca.evaluation.limit_program`):
two ``DirectCollocation`` transcriptions of the plant in one ``MathematicalProgram`` that
**minimises r** (the maneuver-start positions are linear in ``r``), with the 3-D separation at
knots and interval midpoints, rotors in ``[0, 2 m g]``, a pitch representation bound, and a
level, non-rotating, non-climbing end whose separation does not decrease. SNOPT runs once per
start family (:mod:`drake_ca.evaluation.limit_starts`: ``perpendicular``, ``braking``,
``vertical``, ``vertical+lateral``); a start that stops at its iteration limit is kept only if
its rotor commands, flown open loop on both Drake plants
(:mod:`drake_ca.evaluation.limit_flight`), keep the separation. The smallest ``r`` wins.

Verified ceiling: :func:`drake_ca.evaluation.limit_vertical.vertical_split_range` (both level,
A climbing at 7 g, B falling at 1 g; 10.22 m head-on) is flown in Drake at
``required_separation_m + FALLBACK_MARGIN_M``; when no start beats it, that flight is reported
(``plan = "vertical_split"``), so the reported limit never exceeds it.

``max_tilt_deg`` (in (0, 90)) turns the absolute limit into a practical one: the tilt of both
UAVs stays within the bound at every knot. ``LimitResult.max_tilt_deg`` reports the largest
tilt over the knots either way.

``drake-ca limit --angle DEG [--angles SPEC] [--max-tilt-deg DEG] [--json]``
(:mod:`drake_ca.cli.limit`) calls :func:`physical_limits` and prints ``LimitResult.as_dict()``.
An angle outside (0, 180] raises ``ValueError`` naming ``angle_deg``, a tilt bound outside
(0, 90) one naming ``max_tilt_deg`` (the CLI's one-line error, exit status 2).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np

from drake_ca.core.config import EncounterConfig
from drake_ca.core.encounter import check_angle
from drake_ca.core.errors import check_range
from drake_ca.evaluation.limit_flight import min_separation, simulate_open_loop, tilt_deg
from drake_ca.evaluation.limit_program import MAJOR_ITERATIONS, Start, solve_once
from drake_ca.evaluation.limit_starts import ALTITUDE_M, START_FAMILIES
from drake_ca.evaluation.limit_vertical import fly_vertical_split, vertical_split_range

__all__ = ["ALTITUDE_M", "FALLBACK_MARGIN_M", "LimitResult", "MAJOR_ITERATIONS", "START_FAMILIES",
           "kinematic_bound", "physical_limit", "physical_limits", "simulate_open_loop",
           "vertical_split_range"]

FALLBACK_MARGIN_M = 1e-3
"""Separation margin of the vertical-split fallback: it is flown at the range the closed form
needs for ``required_separation_m + 1 mm`` (Drake flies it to within 1e-10 m of the closed form)."""


@dataclass(frozen=True)
class LimitResult:
    """The physical limit at one approach angle.

    Attributes:
        angle_deg: Approach angle theta (180 = head-on).
        r_limit_m: Smallest detection range found at which both UAVs avoid collision (a verified,
            achievable range: an upper bound on the true limit, locally optimal).
        kinematic_bound_m: Closed-form bound with unlimited rotation (each UAV accelerates at
            ``sqrt(T/W^2 - 1) g`` perpendicular to the relative velocity, altitude held), with the
            required separation (d_col + margin).
        kinematic_bound_dcol_m: The same bound with d_col and no margin (7.8 m head-on).
        required_separation_m: d_col + separation margin.
        min_separation_verified_m: Minimum 3-D separation of both plants simulated open loop in
            Drake on the optimised rotor inputs.
        min_separation_collocation_m: Minimum separation of the collocation trajectory, densely
            sampled (200 points per interval).
        simulation_deviation_m: Largest position gap between the open-loop simulation and the
            collocation trajectory.
        time_to_closest_s: From maneuver start to the closest approach.
        horizon_s: Length of the optimised maneuver (ending in level, non-rotating flight).
        solve_time_s: Wall time of all solves for this angle.
        solver: Solver name.
        start_family: Initial-guess family (one of :data:`START_FAMILIES`) of the best solution
            (``"vertical"`` for the vertical-split fallback).
        max_tilt_deg: Largest tilt (angle between body z and world z) of either UAV over the
            solution's knots, degrees.
        pitch_bound_active: Whether the representation bound on pitch was reached.
        num_knots: Collocation knots.
        tilt_bound_deg: The tilt bound of the program (``max_tilt_deg`` argument), or None for
            the absolute limit.
        max_tilt_flown_deg: Largest tilt of either UAV in the open-loop Drake flight (between
            knots too; NaN without verification).
        plan: ``"collocation"`` (a SNOPT solution) or ``"vertical_split"`` (the closed-form
            fallback, :mod:`drake_ca.evaluation.limit_vertical`, when no verified solution beat it;
            then ``min_separation_collocation_m`` is the closed form's minimum and
            ``simulation_deviation_m`` the flight's gap from the closed form).
        vertical_split_range_m: :func:`vertical_split_range` at this angle (required
            separation, no margin): a verified ceiling of ``r_limit_m`` up to
            :data:`FALLBACK_MARGIN_M`.
    """

    angle_deg: float
    r_limit_m: float
    kinematic_bound_m: float
    kinematic_bound_dcol_m: float
    required_separation_m: float
    min_separation_verified_m: float
    min_separation_collocation_m: float
    simulation_deviation_m: float
    time_to_closest_s: float
    horizon_s: float
    solve_time_s: float
    solver: str
    start_family: str
    max_tilt_deg: float
    pitch_bound_active: bool
    num_knots: int
    tilt_bound_deg: float | None = None
    max_tilt_flown_deg: float = math.nan
    plan: str = "collocation"
    vertical_split_range_m: float = math.nan

    def as_dict(self) -> dict:
        """Plain-JSON dictionary of the fields."""
        return asdict(self)


def kinematic_bound(angle_deg, *, config: EncounterConfig | None = None, separation_m=None):
    """Closed-form detection range with unlimited rotation (numpy-broadcast over angles).

    Each UAV accelerates at ``a = g sqrt((T/W)^2 - 1)`` horizontally (full thrust, altitude
    held), both pushing apart perpendicular to the relative velocity ``w = 2 V sin(theta/2)``,
    from the end of the reaction time. The lateral offset ``s`` is reached after
    ``t = sqrt(s / a)`` (relative acceleration ``2 a``), so ``r = w (t_react + t)``; and the range
    can never be below ``s + w t_react`` (at the maneuver start the UAVs must still be ``s``
    apart). Returns ``max`` of the two.

    Args:
        angle_deg: Approach angle(s) in (0, 180].
        config: Encounter configuration (default: the project's).
        separation_m: Required separation ``s`` (default ``config.required_separation_m``).
    """
    config = config or EncounterConfig()
    theta = np.radians(check_angle(angle_deg))
    s = config.required_separation_m if separation_m is None else float(separation_m)
    veh = config.vehicle
    a = veh.gravity_m_s2 * math.sqrt(veh.thrust_to_weight**2 - 1.0)
    w = 2.0 * config.speed_m_s * np.sin(theta / 2.0)
    t_r = config.reaction_time_s
    r = np.maximum(w * (t_r + math.sqrt(s / a)), s + w * t_r)
    return float(r) if np.ndim(r) == 0 else r


# --------------------------------------------------------------------------------------------
# Public API
# --------------------------------------------------------------------------------------------


def physical_limit(angle_deg: float, *, config: EncounterConfig | None = None,
                   num_knots: int = 26, horizon_s: float = 0.5, start_families=START_FAMILIES,
                   side: float = 1.0,
                   mirror: bool = False, knot_margin_m: float = 0.005,
                   max_pitch_rad: float = 1.45, solver: str = "snopt",
                   sub_points=(0.5,), guess_factors=(2.5,), verify: bool = True,
                   max_tilt_deg: float | None = None) -> LimitResult:
    """The vehicle's physical limit at ``angle_deg`` (see the module docstring).

    Args:
        angle_deg: Approach angle in (0, 180] degrees.
        config: Encounter configuration (default: the project's).
        num_knots: Collocation knots per UAV (equal time steps).
        horizon_s: Maneuver length: from the maneuver start to level, non-rotating flight.
        start_families: Initial-guess families to start from (of :data:`START_FAMILIES`;
            the best verified result wins).
        side: +1 or -1: the side of the perpendicular push in the initial guess.
        mirror: Solve the mirror image of the scenario (B approaching from the right).
        knot_margin_m: Extra separation demanded on the collocation trajectory so that the flown
            (open-loop simulated) trajectory keeps the required separation.
        max_pitch_rad: Representation bound on pitch (the roll-pitch-yaw state is singular at
            pi/2).
        solver: "snopt" or "ipopt".
        sub_points: Interval fractions where separation is also enforced.
        guess_factors: Initial guesses of r as multiples of the kinematic bound; one start per
            family and factor (SNOPT is sensitive to the start; the best success wins).
        verify: Simulate the solution open loop in Drake (otherwise the verified fields are NaN).
        max_tilt_deg: A practical limit: the tilt of both UAVs stays at or below this bound at
            every knot (``cos(roll) cos(pitch) >= cos(bound)``), in (0, 90) degrees. None (the
            default) is the absolute limit.

    Raises:
        ValueError: ``angle_deg`` outside (0, 180], ``max_tilt_deg`` outside (0, 90), an unknown
            start family, or neither a start nor the vertical-split fallback gave a plan that
            keeps the separation when flown.
    """
    check_angle(angle_deg)
    if np.ndim(angle_deg) != 0:
        raise ValueError(f"angle_deg={angle_deg!r} must be a scalar; use physical_limits")
    if max_tilt_deg is not None:
        check_range("max_tilt_deg", max_tilt_deg, 0.0, 90.0, low_open=True, high_open=True)
        max_tilt_deg = float(max_tilt_deg)
    if solver not in ("snopt", "ipopt"):
        raise ValueError(f"solver={solver!r} is not allowed; use 'snopt' or 'ipopt'")
    unknown = [f for f in start_families if f not in START_FAMILIES]
    if unknown or not start_families:
        raise ValueError(f"start_families={tuple(start_families)!r}: use a non-empty subset of "
                         f"{START_FAMILIES}")
    config = config or EncounterConfig()
    theta = math.radians(float(angle_deg))
    kb = kinematic_bound(angle_deg, config=config)
    kb0 = kinematic_bound(angle_deg, config=config, separation_m=config.collision_distance_m)
    r_split = vertical_split_range(angle_deg, config=config)
    t0 = time.perf_counter()
    best: Start | None = None
    for family, factor in ((f, g) for f in start_families for g in guess_factors):
        try:
            start = solve_once(
                theta, config, family=family, side=side, mirror=mirror, num_knots=num_knots,
                knot_margin_m=knot_margin_m, max_pitch_rad=max_pitch_rad, solver_name=solver,
                horizon_s=horizon_s, r_guess=factor * kb, sub_points=sub_points,
                max_tilt_deg=max_tilt_deg)
        except RuntimeError:  # an iterate's collocation midpoint reached gimbal lock
            continue
        # A local solver that stops at its iteration limit may still hold a usable plan. The
        # test is physical: its rotor commands, flown open loop on both Drake plants, keep the
        # required separation. Every such plan is an achievable range (an upper bound on the
        # true limit), whatever the solver's status.
        if not start.result.is_success():
            if start.fly(config, horizon_s)[3] < config.required_separation_m:
                continue
        if best is None or start.r_m < best.r_m:
            best = start
    common = dict(angle_deg=float(angle_deg), kinematic_bound_m=float(kb),
                  kinematic_bound_dcol_m=float(kb0),
                  required_separation_m=config.required_separation_m, solver=solver,
                  num_knots=num_knots, tilt_bound_deg=max_tilt_deg,
                  vertical_split_range_m=r_split)
    # The verified ceiling: the vertical split (level, so within any tilt bound), flown in Drake.
    r_fallback = vertical_split_range(
        angle_deg, config=config, separation_m=config.required_separation_m + FALLBACK_MARGIN_M)
    if best is None or best.r_m > r_fallback:
        flight = fly_vertical_split(angle_deg, r_fallback, config=config, horizon_s=horizon_s,
                                    mirror=mirror)
        if (flight.min_separation_verified_m >= config.required_separation_m
                and flight.separation_growing_at_end):
            return LimitResult(
                **common, r_limit_m=flight.r_m,
                min_separation_verified_m=flight.min_separation_verified_m,
                min_separation_collocation_m=flight.min_separation_planned_m,
                simulation_deviation_m=flight.simulation_deviation_m,
                time_to_closest_s=flight.time_to_closest_s, horizon_s=flight.horizon_s,
                solve_time_s=time.perf_counter() - t0, start_family="vertical", max_tilt_deg=0.0,
                pitch_bound_active=False, max_tilt_flown_deg=flight.max_tilt_deg,
                plan="vertical_split")
    solve_time = time.perf_counter() - t0
    if best is None:
        raise ValueError(f"angle_deg={angle_deg!r}: no start gave a plan that keeps the separation when flown ({solver})")
    result, dcs = best.result, best.dcs
    xs = [dc.ReconstructStateTrajectory(result) for dc in dcs]
    dense_t = np.linspace(0.0, horizon_s, 200 * (num_knots - 1) + 1)
    xa_c = np.hstack([xs[0].value(t) for t in dense_t])
    xb_c = np.hstack([xs[1].value(t) for t in dense_t])
    d_col, i_min = min_separation(xa_c[0:3], xb_c[0:3])
    samples = np.hstack([dc.GetStateSamples(result) for dc in dcs])
    pitch_active = bool(np.max(np.abs(samples[4])) > max_pitch_rad - 1e-4)
    max_tilt = float(max(tilt_deg(dc.GetStateSamples(result)).max() for dc in dcs))
    d_sim, dev, tilt_flown = math.nan, math.nan, math.nan
    if verify:
        t_s, xa_s, xb_s, d_sim = best.fly(config, horizon_s)
        ref_a = np.hstack([xs[0].value(t) for t in t_s])
        ref_b = np.hstack([xs[1].value(t) for t in t_s])
        dev = float(max(np.linalg.norm(xa_s[0:3] - ref_a[0:3], axis=0).max(),
                        np.linalg.norm(xb_s[0:3] - ref_b[0:3], axis=0).max()))
        tilt_flown = float(max(tilt_deg(xa_s).max(), tilt_deg(xb_s).max()))
    return LimitResult(
        **common, r_limit_m=best.r_m,
        min_separation_verified_m=d_sim, min_separation_collocation_m=d_col,
        simulation_deviation_m=dev, time_to_closest_s=float(dense_t[i_min]),
        horizon_s=horizon_s, solve_time_s=solve_time, start_family=best.family,
        max_tilt_deg=max_tilt, pitch_bound_active=pitch_active, max_tilt_flown_deg=tilt_flown,
        plan="collocation")


def physical_limits(angles_deg, *, config: EncounterConfig | None = None, **kwargs) -> list[LimitResult]:
    """:func:`physical_limit` for each angle (validated up front), in order."""
    angles = np.atleast_1d(check_angle(angles_deg)).ravel()
    return [physical_limit(float(a), config=config, **kwargs) for a in angles]
