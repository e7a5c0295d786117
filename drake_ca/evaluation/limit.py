"""The vehicle's physical limit: the smallest detection range some control of both UAVs survives.

For an approach angle theta the two UAVs start as in :func:`drake_ca.core.encounter.standard_encounter`
(straight trimmed flight at cruise speed on a collision course, X airframe nose along the track).
A UAV detects the other at range ``r``, flies straight for the reaction time, and then *any*
rotor command in ``[0, 2 m g]`` per rotor is allowed. The limit is the smallest ``r`` for which
some command of both Drake ``QuadrotorPlant``\\ s keeps their 3-D separation at or above
``required_separation_m`` (d_col + separation margin) for all time. ``docs/limit.md`` documents the
formulation, the symmetry argument, the solver settings and the measured table.

Formulation (one nonlinear program per start, SNOPT through ``MathematicalProgram``):

* Two :class:`pydrake.planning.DirectCollocation` transcriptions of the same plant share one
  program and one set of (equal) time steps. The maneuver-start state is straight trimmed flight
  whose position is *linear in r* (``r`` is a decision variable), so the program **minimises r**
  directly instead of bisecting on it.
* Separation ``|p_A - p_B|^2 >= (d_req + knot_margin)^2`` at every knot and at interior points
  of every interval, on the collocation's own cubic Hermite position interpolant (``p' = v`` is
  exact in the plant, so the interpolant is cubic in knot positions and velocities).
* Terminal condition: both UAVs level, with zero angular rates and zero climb rate, separation
  not decreasing. From there hover thrust flies both on straight lines whose separation only
  grows, so "no collision" holds for all time, not only over the horizon.
* Rotors ``0 <= u_i <= 2 m g``: the only actuator constraint. Pitch is kept inside
  ``+-max_pitch_rad`` (1.45 rad, 83 deg) because the plant's roll-pitch-yaw state is singular
  at 90 deg; the solutions report whether that bound is active.

Each solution is verified by simulating both plants in Drake open loop on the optimised rotor
inputs (first-order hold), densely sampled; ``min_separation_verified_m`` is that flown minimum.

``drake-ca limit --angle DEG [--angles SPEC] [--json]`` (:mod:`drake_ca.cli.limit`) calls
:func:`physical_limits` and prints ``LimitResult.as_dict()``. An angle outside (0, 180] raises
``ValueError`` naming ``angle_deg`` (the CLI's one-line error, exit status 2).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np
from pydrake.planning import DirectCollocation
from pydrake.solvers import (
    IpoptSolver,
    MathematicalProgramResult,
    QuadraticConstraint,
    SnoptSolver,
    SolverOptions,
)
from pydrake.symbolic import Variable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Context, DiagramBuilder
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drake_ca.core.airframe import NOSE_YAW_OFFSET_RAD
from drake_ca.core.config import EncounterConfig
from drake_ca.core.encounter import check_angle
from drake_ca.core.rotations import desired_roll_pitch_yaw
from drake_ca.systems.plant import MakeQuadrotorPlant, hover_thrust_n

ALTITUDE_M = 10.0
"""Common cruise altitude of both UAVs (any value: there is no ground or drag in the plant)."""
MAJOR_ITERATIONS = 1000
"""SNOPT major iterations per start; a start that stops there is kept when its rotor commands, flown open loop in Drake, keep the separation (head-on: 10.14 m, flown 1.5217 m >= 1.52 m)."""
START_FAMILIES = ("perpendicular", "braking")
"""Initial-guess families of the solver's starts: push apart perpendicular to the relative
velocity, or brake along it (not the SC/DC maneuver strategies of the model)."""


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
        start_family: Initial-guess family (one of :data:`START_FAMILIES`) of the best solution.
        max_tilt_deg: Largest tilt of either UAV along the solution.
        pitch_bound_active: Whether the representation bound on pitch was reached.
        num_knots: Collocation knots.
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
# Geometry of the layout
# --------------------------------------------------------------------------------------------


def _layout(theta: float, speed: float, reaction_s: float, mirror: bool):
    """Unit headings, and the maneuver-start position as ``offset + slope * r`` for each UAV.

    ``mirror`` reflects the layout across the world x axis (B approaches from the right): the
    scenario's mirror image, used to check that the result does not depend on the side.
    """
    sgn = -1.0 if mirror else 1.0
    e_a = np.array([1.0, 0.0, 0.0])
    e_b = np.array([math.cos(theta), sgn * math.sin(theta), 0.0])
    k = 1.0 / (2.0 * math.sin(theta / 2.0))  # distance to the crossing point per metre of range
    start = []
    for e in (e_a, e_b):
        slope = -k * e
        offset = speed * reaction_s * e + np.array([0.0, 0.0, ALTITUDE_M])
        start.append((offset, slope))
    return (e_a, e_b), start


def _initial_guess(family, theta, headings, start, r0, config, times, side):
    """Straight flight plus a constant push, level at the end: states (12, N) per UAV."""
    veh = config.vehicle
    g = veh.gravity_m_s2
    speed = config.speed_m_s
    e_a, e_b = headings
    w = speed * (e_b - e_a)
    w_hat = w / np.linalg.norm(w)
    perp = side * np.array([-w_hat[1], w_hat[0], 0.0])
    a_h = 0.8 * g * math.sqrt(veh.thrust_to_weight**2 - 1.0)
    if family == "perpendicular":
        push_a = a_h * perp
    else:  # brake the relative velocity: A pushes along +w, B along -w
        push_a = a_h * w_hat
    t_push = min(0.6 * times[-1], math.sqrt(config.required_separation_m / a_h) + 0.05)
    guesses = []
    for i, (e, (offset, slope)) in enumerate(zip(headings, start, strict=False)):
        acc = push_a if i == 0 else -push_a
        yaw = math.atan2(e[1], e[0]) - NOSE_YAW_OFFSET_RAD
        x = np.zeros((12, len(times)))
        for j, t in enumerate(times):
            tp = min(t, t_push)
            p = offset + slope * r0 + speed * e * t + acc * (0.5 * tp**2 + tp * (t - tp))
            v = speed * e + acc * tp
            x[0:3, j], x[6:9, j] = p, v
            a = acc if t < t_push else np.zeros(3)
            x[3:6, j] = desired_roll_pitch_yaw(a + np.array([0.0, 0.0, g]), yaw)
        guesses.append(x)
    return guesses


# --------------------------------------------------------------------------------------------
# One solve
# --------------------------------------------------------------------------------------------


@dataclass(eq=False)
class _Start:
    """One start's program and its solution, with every object the solution still needs.

    ``DirectCollocation`` keeps only a pointer to its plant (pydrake does not keep the plant
    alive), so reading a solution back (``ReconstructStateTrajectory``) needs the very plants
    and contexts its transcriptions were built on. They travel together here, so a solution
    kept from an earlier start cannot outlive its plants.
    """

    family: str
    plants: list
    contexts: list[Context]
    dcs: list[DirectCollocation]
    r: Variable
    result: MathematicalProgramResult
    flight: tuple | None = field(default=None)
    """``_fly_open_loop`` of the solution, once flown."""

    @property
    def r_m(self) -> float:
        """The optimised detection range."""
        return float(self.result.GetSolution(self.r))

    def fly(self, config: EncounterConfig, horizon_s: float) -> tuple:
        """The solution's rotor commands flown open loop (computed once, then kept)."""
        if self.flight is None:
            self.flight = _fly_open_loop(self.result, self.dcs, config, horizon_s)
        return self.flight



