"""ORCA as a reference generator for the project's UAV (see :mod:`drake_ca.evaluation.orca`).

It is one of the drivers of :func:`drake_ca.systems.world.MakeWorldDiagram`.

:class:`OrcaReference` has the decision system's ports (``own_state``, ``peer_state`` in: the
first peer, and ``peer_state_1`` ... ``peer_state_{n-1}`` for ``num_peers`` = n > 1; abstract
``plan`` out), so it drops into the UAV diagram in its place. Every ``1 / rate_hz`` seconds (a
periodic unrestricted update) it reads the states, computes the ORCA velocity against the peers
within the neighbour distance (else the preferred velocity), and stores a new
:class:`Plan`: from the current reference (p, v, a), one period of constant jerk from a critically
damped second-order filter of the new velocity (natural frequency ``filter_omega_rad_s``,
acceleration clipped to ``accel_limit_m_s2``), so that p, v and a are continuous across replans.

One peer: the two-agent rule (:func:`drake_ca.core.orca_rule.orca_velocity`). More: RVO2's
linear program over one half-plane per neighbour in range
(:func:`drake_ca.core.orca_rule.orca_velocity_many`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import EventStatus, LeafSystem
from pydrake.trajectories import PiecewisePolynomial

from drake_ca.core import portable
from drake_ca.core.errors import check_range
from drake_ca.core.orca_rule import orca_velocity, orca_velocity_many
from drake_ca.core.rotations import world_to_frame_xy
from drake_ca.systems.plant import STATE_SIZE
from drake_ca.systems.trajectory import EvaluatorCache, Plan, TrajectoryEvaluator


@dataclass(frozen=True)
class OrcaSetup:
    """Per-encounter settings of an :class:`OrcaReference` (its abstract parameter)."""

    nominal_plan: Plan
    """World-frame nominal straight plan (the preferred velocity returns to it)."""
    neighbor_distance_m: float
    frame_heading_rad: float = 0.0
    """The own UAV flies in the world rotated by this heading; the output plan is in it."""

    def __deepcopy__(self, memo) -> OrcaSetup:
        return self


def _to_frame(x: np.ndarray, heading_rad: float) -> np.ndarray:
    """World x-y columns ``(2, N)`` expressed in the frame rotated by ``heading_rad``."""
    return world_to_frame_xy(x.T, heading_rad).T


class OrcaReference(LeafSystem):
    """See the module docstring. ``orca``: :class:`drake_ca.core.orca_rule.OrcaConfig`.

    The nominal plan, the neighbour distance and the plan frame are an abstract parameter
    (:class:`OrcaSetup`, :meth:`SetEncounter`), so a built diagram can fly many encounters.
    ``num_peers``: how many peers it sees (one input port each).
    """

    def __init__(self, *, nominal: Plan, neighbor_distance_m: float, orca, radius_m: float,
                 frame_heading_rad: float = 0.0, num_peers: int = 1) -> None:
        super().__init__()
        check_range("num_peers", num_peers, 1, 1000)
        self._orca, self._radius = orca, float(radius_m)
        self._period = 1.0 / orca.rate_hz
        self._evaluators = EvaluatorCache()
        self.DeclareVectorInputPort("own_state", STATE_SIZE)
        self._peers = [self.DeclareVectorInputPort("peer_state" if i == 0 else f"peer_state_{i}", STATE_SIZE)
                       for i in range(int(num_peers))]
        setup = OrcaSetup(nominal, float(neighbor_distance_m), float(frame_heading_rad))
        self._setup_index = self.DeclareAbstractParameter(AbstractValue.Make(setup))
        initial = self._initial_plans(setup)
        self._plan_index = self.DeclareAbstractState(AbstractValue.Make(initial))
        self._active_index = self.DeclareAbstractState(AbstractValue.Make(0))
        self._command_index = self.DeclareAbstractState(AbstractValue.Make(self._start_velocity(nominal)))
        self.DeclareAbstractOutputPort(
            "plan", lambda: AbstractValue.Make(initial[1]), self._calc_plan,
            prerequisites_of_calc={self.all_state_ticket()})
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self._update)

    @staticmethod
    def _start_velocity(nominal: Plan) -> tuple:
        v = nominal.trajectory.EvalDerivative(nominal.trajectory.start_time(), 1)[:, 0]
        return tuple(v[:2].tolist())

    @staticmethod
    def _initial_plans(setup: OrcaSetup) -> tuple:
        """``(world plan, plan in the UAV's frame)`` at the start: the nominal."""
        if not setup.frame_heading_rad:
            return (setup.nominal_plan, setup.nominal_plan)
        traj = setup.nominal_plan.trajectory
        t0 = traj.start_time()
        p0, v = traj.value(t0)[:, 0], traj.EvalDerivative(t0, 1)[:, 0]
        ends = _to_frame(np.stack([p0 - v * t0, p0 - v * t0 + v], axis=1), setup.frame_heading_rad)
        local = Plan(setup.nominal_plan.version, PiecewisePolynomial.FirstOrderHold([0.0, 1.0], ends))
        return (setup.nominal_plan, local)

    def get_setup(self, context) -> OrcaSetup:
        return context.get_abstract_parameter(self._setup_index).get_value()

    def SetEncounter(self, context, *, nominal_plan: Plan, neighbor_distance_m: float,
                     frame_heading_rad: float = 0.0) -> None:
        """Write one encounter's settings into ``context`` and reset the state."""
        check_range("neighbor_distance_m", neighbor_distance_m, 0.0, math.inf, low_open=True)
        setup = OrcaSetup(nominal_plan, float(neighbor_distance_m), float(frame_heading_rad))
        context.get_mutable_abstract_parameter(self._setup_index).set_value(setup)
        context.get_mutable_abstract_state(self._plan_index).set_value(self._initial_plans(setup))
        context.get_mutable_abstract_state(self._active_index).set_value(0)
        context.get_mutable_abstract_state(self._command_index).set_value(
            self._start_velocity(nominal_plan))

    def _calc_plan(self, context, output) -> None:
        output.set_value(context.get_abstract_state(self._plan_index).get_value()[1])

    @property
    def num_peers(self) -> int:
        return len(self._peers)

    def active_updates(self, context) -> int:
        """How many updates used ORCA (a peer within the neighbour distance)."""
        return int(context.get_abstract_state(self._active_index).get_value())

    def _update(self, context, state):
        t = context.get_time()
        own = self.get_input_port(0).Eval(context)
        setup = self.get_setup(context)
        p = own[0:2]
        cfg = self._orca
        nom = self._evaluators(setup.nominal_plan).reference(t, 0.0)
        v_pref = np.array(nom[3:5]) + cfg.return_gain_1_s * (np.array(nom[0:2]) - p)
        s = math.hypot(*v_pref)
        if s > cfg.max_speed_m_s:
            v_pref *= cfg.max_speed_m_s / s
        plan = context.get_abstract_state(self._plan_index).get_value()[0]
        ref = TrajectoryEvaluator(plan.trajectory).reference(t, 0.0)
        p0, v0 = np.array(ref[0:2]), np.array(ref[3:5])
        peers = [port.Eval(context) for port in self._peers]
        near = [q for q in peers if math.hypot(*(q[0:2] - p)) <= setup.neighbor_distance_m]
        if near:
            # own velocity: the last ORCA command, as RVO2's agent velocity (the reference lags
            # it through the filter); the peers' are observed (their plant states)
            v_cmd = np.array(context.get_abstract_state(self._command_index).get_value())
            if cfg.own_velocity == "measured":
                v_cmd = np.array(own[6:8])
            kw = dict(radius_m=self._radius, time_horizon_s=cfg.time_horizon_s,
                      max_speed_m_s=cfg.max_speed_m_s, time_step_s=self._period)
            if len(self._peers) == 1:  # the two-agent rule, as flown before n-body ORCA
                v_new = orca_velocity(p, v_cmd, near[0][0:2], near[0][6:8], v_pref, **kw)
            else:
                v_new = orca_velocity_many(p, v_cmd, [(q[0:2], q[6:8]) for q in near], v_pref, **kw)
            count = context.get_abstract_state(self._active_index).get_value()
            state.get_mutable_abstract_state(self._active_index).set_value(count + 1)
        else:
            v_new = v_pref
        state.get_mutable_abstract_state(self._command_index).set_value(tuple(np.asarray(v_new, float).tolist()))
        # critically damped 2nd-order velocity filter (natural frequency omega), one explicit
        # step per period: constant jerk, so p, v and a stay continuous across replans
        a0 = np.array(ref[6:8])
        w, dt = cfg.filter_omega_rad_s, self._period
        jerk = w * w * (v_new - v0) - 2.0 * w * a0
        a_end = a0 + jerk * dt
        norm = float(portable.norm(a_end))
        if norm > cfg.accel_limit_m_s2:
            jerk = (a_end * (cfg.accel_limit_m_s2 / norm) - a0) / dt
        # the same cubic over two periods, so the next replan (at t + dt up to rounding) is
        # always inside the span (a reference past its end has zero acceleration)
        p2 = p0 + 2 * v0 * dt + 2 * a0 * dt**2 + 8 * jerk * dt**3 / 6.0
        v2 = v0 + 2 * a0 * dt + 2 * jerk * dt**2
        knots, slopes = np.stack([p0, p2], axis=1), np.stack([v0, v2], axis=1)
        traj = PiecewisePolynomial.CubicHermite([t, t + 2 * dt], knots, slopes)
        world = Plan(plan.version + 1, traj)
        local = world
        if setup.frame_heading_rad:
            h = setup.frame_heading_rad
            local = Plan(plan.version + 1, PiecewisePolynomial.CubicHermite(
                [t, t + 2 * dt], _to_frame(knots, h), _to_frame(slopes, h)))
        state.get_mutable_abstract_state(self._plan_index).set_value((world, local))
        return EventStatus.Succeeded()


__all__ = ["OrcaReference", "OrcaSetup"]
