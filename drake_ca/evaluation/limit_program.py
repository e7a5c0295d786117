"""The physical limit's nonlinear program: one SNOPT (or IPOPT) solve from one start.

Two :class:`pydrake.planning.DirectCollocation` transcriptions of the same Drake
``QuadrotorPlant`` share one ``MathematicalProgram`` with the detection range ``r`` as one more
decision variable (the maneuver-start positions are linear in ``r``), minimised. Constraints:
rotors in ``[0, 2 m g]``, pitch inside the representation bound, an optional tilt bound
(``cos(roll) cos(pitch) >= cos(max_tilt_deg)`` at every knot), 3-D separation at every knot and
interval midpoint of the cubic Hermite position, and a level, non-rotating, non-climbing end
whose separation is not decreasing. :mod:`drake_ca.evaluation.limit` runs one solve per start
and keeps the best verified one; ``docs/limit.md`` has the derivation.

Rotor lag (``vehicle.motor_time_constant_s`` = tau > 0): each transcription is of
:func:`~drake_ca.systems.plant.MakeRotorPlant`, the plant behind a first-order lag, so the state
holds the 4 rotor thrusts too (``u_dot = (u_cmd - u) / tau``, the command the input). Both the
commands and the rotor thrusts are bounded to ``[0, u_max]``, and the rotors start at hover thrust
(straight trimmed flight). With tau = 0 the program is the instant-rotor one, unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.planning import DirectCollocation
from pydrake.solvers import (
    IpoptSolver,
    MathematicalProgramResult,
    QuadraticConstraint,
    SnoptSolver,
    SolverOptions,
)
from pydrake.symbolic import Variable, cos
from pydrake.systems.framework import Context
from pydrake.trajectories import PiecewisePolynomial

from drake_ca.core.airframe import NOSE_YAW_OFFSET_RAD
from drake_ca.core.config import EncounterConfig
from drake_ca.evaluation.limit_flight import min_separation, simulate_open_loop
from drake_ca.evaluation.limit_starts import initial_guess, layout
from drake_ca.systems.plant import STATE_SIZE, MakeRotorPlant, hover_thrust_n

MAJOR_ITERATIONS = 1000
"""SNOPT major iterations per start; a start that stops there is kept when its rotor commands, flown open loop in Drake, keep the separation (head-on: 10.14 m, flown 1.5217 m >= 1.52 m)."""


# --------------------------------------------------------------------------------------------
# One solve
# --------------------------------------------------------------------------------------------


@dataclass(eq=False)
class Start:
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
            self.flight = fly_open_loop(self.result, self.dcs, config, horizon_s)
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


def solve_once(theta, config, *, family, side, mirror, num_knots, knot_margin_m,
                max_pitch_rad, solver_name, horizon_s, r_guess, sub_points,
                max_tilt_deg=None, effort_weight=1e-6) -> Start:
    veh = config.vehicle
    h = horizon_s / (num_knots - 1)
    d_req = config.required_separation_m + knot_margin_m
    headings, start = layout(theta, config.speed_m_s, config.reaction_time_s, mirror)
    dcs = []
    prog = None
    plants = [MakeRotorPlant(veh) for _ in range(2)]
    lagged = veh.motor_time_constant_s > 0.0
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
        if lagged:  # straight trimmed flight: every rotor at hover thrust
            hover = np.full(4, hover_thrust_n(veh))
            prog.AddBoundingBoxConstraint(hover, hover, x0[STATE_SIZE:])
        xf = dc.final_state()
        prog.AddBoundingBoxConstraint(np.zeros(6), np.zeros(6),
                                      np.array([xf[3], xf[4], xf[8], xf[9], xf[10], xf[11]]))
        for k in range(num_knots):
            prog.AddBoundingBoxConstraint(0.0, u_max, dc.input(k))
            if lagged:  # the rotor thrusts themselves
                prog.AddBoundingBoxConstraint(0.0, u_max, dc.state(k)[STATE_SIZE:])
            prog.AddBoundingBoxConstraint(-max_pitch_rad, max_pitch_rad, dc.state(k)[4])
            if max_tilt_deg is not None:  # body z . world z = cos(roll) cos(pitch)
                xk = dc.state(k)
                prog.AddConstraint(cos(xk[3]) * cos(xk[4]) >= math.cos(math.radians(max_tilt_deg)))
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
    guesses, u_guesses = initial_guess(family, headings, start, r_guess, config, times, side,
                                       max_tilt_deg)
    for dc, xg, ug in zip(dcs, guesses, u_guesses, strict=True):
        if lagged:  # the rotor states' guess: the commands themselves
            xg = np.vstack([xg, ug])
        dc.SetInitialTrajectory(PiecewisePolynomial.ZeroOrderHold(times, ug),
                                PiecewisePolynomial.FirstOrderHold(times, xg))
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
    return Start(family=family, plants=plants, contexts=contexts, dcs=dcs, r=r, result=result)


# --------------------------------------------------------------------------------------------
# Verification
# --------------------------------------------------------------------------------------------


def fly_open_loop(result, dcs, config: EncounterConfig, horizon_s: float):
    """The solution's rotor commands flown open loop: ``(times, states A, states B, min separation)``."""
    x0s = [dc.GetStateSamples(result)[:, 0] for dc in dcs]
    us = [dc.ReconstructInputTrajectory(result) for dc in dcs]
    t_s, xa_s, xb_s = simulate_open_loop(config, us, x0s, horizon_s)
    return t_s, xa_s, xb_s, min_separation(xa_s[0:3], xb_s[0:3])[0]