def _hermite_weights(h: float, s: float) -> tuple[float, float, float, float]:
    """Cubic Hermite weights of (p0, v0, p1, v1) for the position at fraction s of a step h."""
    return (2 * s**3 - 3 * s**2 + 1, h * (s**3 - 2 * s**2 + s), -2 * s**3 + 3 * s**2,
            h * (s**3 - s**2))


def _add_separation(prog, terms, d_req: float) -> None:
    """Add ``|sum_i c_i x_i|^2 >= d_req^2`` (each x_i a 3-vector of variables) as one quadratic."""
    variables = np.concatenate([x for _, x in terms])
    m = np.hstack([c * np.eye(3) for c, _ in terms])  # d = m @ variables
    prog.AddQuadraticConstraint(2.0 * m.T @ m, np.zeros(len(variables)), d_req**2, np.inf,
                                variables, QuadraticConstraint.HessianType.kPositiveSemidefinite)


def _solve_once(theta, config, *, family, side, mirror, num_knots, knot_margin_m,
                max_pitch_rad, solver_name, horizon_s, r_guess, sub_points,
                effort_weight=1e-6) -> _Start:
    veh = config.vehicle
    h = horizon_s / (num_knots - 1)
    d_req = config.required_separation_m + knot_margin_m
    headings, start = _layout(theta, config.speed_m_s, config.reaction_time_s, mirror)
    dcs = []
    prog = None
    plants = [MakeQuadrotorPlant(veh) for _ in range(2)]
    contexts = [plant.CreateDefaultContext() for plant in plants]
    for plant, context in zip(plants, contexts, strict=True):
        dc = DirectCollocation(plant, context, num_knots, h, h, prog=prog)
        prog = dc.prog()
        dcs.append(dc)
    r = prog.NewContinuousVariables(1, "r")[0]
    prog.AddBoundingBoxConstraint(config.required_separation_m, config.r_max_m, r)
    prog.AddLinearCost(r)
    dc_a, dc_b = dcs
    u_max = veh.max_rotor_thrust_n
    for dc, e, (offset, slope) in zip(dcs, headings, start, strict=False):
        yaw = math.atan2(e[1], e[0]) - NOSE_YAW_OFFSET_RAD
        x0 = dc.initial_state()
        for i in range(3):
            prog.AddLinearEqualityConstraint(x0[i] - slope[i] * r == offset[i])
            prog.AddLinearEqualityConstraint(x0[6 + i] == config.speed_m_s * e[i])
        prog.AddBoundingBoxConstraint([0.0, 0.0, yaw, 0.0, 0.0, 0.0], [0.0, 0.0, yaw, 0.0, 0.0, 0.0],
                                      np.concatenate([x0[3:6], x0[9:12]]))
        xf = dc.final_state()
        prog.AddBoundingBoxConstraint(np.zeros(6), np.zeros(6),
                                      np.array([xf[3], xf[4], xf[8], xf[9], xf[10], xf[11]]))
        for k in range(num_knots):
            prog.AddBoundingBoxConstraint(0.0, u_max, dc.input(k))
            prog.AddBoundingBoxConstraint(-max_pitch_rad, max_pitch_rad, dc.state(k)[4])
            # Not a rule: a tiny effort cost only picks one of several equal-r solutions.
            prog.AddQuadraticErrorCost(effort_weight * np.eye(4), np.full(4, hover_thrust_n(veh)),
                                       dc.input(k))
    xa = [dc_a.state(k) for k in range(num_knots)]
    xb = [dc_b.state(k) for k in range(num_knots)]
    for k in range(num_knots):
        _add_separation(prog, [(1.0, xa[k][0:3]), (-1.0, xb[k][0:3])], d_req)
    for k in range(num_knots - 1):
        for s in sub_points:
            c = _hermite_weights(h, s)
            terms = []
            for sign, x in ((1.0, xa), (-1.0, xb)):
                terms += [(sign * c[0], x[k][0:3]), (sign * c[1], x[k][6:9]),
                          (sign * c[2], x[k + 1][0:3]), (sign * c[3], x[k + 1][6:9])]
            _add_separation(prog, terms, d_req)
    # Terminal: separation not decreasing, so straight flight afterwards stays clear.
    terminal = np.concatenate([xa[-1][0:3], xb[-1][0:3], xa[-1][6:9], xb[-1][6:9]])
    m = np.hstack([np.eye(3), -np.eye(3)])
    q = np.zeros((12, 12))
    q[0:6, 6:12] = m.T @ m  # (pa - pb) . (va - vb), symmetrised below
    prog.AddQuadraticConstraint(q + q.T, np.zeros(12), 0.0, np.inf, terminal,
                                QuadraticConstraint.HessianType.kIndefinite)

    times = np.linspace(0.0, horizon_s, num_knots)
    guesses = _initial_guess(family, theta, headings, start, r_guess, config, times, side)
    u_guess = PiecewisePolynomial.ZeroOrderHold(
        times, np.full((4, num_knots), hover_thrust_n(veh)))
    for dc, xg in zip(dcs, guesses, strict=False):
        dc.SetInitialTrajectory(u_guess, PiecewisePolynomial.FirstOrderHold(times, xg))
    prog.SetInitialGuess(r, r_guess)

    solver = SnoptSolver() if solver_name == "snopt" else IpoptSolver()
    options = SolverOptions()
    if solver_name == "snopt":
        options.SetOption(solver.solver_id(), "Major feasibility tolerance", 1e-8)
        options.SetOption(solver.solver_id(), "Major optimality tolerance", 1e-6)
        options.SetOption(solver.solver_id(), "Major iterations limit", MAJOR_ITERATIONS)
        options.SetOption(solver.solver_id(), "Iterations limit", 200000)
    else:
        options.SetOption(solver.solver_id(), "tol", 1e-7)
        options.SetOption(solver.solver_id(), "max_iter", 3000)
        options.SetOption(solver.solver_id(), "print_level", 0)
    result = solver.Solve(prog, None, options)
    return _Start(family=family, plants=plants, contexts=contexts, dcs=dcs, r=r, result=result)


