"""Per-UAV decision system: detect, predict, decide once, output the new plan.

Inputs ``"own_state"`` and ``"peer_state"`` (12 each, QuadrotorPlant states); abstract output
``"plan"`` (a :class:`Plan`, the nominal plan until the decision). The trigger, on horizontal
states, is ``separation <= r`` AND a collision predicted within ``horizon_s``
(``0 < t_min <= t_H`` and ``d_min < d_col``). The first time it holds, the system asks the
policy and :func:`drake_ca.maneuvers.plan_own_maneuver`, stores a :class:`DecisionRecord` and
the plan (version 1), and never decides again.

When is it checked (docs/simulation.md): with perfect observation, by a *witness function*
``g = max(sep - r, t_min - t_H, d_min - d_col, -t_min)`` (positive until the trigger holds;
Drake isolates its zero crossing), plus an initialization check at t = 0. Both UAVs compute
``g`` with the same formula from swapped states, which gives bitwise equal values, so both
trigger in the same step at the same instant and take the same decision. Once decided the
witness is retired (no Python witness call for the rest of the run). With noise or
latency, by a periodic check at ``period_s`` (100 Hz: a sampled sensor). 100 Hz events force
an integrator step every 10 ms, which costs 5-8x in speed, hence the witness by default.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (
    EventStatus,
    LeafSystem,
    UnrestrictedUpdateEvent,
    WitnessFunctionDirection,
)

from drake_ca.core.config import EncounterConfig
from drake_ca.core.encounter import Encounter, predict_collision
from drake_ca.core.errors import check_range
from drake_ca.core.maneuvers import canonical_inputs, plan_own_maneuver
from drake_ca.core.policy import as_batch_policy
from drake_ca.systems.min_snap import to_piecewise_polynomial
from drake_ca.systems.plant import STATE_SIZE
from drake_ca.systems.trajectory import Plan, TrajectoryEvaluator

RANGE_TOLERANCE_M = 1e-6
"""Slack of the range test: integrated states differ from the exact lines by ~1e-12 m."""


@dataclass(frozen=True, kw_only=True)
class ObservationModel:
    """How a UAV observes its peer: Gaussian noise (std, seeded) and latency. Default perfect."""

    position_noise_std_m: float = 0.0
    velocity_noise_std_m_s: float = 0.0
    latency_s: float = 0.0
    seed: int = 0

    @property
    def perfect(self) -> bool:
        """No noise and no latency."""
        return not (self.position_noise_std_m or self.velocity_noise_std_m_s or self.latency_s)

    def __post_init__(self) -> None:
        for name in ("position_noise_std_m", "velocity_noise_std_m_s", "latency_s"):
            check_range(name, getattr(self, name), 0.0, math.inf)


@dataclass(frozen=True)
class DecisionRecord:
    """What one UAV decided, and when (``role``: +1 speeds up first, -1 slows down, 0 DC)."""

    time_s: float
    active: bool
    strategy: str
    magnitude: float
    role: int
    is_reference: bool
    inputs: tuple
    separation_m: float
    breaks_s: tuple = ()

    def __deepcopy__(self, memo) -> DecisionRecord:
        return self  # immutable (Drake deep-copies abstract state at every state copy)


class DecisionSystem(LeafSystem):
    """See the module docstring. ``policy``: batch policy or single-policy callable."""

    def __init__(self, *, nominal_plan: Plan, detection_range_m: float, policy,
                 config: EncounterConfig, observation: ObservationModel | None = None,
                 period_s: float = 0.01, trigger: str = "auto") -> None:
        super().__init__()
        check_range("detection_range_m", detection_range_m, 0.0, math.inf, low_open=True)
        check_range("period_s", period_s, 0.0, 0.01)
        if not callable(policy):
            raise ValueError(f"policy={policy!r} is not callable")
        self._range, self._config, self._period = float(detection_range_m), config, period_s
        self._policy = as_batch_policy(policy)
        self._obs = observation or ObservationModel()
        self._nominal = nominal_plan
        self._nominal_eval = TrajectoryEvaluator(nominal_plan.trajectory)
        self._own = self.DeclareVectorInputPort("own_state", STATE_SIZE)
        self._peer = self.DeclareVectorInputPort("peer_state", STATE_SIZE)
        self._plan_index = self.DeclareAbstractState(AbstractValue.Make(nominal_plan))
        self._record_index = self.DeclareAbstractState(AbstractValue.Make((None,)))
        self._history_index = self.DeclareAbstractState(AbstractValue.Make(()))
        self.DeclareAbstractOutputPort(
            "plan", lambda: AbstractValue.Make(nominal_plan), self._calc_plan,
            prerequisites_of_calc={self.abstract_state_ticket(self._plan_index)})
        self.DeclareInitializationUnrestrictedUpdateEvent(self._update)
        self._witness = None
        if trigger not in ("auto", "witness", "periodic"):
            raise ValueError(f"trigger={trigger!r}; use 'auto', 'witness' or 'periodic'")
        if trigger == "witness" or (trigger == "auto" and self._obs.perfect):
            self._witness = self.MakeWitnessFunction(
                "detection", WitnessFunctionDirection.kPositiveThenNonPositive, self._margin,
                UnrestrictedUpdateEvent(lambda context, event, state: self._update(context, state)))
        else:
            self.DeclarePeriodicUnrestrictedUpdateEvent(period_s, 0.0, self._update)

    def DoGetWitnessFunctions(self, context):
        # Once decided the witness is retired: the Simulator re-asks for the active witnesses
        # after every unrestricted update (the decision is one), so no Python witness call is
        # made for the rest of the run.
        if self._witness is None or self.get_record(context) is not None:
            return []
        return [self._witness]

    def _margin(self, context) -> float:
        """Witness: > 0 until the trigger holds (1 once decided)."""
        if context.get_abstract_state(self._record_index).get_value()[0] is not None:
            return 1.0
        own, peer = self._own.Eval(context), self._peer.Eval(context)
        px, py = peer[0] - own[0], peer[1] - own[1]
        wx, wy = peer[6] - own[6], peer[7] - own[7]
        ww = wx * wx + wy * wy
        t_min = -(px * wx + py * wy) / ww if ww > 0.0 else 0.0
        d_min = math.hypot(px + wx * t_min, py + wy * t_min)
        cfg = self._config
        return max(math.hypot(px, py) - self._range, t_min - cfg.horizon_s,
                   d_min - cfg.collision_distance_m, -t_min)

    def get_record(self, context) -> DecisionRecord | None:
        """The decision stored in ``context`` (None before the decision)."""
        return context.get_abstract_state(self._record_index).get_value()[0]

    def _calc_plan(self, context, output) -> None:
        output.set_value(context.get_abstract_state(self._plan_index).get_value())

    def _observe_peer(self, context, state, t: float):
        peer = self._peer.Eval(context)
        obs = self._obs
        if obs.latency_s > 0.0:  # samples at the check instants; use the one latency_s ago
            hist = tuple(h for h in context.get_abstract_state(self._history_index).get_value()
                         if h[0] >= t - obs.latency_s - 2 * self._period) + ((t, tuple(peer.tolist())),)
            state.get_mutable_abstract_state(self._history_index).set_value(hist)
            old = [h for h in hist if h[0] <= t - obs.latency_s + 1e-9]
            if not old:
                return None
            peer = np.array(old[-1][1])
        p, v = peer[0:2].copy(), peer[6:8].copy()
        if obs.position_noise_std_m > 0.0 or obs.velocity_noise_std_m_s > 0.0:
            rng = np.random.default_rng([obs.seed, round(t / self._period)])
            p += obs.position_noise_std_m * rng.standard_normal(2)
            v += obs.velocity_noise_std_m_s * rng.standard_normal(2)
        return p, v

    def _update(self, context, state):
        if context.get_abstract_state(self._record_index).get_value()[0] is not None:
            return EventStatus.DidNothing()
        t = context.get_time()
        seen = self._observe_peer(context, state, t)
        if seen is None:
            return EventStatus.Succeeded()
        own = self._own.Eval(context)
        p_own, v_own, (p_oth, v_oth) = own[0:2], own[6:8], seen
        sep = float(math.hypot(*(p_oth - p_own)))
        cfg = self._config
        pred = predict_collision(Encounter(p_own, v_own, p_oth, v_oth), horizon_s=cfg.horizon_s,
                                 collision_distance_m=cfg.collision_distance_m)
        if sep > self._range + RANGE_TOLERANCE_M or not bool(pred.predicted):
            return EventStatus.Succeeded()
        inputs = canonical_inputs(p_own, v_own, p_oth, v_oth, config=cfg)
        outputs = np.asarray(self._policy(inputs[None, None, :]), dtype=float)[0, 0]
        rec = plan_own_maneuver(p_own, v_own, p_oth, v_oth, t_now_s=t, outputs=outputs, config=cfg)
        breaks = ()
        if rec["active"]:
            # Anchor the plan's line part on the nominal reference (continuity, see docs).
            nom = self._nominal_eval.reference(t, 0.0)
            dp = np.array(nom[0:2]) - p_own
            dv = np.array(nom[3:5]) - v_own
            b = np.asarray(rec["breaks"], dtype=float)
            coeffs = np.array(rec["coefficients"], dtype=float)
            coeffs[:, 0, :] += dp + dv * (b[:-1, None] - t)
            coeffs[:, 1, :] += dv * np.diff(b)[:, None]
            plan = Plan(self._nominal.version + 1, to_piecewise_polynomial(b, coeffs))
            state.get_mutable_abstract_state(self._plan_index).set_value(plan)
            breaks = tuple(b.tolist())
        record = DecisionRecord(
            time_s=t, active=rec["active"], strategy=rec["strategy"],
            magnitude=rec["magnitude"], role=rec["role"], is_reference=rec["is_reference"],
            inputs=tuple(rec["inputs"]), separation_m=sep, breaks_s=breaks)
        state.get_mutable_abstract_state(self._record_index).set_value((record,))
        return EventStatus.Succeeded()
