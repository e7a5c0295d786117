"""Per-UAV decision system: detect, predict, decide once (or monitor), output the new plan.

Inputs ``"own_state"`` and ``"peer_state"`` (12 each, QuadrotorPlant states); abstract output
``"plan"`` (a :class:`Plan`, the nominal plan until the decision). The trigger, on horizontal
states, is ``separation <= r`` AND a conflict predicted within ``horizon_s``
(``0 < t_min``, ``t_h <= t_H`` and ``d_min < conflict_distance_m``: d_col, plus the vertical
family's ``conflict_margin_m``; t_h is t_min, or for the vertical family the first predicted
entry within the conflict distance, :func:`drake_ca.core.encounter.horizon_time_s`). The first
time it holds, the system asks the policy and :func:`drake_ca.core.maneuvers.plan_own_maneuver`
(the ``vc`` family: :func:`drake_ca.core.vertical_decision.plan_own_vertical_maneuver`), stores
a :class:`DecisionRecord` and the plan (version 1), and never decides again (with the
monitor's ``monitor_confirm_role``, it may take the decision once more before its push). A lateral plan has
2 rows (x, y; the trajectory source adds the cruise altitude); a vertical plan has 3 rows, z
being ``altitude_m`` (the cruise altitude, required for ``vc``) plus the vertical offset
times the bump.

When is it checked (docs/simulation.md): with perfect observation, by a *witness function*
``g = max(sep - r, t_h - t_H, d_min - d_col, -t_min)`` (positive until the trigger holds;
Drake isolates its zero crossing), plus an initialization check at t = 0. Both UAVs compute
``g`` with the same formula from swapped states, which gives bitwise equal values, so both
trigger in the same step at the same instant and take the same decision. Once decided the
witness is retired (no Python witness call for the rest of the run). With noise or
latency, by a periodic check at ``period_s`` (100 Hz: a sampled sensor). 100 Hz events force
an integrator step every 10 ms, which costs 5-8x in speed, hence the witness by default.
``trigger="external"`` declares neither: each sensor report is a *forced* unrestricted update,
run by whoever advances the simulator (``diagram.ExecuteForcedEvents(context, publish=False)``
at each tick; :mod:`drake_ca.sim.campaign` ticks only until every UAV has decided, since
sensing stops mattering then).

Monitor (``ObservationModel.monitor``, the ``vc`` family only; docs/safety.md "Monitor"): a
departure from decide-once, off by default. After the decision the system keeps taking
reports at its period, estimates the peer's current 3-D state, and predicts the separation
between its own current plan (exact) and the peer at its estimated constant velocity until
1 s after the predicted horizontal closest approach. Below d_col + ``monitor_margin_m`` it
escapes (:mod:`drake_ca.core.vertical_escape`): a new plan (version + 1) and a
:class:`DecisionRecord` with ``strategy="escape"`` appended (:meth:`get_records`; the first
record stays :meth:`get_record`). It waits first (a grace) until a cooperating peer pushing at
even the descent push would show 2 x 0.5 m/s, plus the latency and 5 sensor periods; at most
2 escapes; none after the predicted closest approach. It needs reports after the decision:
with ``trigger="periodic"`` they come by themselves, ``"witness"`` refuses the monitor
(``"auto"`` samples periodically when the monitor is on), and with ``"external"`` the caller
must keep running the forced events at each period while :meth:`needs_reports` holds
(:func:`drake_ca.sim.flight.fly` does).

Reuse (docs/campaign.md): the nominal plan, the detection range, the observation model, the
policy and the plan frame are an abstract *parameter* (:class:`DecisionSetup`), so one built
diagram serves many encounters; :meth:`DecisionSystem.SetEncounter` writes them into a context.
``frame_heading_rad`` != 0 says that the own UAV flies in a frame rotated by that heading (its
yaw-aligned frame): the system still works on world-frame states, and rotates the plan it
outputs into the UAV's frame.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (
    EventStatus,
    LeafSystem,
    UnrestrictedUpdateEvent,
    WitnessFunctionDirection,
)

from drake_ca.core.config import EncounterConfig, as_vertical_config
from drake_ca.core.encounter import Encounter, predict_collision
from drake_ca.core.errors import check_range
from drake_ca.core.estimation import kalman_update, predict_update
from drake_ca.core.maneuvers import canonical_inputs
from drake_ca.core.policy import as_batch_policy
from drake_ca.core.rotations import world_to_frame_xy
from drake_ca.core.vertical_decision import check_altitude_band, plan_own_decision
from drake_ca.core.vertical_escape import (
    VERTICAL_SPEED_THRESHOLD_M_S,
)
from drake_ca.systems.decision_state import (
    DecisionRecord,
    DecisionSetup,
    MonitorState,
    Reports,
    plan_trajectory,
)
from drake_ca.systems.monitor import monitor_check
from drake_ca.systems.observation import ObservationModel
from drake_ca.systems.plant import STATE_SIZE
from drake_ca.systems.trajectory import EvaluatorCache, Plan, straight_plan

TRIGGERS = ("auto", "witness", "periodic", "external")
"""Values of ``trigger`` (module docstring)."""

RANGE_TOLERANCE_M = 1e-6
"""Slack of the range test: integrated states differ from the exact lines by ~1e-12 m."""
MONITOR_LAG_PERIODS = 5
"""The monitor's grace after the decision ends this many sensor periods (plus the latency)
after a peer pushing at the descent push would exceed twice the vertical-speed threshold."""


class DecisionSystem(LeafSystem):
    """See the module docstring. ``policy``: batch policy or single-policy callable."""

    def __init__(self, *, nominal_plan: Plan, detection_range_m: float, policy,
                 config: EncounterConfig, observation: ObservationModel | None = None,
                 period_s: float = 0.01, trigger: str = "auto",
                 frame_heading_rad: float = 0.0, altitude_m: float | None = None) -> None:
        super().__init__()
        check_range("detection_range_m", detection_range_m, 0.0, math.inf, low_open=True)
        if config.maneuver_family == "vc":
            if altitude_m is None:
                raise ValueError("altitude_m is required with maneuver_family 'vc' (the cruise altitude of the 3-D plans)")
            check_range("altitude_m", altitude_m, 0.0, math.inf, low_open=True)
            check_altitude_band(config, altitude_m)
        self._altitude_m = None if altitude_m is None else float(altitude_m)
        check_range("period_s", period_s, 0.0, 0.01)
        if not callable(policy):
            raise ValueError(f"policy={policy!r} is not callable")
        if trigger not in TRIGGERS:
            raise ValueError(f"trigger={trigger!r}; use one of {TRIGGERS}")
        self._config, self._period = config, period_s
        # read once: the witness evaluates it at every integrator step before the decision
        self._horizon_s, self._conflict_distance_m = config.horizon_s, config.conflict_distance_m
        self._vertical = config.maneuver_family == "vc"
        observation = observation or ObservationModel()
        setup = DecisionSetup(nominal_plan=nominal_plan, detection_range_m=float(detection_range_m),
                              observation=observation, policy=as_batch_policy(policy),
                              frame_heading_rad=float(frame_heading_rad))
        self._setup_index = self.DeclareAbstractParameter(AbstractValue.Make(setup))
        self._evaluators = EvaluatorCache()
        self._own = self.DeclareVectorInputPort("own_state", STATE_SIZE)
        self._peer = self.DeclareVectorInputPort("peer_state", STATE_SIZE)
        initial = self._output_nominal(setup)
        self._plan_index = self.DeclareAbstractState(AbstractValue.Make(initial))
        self._record_index = self.DeclareAbstractState(AbstractValue.Make((None,)))
        self._history_index = self.DeclareAbstractState(AbstractValue.Make(Reports()))
        # the peer estimate of "predict"/"kalman": (horizontal, vertical) PeerEstimates (None
        # before the first report; the vertical channel only for "vc")
        self._estimate_index = self.DeclareAbstractState(AbstractValue.Make((None, None)))
        self._monitor_index = self.DeclareAbstractState(AbstractValue.Make((None,)))
        self.DeclareAbstractOutputPort(
            "plan", lambda: AbstractValue.Make(initial), self._calc_plan,
            prerequisites_of_calc={self.abstract_state_ticket(self._plan_index)})
        self._witness = None
        self._trigger = trigger
        if trigger == "external":
            self.DeclareForcedUnrestrictedUpdateEvent(self._update)
            return
        self.DeclareInitializationUnrestrictedUpdateEvent(self._update)
        if trigger == "witness" or (trigger == "auto" and observation.perfect and not self._monitors(observation)):
            self._witness = self.MakeWitnessFunction(
                "detection", WitnessFunctionDirection.kPositiveThenNonPositive, self._margin,
                UnrestrictedUpdateEvent(lambda context, event, state: self._update(context, state)))
        else:
            self.DeclarePeriodicUnrestrictedUpdateEvent(period_s, 0.0, self._update)
        self._check_monitor(observation)

    def _monitors(self, observation: ObservationModel) -> bool:
        """Whether the monitor runs (``observation.monitor`` and the vertical family)."""
        return bool(observation.monitor) and self._vertical

    def _check_monitor(self, observation: ObservationModel) -> None:
        if self._witness is not None and self._monitors(observation):
            raise ValueError("monitor=True needs the decision trigger 'periodic' or 'external' "
                             "(a witness trigger takes no reports after the decision)")

    @staticmethod
    def _output_nominal(setup: DecisionSetup) -> Plan:
        """The nominal plan as output (in the own UAV's frame)."""
        if not setup.frame_heading_rad:
            return setup.nominal_plan
        traj = setup.nominal_plan.trajectory
        t0 = traj.start_time()
        p0, v = traj.value(t0)[:, 0], traj.EvalDerivative(t0, 1)[:, 0]
        return straight_plan(p0 - v * t0, v, heading_rad=setup.frame_heading_rad,
                             version=setup.nominal_plan.version)

    @property
    def trigger(self) -> str:
        """The trigger mode given at construction."""
        return self._trigger

    def get_setup(self, context) -> DecisionSetup:
        """The per-encounter settings in ``context``."""
        return context.get_abstract_parameter(self._setup_index).get_value()

    def SetEncounter(self, context, *, nominal_plan: Plan, detection_range_m: float,
                     observation: ObservationModel | None = None, policy=None,
                     frame_heading_rad: float = 0.0) -> None:
        """Write one encounter's settings into this system's ``context`` and reset its state
        (no decision, no report history, the nominal plan as output). ``policy`` None keeps
        the current one. With ``trigger="auto"`` the check mode was fixed at construction."""
        check_range("detection_range_m", detection_range_m, 0.0, math.inf, low_open=True)
        self._check_monitor(observation or ObservationModel())
        old = self.get_setup(context)
        setup = DecisionSetup(
            nominal_plan=nominal_plan, detection_range_m=float(detection_range_m),
            observation=observation or ObservationModel(),
            policy=old.policy if policy is None else as_batch_policy(policy),
            frame_heading_rad=float(frame_heading_rad))
        context.get_mutable_abstract_parameter(self._setup_index).set_value(setup)
        context.get_mutable_abstract_state(self._plan_index).set_value(self._output_nominal(setup))
        context.get_mutable_abstract_state(self._record_index).set_value((None,))
        context.get_mutable_abstract_state(self._history_index).set_value(Reports())
        context.get_mutable_abstract_state(self._estimate_index).set_value((None, None))
        context.get_mutable_abstract_state(self._monitor_index).set_value((None,))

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
        t_h = t_min
        if self._vertical and ww > 0.0 and d_min < self._conflict_distance_m:
            # the vertical family's horizon counts to the entry within the conflict distance
            # (core.encounter.horizon_time_s, here in plain floats: the witness runs every step)
            t_h = max(t_min - math.sqrt(self._conflict_distance_m**2 - d_min**2) / math.sqrt(ww), 0.0)
        return max(math.hypot(px, py) - self.get_setup(context).detection_range_m,
                   t_h - self._horizon_s, d_min - self._conflict_distance_m, -t_min)

    def get_record(self, context) -> DecisionRecord | None:
        """The decision stored in ``context`` (None before the decision)."""
        return context.get_abstract_state(self._record_index).get_value()[0]

    def get_records(self, context) -> tuple:
        """Every record stored in ``context``, in order: the decision, then the monitor's
        escapes (``strategy="escape"``); () before the decision."""
        records = context.get_abstract_state(self._record_index).get_value()
        return () if records[0] is None else tuple(records)

    def needs_reports(self, context) -> bool:
        """Whether the system still uses reports: undecided, or its monitor still running
        (a caller driving ``trigger="external"`` runs the forced events while this holds)."""
        if self.get_record(context) is None:
            return True
        mon = context.get_abstract_state(self._monitor_index).get_value()[0]
        return mon is not None and not mon.done

    def report_stride(self, context, period_s: float) -> int:
        """Sensor periods to the next report this system uses: 1 until it decides (and, with
        ``monitor_confirm_role``, until its role is confirmed), then the monitor's period in
        sensor periods (at least 1)."""
        if self.get_record(context) is None:
            return 1
        mon = context.get_abstract_state(self._monitor_index).get_value()[0]
        if mon is not None and not math.isnan(mon.confirm_s):
            return 1  # every report until the role is confirmed (monitor_confirm_role)
        return max(1, round(self.get_setup(context).observation.monitor_period_s / period_s))

    def _calc_plan(self, context, output) -> None:
        output.set_value(context.get_abstract_state(self._plan_index).get_value())

    def _observe_peer(self, context, state, t: float, obs: ObservationModel):
        """The peer's ``(position, velocity)`` the decision uses at ``t``, or None."""
        if obs.estimator == "none":
            return self._report(context, state, t, obs)[0]
        seen, sample_time = self._report(context, state, t, obs)
        previous, vertical = context.get_abstract_state(self._estimate_index).get_value()
        if seen is not None:
            channels = [(previous, seen[0][0:2], seen[1][0:2])]
            if self._vertical:
                channels.append((vertical, seen[0][2:3], seen[1][2:3]))
            updated = []
            for prior, position, velocity in channels:
                if obs.estimator == "predict":
                    updated.append(predict_update(prior, sample_time_s=sample_time, position=position,
                                                  velocity=velocity))
                else:
                    updated.append(kalman_update(prior, sample_time_s=sample_time, position=position,
                                                 velocity=velocity, position_std_m=obs.position_noise_std_m,
                                                 velocity_std_m_s=obs.velocity_noise_std_m_s))
            previous, vertical = updated[0], updated[1] if self._vertical else None
            state.get_mutable_abstract_state(self._estimate_index).set_value((previous, vertical))
        if previous is None:
            return None
        p, v = previous.at(t)
        if self._vertical:
            pz, vz = vertical.at(t)
            p, v = np.concatenate([p, pz]), np.concatenate([v, vz])
        return p, v

    def _report(self, context, state, t: float, obs: ObservationModel):
        """``(report, sample time)``: the report delivered at ``t`` (None: none) and the time
        its peer state was sampled. The report is 2-D, or 3-D for the vertical family."""
        peer = self._peer.Eval(context)
        sample_time = t
        in_range = True
        if obs.max_range_m < math.inf:
            own = self._own.Eval(context)
            in_range = math.hypot(peer[0] - own[0], peer[1] - own[1]) <= obs.max_range_m
        if obs.latency_s > 0.0:  # samples at the check instants; use the one latency_s ago
            hist = Reports(tuple(h for h in context.get_abstract_state(self._history_index).get_value()
                                  if h[0] >= t - obs.latency_s - 2 * self._period)
                            + ((t, tuple(peer.tolist()), in_range),))
            state.get_mutable_abstract_state(self._history_index).set_value(hist)
            old = [h for h in hist if h[0] <= t - obs.latency_s + 1e-9]
            if not old:
                return None, sample_time
            peer, in_range, sample_time = np.array(old[-1][1]), old[-1][2], old[-1][0]
        if not in_range:
            return None, sample_time
        n = 3 if self._vertical else 2
        p, v = peer[0:n].copy(), peer[6 : 6 + n].copy()
        if any(obs.position_bias_m) or any(obs.velocity_bias_m_s):
            p[0:2] += np.asarray(obs.position_bias_m)
            v[0:2] += np.asarray(obs.velocity_bias_m_s)
        noisy = obs.position_noise_std_m > 0.0 or obs.velocity_noise_std_m_s > 0.0
        if noisy or obs.dropout_probability > 0.0:
            rng = np.random.default_rng([obs.seed, round(t / self._period)])
            if noisy:
                p[0:2] += obs.position_noise_std_m * rng.standard_normal(2)
                v[0:2] += obs.velocity_noise_std_m_s * rng.standard_normal(2)
            if obs.dropout_probability > 0.0 and rng.random() < obs.dropout_probability:
                return None, sample_time
            if noisy and self._vertical:  # after the horizontal draws: those stay bit for bit
                p[2] += obs.position_noise_std_m * rng.standard_normal()
                v[2] += obs.velocity_noise_std_m_s * rng.standard_normal()
        return (p, v), sample_time

    def _update(self, context, state):
        if context.get_abstract_state(self._record_index).get_value()[0] is not None:
            if context.get_abstract_state(self._monitor_index).get_value()[0] is None:
                return EventStatus.DidNothing()
            return self._monitor(context, state)
        t = context.get_time()
        setup = self.get_setup(context)
        seen = self._observe_peer(context, state, t, setup.observation)
        if seen is None:
            return EventStatus.Succeeded()
        own = self._own.Eval(context)
        p_own, v_own, (p_oth, v_oth) = own[0:2], own[6:8], (seen[0][0:2], seen[1][0:2])
        sep = float(math.hypot(*(p_oth - p_own)))
        cfg = self._config
        if sep > setup.detection_range_m + RANGE_TOLERANCE_M:
            return EventStatus.Succeeded()
        pred = predict_collision(Encounter(p_own, v_own, p_oth, v_oth), horizon_s=cfg.horizon_s,
                                 collision_distance_m=cfg.conflict_distance_m, config=cfg)
        if sep > setup.detection_range_m + RANGE_TOLERANCE_M or not bool(pred.predicted):
            return EventStatus.Succeeded()
        self._adopt(state, t, setup, self.plan_decision(setup, t, p_own, v_own, p_oth, v_oth), sep, p_own, v_own)
        return EventStatus.Succeeded()

    def plan_decision(self, setup, t, p_own, v_own, p_oth, v_oth) -> dict:
        """The policy's decision from horizontal own and peer states at ``t`` (not yet adopted)."""
        cfg = self._config
        inputs = canonical_inputs(p_own, v_own, p_oth, v_oth, config=cfg)
        outputs = np.asarray(setup.policy(inputs[None, None, :]), dtype=float)[0, 0]
        return plan_own_decision(p_own, v_own, p_oth, v_oth, t_now_s=t, outputs=outputs, config=cfg)

    def _adopt(self, state, t, setup, rec: dict, sep: float, p_own, v_own, *, confirm: bool = True) -> None:
        """Make ``rec`` the decision: its plan, its record (replacing an earlier one) and, with
        the monitor, a fresh monitor state (``confirm``: its role is still to be confirmed)."""
        cfg = self._config
        breaks, world = (), None
        if rec["active"]:
            # Anchor the plan's line part on the nominal reference (continuity, see docs).
            nom = self._evaluators(setup.nominal_plan).reference(t, 0.0)
            dp = np.array(nom[0:2]) - p_own
            dv = np.array(nom[3:5]) - v_own
            b = np.asarray(rec["breaks"], dtype=float)
            coeffs = np.array(rec["coefficients"], dtype=float)
            coeffs[:, 0, :2] += dp + dv * (b[:-1, None] - t)
            coeffs[:, 1, :2] += dv * np.diff(b)[:, None]
            if coeffs.shape[-1] == 3:  # a vertical plan: z relative to the cruise altitude
                coeffs[:, 0, 2] += self._altitude_m
                world = (b.copy(), coeffs.copy())
            if setup.frame_heading_rad:
                # rotate x-y only (z is the same in every frame about the vertical)
                coeffs[..., :2] = world_to_frame_xy(coeffs[..., :2], setup.frame_heading_rad)
            # newer than the current plan (a confirmed role replaces the decision's plan)
            version = state.get_mutable_abstract_state(self._plan_index).get_value().version
            plan = Plan(version + 1, plan_trajectory(b, coeffs))
            state.get_mutable_abstract_state(self._plan_index).set_value(plan)
            breaks = tuple(b.tolist())
        record = DecisionRecord(
            time_s=t, active=rec["active"], strategy=rec["strategy"],
            magnitude=rec["magnitude"], role=rec["role"], is_reference=rec["is_reference"],
            inputs=tuple(rec["inputs"]), separation_m=sep, breaks_s=breaks)
        state.get_mutable_abstract_state(self._record_index).set_value((record,))
        if self._monitors(setup.observation):
            vcfg = as_vertical_config(cfg)
            grace = (t + cfg.reaction_time_s
                     + 2.0 * VERTICAL_SPEED_THRESHOLD_M_S / (vcfg.descent_push_g * cfg.vehicle.gravity_m_s2)
                     + setup.observation.latency_s + MONITOR_LAG_PERIODS * self._period)
            confirm_s = t + cfg.reaction_time_s if confirm and setup.observation.monitor_confirm_role else math.nan
            state.get_mutable_abstract_state(self._monitor_index).set_value(
                (MonitorState(*(world or (None, None)), grace_s=grace, confirm_s=confirm_s),))

    def confirm_role(self, context, state, t, setup, p_oth, v_mean) -> bool:
        """``monitor_confirm_role``: the decision taken again with the peer's mean reported
        velocity since the decision; adopted (True) if its role differs."""
        own = self._own.Eval(context)
        first = context.get_abstract_state(self._record_index).get_value()[0]
        rec = self.plan_decision(setup, t, own[0:2], own[6:8], p_oth[0:2], v_mean)
        if not (rec["active"] and first.active and rec["role"] != first.role):
            return False
        self._adopt(state, t, setup, rec, float(math.hypot(*(p_oth[0:2] - own[0:2]))), own[0:2], own[6:8],
                    confirm=False)
        return True

    def _monitor(self, context, state):
        """One monitor check after the decision (:func:`drake_ca.systems.monitor.monitor_check`)."""
        return monitor_check(self, context, state)