# --------------------------------------------------------------------------------------------
# Verification
# --------------------------------------------------------------------------------------------


def _min_separation(pa: np.ndarray, pb: np.ndarray) -> tuple[float, int]:
    d = np.linalg.norm(pa - pb, axis=0)
    i = int(np.argmin(d))
    return float(d[i]), i


def _fly_open_loop(result, dcs, config: EncounterConfig, horizon_s: float):
    """The solution's rotor commands flown open loop: ``(times, states A, states B, min separation)``."""
    x0s = [dc.GetStateSamples(result)[:, 0] for dc in dcs]
    us = [dc.ReconstructInputTrajectory(result) for dc in dcs]
    t_s, xa_s, xb_s = simulate_open_loop(config, us, x0s, horizon_s)
    return t_s, xa_s, xb_s, _min_separation(xa_s[0:3], xb_s[0:3])[0]


def simulate_open_loop(config: EncounterConfig, u_trajs, x0s, horizon_s: float, samples: int = 4000):
    """Fly both plants in Drake on the given rotor input trajectories; return (t, xa, xb)."""
    builder = DiagramBuilder()
    plants = []
    for name, u in zip(("a", "b"), u_trajs, strict=False):
        plant = builder.AddNamedSystem(f"{name}_plant", MakeQuadrotorPlant(config.vehicle))
        src = builder.AddNamedSystem(f"{name}_rotors", TrajectorySource(u))
        builder.Connect(src.get_output_port(0), plant.get_input_port(0))
        plants.append(plant)
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    pctx = [p.GetMyMutableContextFromRoot(ctx) for p in plants]
    for c, x0 in zip(pctx, x0s, strict=False):
        c.SetContinuousState(x0)
    integ = sim.get_mutable_integrator()
    integ.set_target_accuracy(1e-10)
    integ.set_maximum_step_size(1e-3)
    sim.Initialize()
    t = np.linspace(0.0, horizon_s, samples)
    xa, xb = np.zeros((12, samples)), np.zeros((12, samples))
    for j, tj in enumerate(t):
        if tj > 0.0:
            sim.AdvanceTo(tj)
        xa[:, j] = pctx[0].get_continuous_state_vector().CopyToVector()
        xb[:, j] = pctx[1].get_continuous_state_vector().CopyToVector()
    return t, xa, xb


