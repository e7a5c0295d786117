"""The monitor of one UAV after its vertical decision (:class:`Monitor`; docs/safety.md "Monitor").

Inputs ``"own_state"`` (12, world frame), the abstract ``"tracks"`` (the estimator's; it watches
the track of the peer decided against, :attr:`DecisionOutput.peer`), and the
decision system's abstract ``"decision"`` (its record and world plan) and ``"decision_plan"``
(its plan in the own frame). Abstract output ``"plan"``: the decision's plan until the monitor
escapes, then its own newer plan. The rule it applies at each check is
:func:`drake_ca.core.vertical.monitor_rule.check`; this system holds its memory (abstract state), its
records (``strategy="escape"`` or ``"hold"``) and its settings (a per-encounter abstract
parameter, :class:`MonitorSetup`). A UAV without a monitor connects its decision's plan to its
trajectory source directly: that is the paper's decide-once.

It starts at its first check after the decision. With ``confirm_role`` and observed roles it may
take the decision again before the push (the policy's answer to the mean reported peer velocity)
and replace it (:meth:`Monitor.get_confirmed`). With the protocol's ``other_threats`` (the hedge in
traffic) it also checks every other sensed peer inside the detection range, for the rest of the
flight (:func:`drake_ca.core.vertical.other_threats.check_other`), and an ``"away"`` decision's
threat is checked as one of those.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import EventStatus, LeafSystem

from drake_ca.core.config import EncounterConfig, as_vertical_config
from drake_ca.core.family import family_of
from drake_ca.core.policy import as_batch_policy
from drake_ca.core.rotations import world_to_frame_xy
from drake_ca.core.sensing import MonitorConfig
from drake_ca.core.vertical.hedge_resolution import resolve_hedge
from drake_ca.core.vertical.monitor_rule import check, confirm_due, initial_state
from drake_ca.core.vertical.other_threats import check_other, first_sight
from drake_ca.systems.decision_plan import DecisionOutput, adopt_decision, plan_decision
from drake_ca.systems.decision_state import DecisionRecord, DecisionSetup, Shared, plan_trajectory
from drake_ca.systems.events import declare_check_events
from drake_ca.systems.plant import STATE_SIZE
from drake_ca.systems.trajectory import EvaluatorCache, Plan, straight_plan


@dataclass(frozen=True)
class MonitorSetup:
    """The per-encounter settings of a :class:`Monitor`."""

    monitor: MonitorConfig | None
    """None: this encounter is decide-once (the monitor passes the decision's plan through)."""
    decision: DecisionSetup
    """The decision's setup (nominal plan, policy, frame heading): the escapes keep to its line."""
    latency_s: float = 0.0
    """The UAV's sensor latency (the grace waits for it)."""

    def __deepcopy__(self, memo) -> MonitorSetup:
        return self


class Monitor(LeafSystem):
    """See the module docstring (``config`` a vertical config; ``period_s`` the sensor period;
    ``evaluators`` the compiled plans to share, its decision's: None, its own)."""

    def __init__(self, *, config: EncounterConfig, altitude_m: float, period_s: float = 0.01,
                 trigger: str = "external", evaluators: EvaluatorCache | None = None) -> None:
        super().__init__()
        if not family_of(config).monitors:
            raise ValueError(f"maneuver_family={config.maneuver_family!r} has no monitor")
        self._config, self._cfg = config, as_vertical_config(config)
        self._family, self._altitude_m, self._period = family_of(config), float(altitude_m), float(period_s)
        self._evaluators = EvaluatorCache() if evaluators is None else evaluators
        nominal = straight_plan(np.zeros(2), np.array([config.speed_m_s, 0.0]))
        setup = MonitorSetup(MonitorConfig(), DecisionSetup(nominal_plan=nominal, detection_range_m=1.0,
                                                            policy=None))
        self._setup_index = self.DeclareAbstractParameter(AbstractValue.Make(setup))
        self._own = self.DeclareVectorInputPort("own_state", STATE_SIZE)
        self._tracks = self.DeclareAbstractInputPort("tracks", AbstractValue.Make((None,)))
        self._decision = self.DeclareAbstractInputPort("decision", AbstractValue.Make(DecisionOutput()))
        self._decision_plan = self.DeclareAbstractInputPort("decision_plan", AbstractValue.Make(nominal))
        # (memory or None before the first check after the decision, own records, own plan or
        # None, the confirmed decision or None)
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(Shared((None, (), None, None))))
        self.DeclareAbstractOutputPort(
            "plan", lambda: AbstractValue.Make(nominal), self._calc_plan,
            prerequisites_of_calc={self.abstract_state_ticket(self._state_index),
                                   self.input_port_ticket(self._decision_plan.get_index())})
        declare_check_events(self, trigger, self._update, period_s)

    def get_setup(self, context) -> MonitorSetup:
        return context.get_abstract_parameter(self._setup_index).get_value()

    def SetEncounter(self, context, *, monitor: MonitorConfig | None, decision: DecisionSetup, latency_s: float) -> None:
        """Write one encounter's settings into ``context`` and forget everything watched."""
        if monitor is not None and not isinstance(monitor, MonitorConfig):
            raise ValueError(f"monitor={monitor!r} must be a MonitorConfig or None")
        context.get_mutable_abstract_parameter(self._setup_index).set_value(
            MonitorSetup(monitor, decision, float(latency_s)))
        context.get_mutable_abstract_state(self._state_index).set_value(Shared((None, (), None, None)))

    def _state(self, context) -> tuple:
        return context.get_abstract_state(self._state_index).get_value()

    def get_records(self, context) -> tuple:
        """The monitor's own records (escapes and holds), in order."""
        return self._state(context)[1]

    def get_confirmed(self, context) -> DecisionRecord | None:
        """``confirm_role``: the decision taken again that replaced the decision's (None: none)."""
        return self._state(context)[3]

    def needs_reports(self, context) -> bool:
        """Decided and not done (a caller driving ``trigger="external"`` ticks while this holds)."""
        mon = self._state(context)[0]
        if self.get_setup(context).monitor is None:
            return False
        if mon is None:
            return self._decision.Eval(context).record is not None
        return not mon.done or self.get_setup(context).decision.protocol.other_threats

    def report_stride(self, context, period_s: float) -> int:
        """Sensor periods to the next report the monitor uses: 1 while a role confirmation or the
        hedge's resolution is pending, else its period in sensor periods (at least 1)."""
        mon = self._state(context)[0]
        setup = self.get_setup(context)
        if setup.monitor is None:
            return 1
        hedging = setup.decision.protocol.hedges and (mon is None or mon.hedge_pending != 0)
        pending = hedging or (setup.monitor.confirm_role if mon is None else not math.isnan(mon.confirm_s))
        return 1 if pending else max(1, round(setup.monitor.period_s / period_s))

    def _calc_plan(self, context, output) -> None:
        own = self._state(context)[2]
        output.set_value(own if own is not None else self._decision_plan.Eval(context))

    def _plan_version(self, context) -> int:
        own = self._state(context)[2]
        return (own if own is not None else self._decision_plan.Eval(context)).version

    def _store(self, state, old: tuple, *value) -> None:
        """Write the memory ``value`` unless every part is the one ``old`` holds: a write
        invalidates the plan output and all that depends on it, for nothing when unchanged."""
        if any(a is not b for a, b in zip(old, value, strict=True)):
            state.get_mutable_abstract_state(self._state_index).set_value(Shared(value))

    def _update(self, context, state):
        setup = self.get_setup(context)
        if setup.monitor is None:
            return EventStatus.DidNothing()
        decision = self._decision.Eval(context)
        if decision.record is None:
            return EventStatus.DidNothing()
        old = self._state(context)
        mon, records, plan, confirmed = old
        protocol = setup.decision.protocol
        if mon is None:  # the first check after the decision
            rec = decision.record
            # only an observed role is the role rule's to confirm: broadcast identities (or a peer
            # not heard, resolved alone) set it without noise to average
            mon = initial_state(rec.time_s, decision.breaks_s, decision.coefficients,
                                config=self._cfg, monitor=setup.monitor, latency_s=setup.latency_s,
                                period_s=self._period, confirm=protocol.coordination == "observed",
                                hedge=int(rec.role) if protocol.hedges and rec.active and rec.strategy != "away" else 0)
        elif mon.done and not protocol.other_threats:
            return EventStatus.DidNothing()
        tracks = self._tracks.Eval(context)
        if protocol.other_threats:
            mon = first_sight(mon, self._own.Eval(context), tracks, decided=decision.peer,
                              range_m=setup.decision.detection_range_m, config=self._cfg,
                              displaced_m=protocol.displaced_m)
        if decision.record.strategy == "away":  # a displaced threat is one of the others (displaced_m)
            return self._others(context, state, setup, old, decision, tracks, mon, with_threat=True)
        if mon.done:  # done with the threat decided against: only the other peers are watched
            return self._others(context, state, setup, old, decision, tracks, mon)
        track = tracks[decision.peer]  # the threat decided against
        if track is None:
            self._store(state, old, mon, records, plan, confirmed)
            return EventStatus.Succeeded()
        p_oth, v_oth = track
        t = context.get_time()
        own = self._own.Eval(context)
        if not math.isnan(mon.confirm_s):
            mon, due = confirm_due(mon, t, v_oth)
            if due:
                adopted = self._confirm(context, t, setup, decision.record if confirmed is None else confirmed,
                                        own, p_oth, np.array(mon.velocity_sum) / mon.reports)
                if adopted is not None:
                    new_plan, new_mon, confirmed = adopted
                    self._store(state, old, new_mon, records, new_plan, confirmed)
                    return EventStatus.Succeeded()
                mon = replace(mon, confirm_s=math.nan)
            self._store(state, old, mon, records, plan, confirmed)
            return EventStatus.Succeeded()
        nom = self._evaluators(setup.decision.nominal_plan).reference(t, 0.0)
        first = (decision.record if confirmed is None else confirmed,)
        line = dict(t=t, p_line=np.array(nom[0:2]), v_line=np.array(nom[3:5]), p_oth=p_oth, v_oth=v_oth,
                    own_p=own[0:2], own_v=own[6:8], config=self._cfg, altitude_m=self._altitude_m,
                    climb_band_m=protocol.climb_band_m)
        if mon.hedge_pending:
            levels = {"top": self._cfg.max_push_g, "bottom": protocol.hedge_push_g,
                      **({"middle": protocol.middle_push_g} if protocol.three_levels else {})}
            action = resolve_hedge(mon, first[0].time_s, levels=levels,
                                   agreed_roles=protocol.coordination == "broadcast_id",
                                   latency_s=setup.latency_s,
                                   wrap_deg=protocol.wrap_deg if protocol.three_levels else None, **line)
            if action is None:  # not yet told apart: nothing else happens before the resolution
                self._store(state, old, mon, records, plan, confirmed)
                return EventStatus.Succeeded()
        else:
            action = check(mon, first + records, monitor=setup.monitor, **line)
        if action.escape is None and protocol.other_threats:
            return self._others(context, state, setup, old, decision, tracks, action.state)
        if action.escape is not None:
            plan = self._own_plan(context, setup, action)
            records = records + (DecisionRecord(**action.record),)
        self._store(state, old, action.state, records, plan, confirmed)
        return EventStatus.Succeeded()

    def _own_plan(self, context, setup: MonitorSetup, action) -> Plan:
        """An action's escape (or hold) as the next plan version, in the own frame."""
        c = action.coefficients.copy()
        if setup.decision.frame_heading_rad:
            c[..., :2] = world_to_frame_xy(c[..., :2], setup.decision.frame_heading_rad)
        return Plan(self._plan_version(context) + 1, plan_trajectory(action.escape.breaks_s, c))

    def _others(self, context, state, setup: MonitorSetup, old: tuple, decision, tracks, mon,
                with_threat: bool = False):
        """``ProtocolConfig.other_threats``: the check against every other sensed peer inside the
        detection range (``with_threat``: and the threat decided against), nearest first; the first
        escape is adopted (``mon``: the memory after this tick's other checks)."""
        records, plan, confirmed = old[1:]
        t, own = context.get_time(), self._own.Eval(context)
        nom = self._evaluators(setup.decision.nominal_plan).reference(t, 0.0)
        p_line, v_line = np.array(nom[0:2]), np.array(nom[3:5])
        near = []
        for k, track in enumerate(tracks):
            if (with_threat or k != decision.peer) and track is not None:
                d = float(math.hypot(track[0][0] - own[0], track[0][1] - own[1]))
                if d <= setup.decision.detection_range_m:
                    near.append((d, k))
        modes = dict(mon.first_modes)
        for _, k in sorted(near):
            p_oth, v_oth = tracks[k]
            mode = True if k == decision.peer else modes.get(k)  # an away decision's threat is displaced
            action = check_other(mon, t=t, p_line=p_line, v_line=v_line, p_oth=p_oth, v_oth=v_oth,
                                 own_state=own, config=self._cfg, monitor=setup.monitor, altitude_m=self._altitude_m,
                                 displaced_m=setup.decision.protocol.displaced_m,
                                 climb_band_m=setup.decision.protocol.climb_band_m, mode=mode)
            if action is not None:
                self._store(state, old, action.state, records + (DecisionRecord(**action.record),),
                            self._own_plan(context, setup, action), confirmed)
                return EventStatus.Succeeded()
        self._store(state, old, mon, records, plan, confirmed)
        return EventStatus.Succeeded()

    def _confirm(self, context, t, setup: MonitorSetup, first: DecisionRecord, own, p_oth, v_mean):
        """The decision taken again with the mean reported velocity; ``(plan, memory, record)`` if
        its role differs (a new plan, whose push starts a reaction time after now), else None."""
        policy = as_batch_policy(setup.decision.policy)
        rec = plan_decision(self._family, self._config, policy, t, own[0:2], own[6:8], p_oth[0:2], v_mean)
        if not (rec["active"] and first.active and rec["role"] != first.role):
            return None
        sep = float(math.hypot(*(p_oth[0:2] - own[0:2])))
        plan, out = adopt_decision(rec, t, sep, own[0:2], own[6:8], setup=setup.decision,
                                   evaluators=self._evaluators, altitude_m=self._altitude_m,
                                   version=self._plan_version(context) + 1)
        mon = initial_state(t, out.breaks_s, out.coefficients, config=self._cfg, monitor=setup.monitor,
                            latency_s=setup.latency_s, period_s=self._period, confirm=False)
        return plan, mon, out.record


__all__ = ["Monitor", "MonitorSetup"]