def _tilt_deg(x: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(np.cos(x[3]) * np.cos(x[4]), -1.0, 1.0)))


# --------------------------------------------------------------------------------------------
# Public API
# --------------------------------------------------------------------------------------------


def physical_limit(angle_deg: float, *, config: EncounterConfig | None = None,
                   num_knots: int = 26, horizon_s: float = 0.5, start_families=START_FAMILIES,
                   side: float = 1.0,
                   mirror: bool = False, knot_margin_m: float = 0.005,
                   max_pitch_rad: float = 1.45, solver: str = "snopt",
                   sub_points=(0.5,), guess_factors=(2.5,), verify: bool = True) -> LimitResult:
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

    Raises:
        ValueError: ``angle_deg`` outside (0, 180], an unknown start family, or no start gave a
            plan that keeps the separation when flown.
    """
    check_angle(angle_deg)
    if np.ndim(angle_deg) != 0:
        raise ValueError(f"angle_deg={angle_deg!r} must be a scalar; use physical_limits")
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
    t0 = time.perf_counter()
    best: _Start | None = None
    for family, factor in ((f, g) for f in start_families for g in guess_factors):
        try:
            start = _solve_once(
                theta, config, family=family, side=side, mirror=mirror, num_knots=num_knots,
                knot_margin_m=knot_margin_m, max_pitch_rad=max_pitch_rad, solver_name=solver,
                horizon_s=horizon_s, r_guess=factor * kb, sub_points=sub_points)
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
    solve_time = time.perf_counter() - t0
    if best is None:
        raise ValueError(f"angle_deg={angle_deg!r}: no start gave a plan that keeps the separation when flown ({solver})")
    result, dcs = best.result, best.dcs
    xs = [dc.ReconstructStateTrajectory(result) for dc in dcs]
    dense_t = np.linspace(0.0, horizon_s, 200 * (num_knots - 1) + 1)
    xa_c = np.hstack([xs[0].value(t) for t in dense_t])
    xb_c = np.hstack([xs[1].value(t) for t in dense_t])
    d_col, i_min = _min_separation(xa_c[0:3], xb_c[0:3])
    samples = np.hstack([dc.GetStateSamples(result) for dc in dcs])
    pitch_active = bool(np.max(np.abs(samples[4])) > max_pitch_rad - 1e-4)
    max_tilt = float(max(_tilt_deg(dc.GetStateSamples(result)).max() for dc in dcs))
    d_sim, dev = math.nan, math.nan
    if verify:
        t_s, xa_s, xb_s, d_sim = best.fly(config, horizon_s)
        ref_a = np.hstack([xs[0].value(t) for t in t_s])
        ref_b = np.hstack([xs[1].value(t) for t in t_s])
        dev = float(max(np.linalg.norm(xa_s[0:3] - ref_a[0:3], axis=0).max(),
                        np.linalg.norm(xb_s[0:3] - ref_b[0:3], axis=0).max()))
    return LimitResult(
        angle_deg=float(angle_deg), r_limit_m=best.r_m, kinematic_bound_m=float(kb),
        kinematic_bound_dcol_m=float(kb0), required_separation_m=config.required_separation_m,
        min_separation_verified_m=d_sim, min_separation_collocation_m=d_col,
        simulation_deviation_m=dev, time_to_closest_s=float(dense_t[i_min]),
        horizon_s=horizon_s, solve_time_s=solve_time, solver=solver, start_family=best.family,
        max_tilt_deg=max_tilt, pitch_bound_active=pitch_active, num_knots=num_knots)


def physical_limits(angles_deg, *, config: EncounterConfig | None = None, **kwargs) -> list[LimitResult]:
    """:func:`physical_limit` for each angle (validated up front), in order."""
    angles = np.atleast_1d(check_angle(angles_deg)).ravel()
    return [physical_limit(float(a), config=config, **kwargs) for a in angles]
