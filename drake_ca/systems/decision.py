"""Per-UAV decision system: detect a conflict in the tracks, ask the policy once, output the plan.

Inputs ``"own_state"`` (12, world frame), the abstract ``"tracks"`` (a
:class:`drake_ca.systems.track_estimator.TrackEstimator`'s: each peer's current position and
velocity, or None) and the abstract ``"identities"`` (the sensor's: each peer's broadcast
identity once heard). With the ``broadcast_id`` coordination
(:class:`drake_ca.core.sensing.ProtocolConfig`) the larger identity is the upper role, and a
peer not heard is non-cooperating: the own UAV takes the upper's schedule; with ``observed`` the
family's role rule decides. Abstract outputs ``"plan"`` (a :class:`Plan` in the own UAV's frame: the
nominal plan until the decision) and ``"decision"`` (a :class:`DecisionOutput`: the record and the
world-frame plan, which a :class:`drake_ca.systems.monitor.Monitor` watches). The decision is
family-agnostic: what the policy's outputs mean and how they become a plan is the config's
:class:`drake_ca.core.family.ManeuverFamily`'s.

The trigger, on each peer's horizontal track: ``separation <= r`` AND a conflict predicted
within ``horizon_s`` (``0 < t_min``, ``t_h <= t_H`` and ``d_min < conflict_distance_m``: d_col,
plus the vertical family's ``conflict_margin_m``; t_h is the family's horizon time), with the
protocol's ``alert_reports`` > 1 on that many consecutive checks of the peer's track, unless the
miss predicted now is below d_col itself. The first
time it holds for some peer, the system decides against the *threat*: of the peers for which it
holds, the one with the smallest predicted time to the closest approach ``t_min`` (ties: the
first listed). The policy's outputs for that pair become the family's plan
(:meth:`ManeuverFamily.plan_own`), stored with a :class:`DecisionRecord` (plan version 1), and the
threat's index is kept (:meth:`DecisionSystem.get_threat`; a monitor watches that peer). The
system never decides again: a peer that comes into conflict after the decision is not decided
against (no re-decision; docs/traffic.md measures what that costs); with the hedge's
``displaced_m`` its monitor watches such peers, and a threat off the own altitude or moving
vertically is escaped from rather than met with the pair's roles (:func:`drake_ca.systems.decision_plan.away_decision`). With one peer this is the
two-UAV decision, bit for bit. A lateral plan has 2 rows (x, y; the trajectory source adds the
cruise altitude); a vertical plan 3, z being ``altitude_m`` plus the vertical offset.

With the protocol's ``levels`` (vertical family; :mod:`drake_ca.systems.level_decision`) the
decision at the trigger accounts for the threat's whole conflict cluster: a cluster of two is
the decision above, unchanged; three or more take ordered altitude levels. After it the system
keeps watching the peers outside the cluster and the members not yet checked (a second witness
with perfect sensing) and decides again, from the current state, when one of them becomes a
threat that the current plan does not separate (a new plan version; the records in
:attr:`DecisionOutput.redecisions`); a third witness checks the plan's return to cruise when it
begins, and holds the altitude longer while it is not clear (a new plan version, no record).
Under noise the levels' tests of vertical states allow for the protocol's noise stds
(``level_noise_std_m``): one :class:`~drake_ca.systems.level_decision.LevelDecider` per allowance.

When it checks (docs/simulation.md, :mod:`drake_ca.systems.events`): with perfect sensing, by
a *witness function* ``g = max(sep - r, t_h - t_H, d_min - d_col, -t_min)``, the smallest over
the peers (positive until the trigger holds; Drake isolates its zero crossing) plus an
initialization check; both UAVs compute
``g`` with the same formula from swapped states, which gives bitwise equal values, so they
trigger in the same step. Once decided the witness is retired. Otherwise at the sensor's ticks
(``"periodic"``, or ``"external"``: forced events run by :func:`drake_ca.sim.flight.fly`).

Reuse (docs/campaign.md): the nominal plan, the detection range, the policy and the frame
heading are an abstract *parameter* (:class:`DecisionSetup`), so one built diagram serves many
encounters (:meth:`DecisionSystem.SetEncounter`). ``frame_heading_rad`` != 0 says that the own UAV
flies in a frame rotated by that heading: the system works on world-frame states and rotates the
plan it outputs into the UAV's frame.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (
    EventStatus,
    LeafSystem,
    UnrestrictedUpdateEvent,
    WitnessFunctionDirection,
)

from drake_ca.core.config import EncounterConfig
from drake_ca.core.errors import check_range
from drake_ca.core.family import family_of
from drake_ca.core.policy import as_batch_policy
from drake_ca.core.rotations import world_to_frame_xy
from drake_ca.core.sensing import ProtocolConfig
from drake_ca.core.vertical.other_threats import displaced
from drake_ca.systems.decision_plan import (
    DecisionOutput,
    adopt_decision,
    away_decision,
    plan_decision,
)
from drake_ca.systems.decision_state import DecisionRecord, DecisionSetup, plan_trajectory
from drake_ca.systems.decision_trigger import (
    detection_margin,
    find_threat,
    growth_margin,
    witness_margin,
)
from drake_ca.systems.events import declare_check_events, resolve_trigger
from drake_ca.systems.level_decision import LevelDecider, make_view, record_of
from drake_ca.systems.level_escape import CruiseTolerance
from drake_ca.systems.plant import STATE_SIZE
from drake_ca.systems.trajectory import EvaluatorCache, Plan, straight_plan


class DecisionSystem(LeafSystem):
    """See the module docstring. ``policy``: batch policy or single-policy callable."""

    def __init__(self, *, nominal_plan: Plan, detection_range_m: float, policy,
                 config: EncounterConfig, period_s: float = 0.01, trigger: str = "auto",
                 frame_heading_rad: float = 0.0, altitude_m: float | None = None) -> None:
        super().__init__()
        check_range("detection_range_m", detection_range_m, 0.0, math.inf, low_open=True)
        self._family = family_of(config)
        if self._family.dimensions == 3:
            if altitude_m is None:
                raise ValueError(f"altitude_m is required with maneuver_family {config.maneuver_family!r} "
                                 "(the cruise altitude of the 3-D plans)")
            check_range("altitude_m", altitude_m, 0.0, math.inf, low_open=True)
            self._family.check_altitude(config, altitude_m)
        self._altitude_m = None if altitude_m is None else float(altitude_m)
        check_range("period_s", period_s, 0.0, 0.01)
        if not callable(policy):
            raise ValueError(f"policy={policy!r} is not callable")
        self._trigger = resolve_trigger(trigger, monitor=False)
        self._config, self._period = config, period_s
        # read once: the witness evaluates them at every integrator step before the decision
        self._witness_margin = witness_margin(family=self._family, horizon_s=config.horizon_s,
                                              conflict_distance_m=config.conflict_distance_m)
        setup = DecisionSetup(nominal_plan=nominal_plan, detection_range_m=float(detection_range_m),
                              policy=as_batch_policy(policy), frame_heading_rad=float(frame_heading_rad))
        self._setup_index = self.DeclareAbstractParameter(AbstractValue.Make(setup))
        self._evaluators = EvaluatorCache()
        self._own = self.DeclareVectorInputPort("own_state", STATE_SIZE)
        self._tracks = self.DeclareAbstractInputPort("tracks", AbstractValue.Make((None,)))
        self._identities = self.DeclareAbstractInputPort("identities", AbstractValue.Make((None,)))
        initial = self._output_nominal(setup)
        self._plan_index = self.DeclareAbstractState(AbstractValue.Make(initial))
        self._decision_index = self.DeclareAbstractState(AbstractValue.Make(DecisionOutput()))
        # ProtocolConfig.alert_reports > 1: per sensed peer, the consecutive checks that predicted a conflict
        self._alerts_index = self.DeclareAbstractState(AbstractValue.Make(()))
        self.DeclareAbstractOutputPort(
            "plan", lambda: AbstractValue.Make(initial), self._calc_plan,
            prerequisites_of_calc={self.abstract_state_ticket(self._plan_index)})
        self.DeclareAbstractOutputPort(
            "decision", lambda: AbstractValue.Make(DecisionOutput()), self._calc_decision,
            prerequisites_of_calc={self.abstract_state_ticket(self._decision_index)})
        self._witness = self._new_witness = self._return_witness = None
        self._levels = LevelDecider(config, altitude_m) if self._family.dimensions == 3 else None
        self._deciders = {(0.0, 0.0): self._levels}  # one per noise allowance of the protocol (plain values)
        declare_check_events(self, self._trigger, self._update, period_s)
        if self._trigger == "witness":
            self._witness = self.MakeWitnessFunction(
                "detection", WitnessFunctionDirection.kPositiveThenNonPositive, self._margin,
                UnrestrictedUpdateEvent(lambda context, event, state: self._update(context, state)))
            self._new_witness = self.MakeWitnessFunction(
                "new threat", WitnessFunctionDirection.kPositiveThenNonPositive, self._new_margin,
                UnrestrictedUpdateEvent(lambda context, event, state: self._update(context, state)))
            self._return_witness = self.MakeWitnessFunction(
                "return", WitnessFunctionDirection.kPositiveThenNonPositive, self._return_margin,
                UnrestrictedUpdateEvent(lambda context, event, state: self._check_return(context, state)))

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
        """The check mode (``"auto"`` resolved at construction)."""
        return self._trigger

    @property
    def config(self) -> EncounterConfig:
        return self._config

    @property
    def evaluators(self) -> EvaluatorCache:
        """Its compiled plans (its monitor shares them: both evaluate the nominal plan)."""
        return self._evaluators

    @property
    def altitude_m(self) -> float | None:
        """The cruise altitude of 3-D plans (None for the lateral families)."""
        return self._altitude_m

    def get_setup(self, context) -> DecisionSetup:
        """The per-encounter settings in ``context``."""
        return context.get_abstract_parameter(self._setup_index).get_value()

    def SetEncounter(self, context, *, nominal_plan: Plan, detection_range_m: float, policy=None,
                     frame_heading_rad: float = 0.0, protocol: ProtocolConfig | None = None) -> None:
        """Write one encounter's settings into ``context`` and reset the state (no decision, the
        nominal plan as output). ``policy`` None keeps the current one; ``protocol`` None: the split."""
        check_range("detection_range_m", detection_range_m, 0.0, math.inf, low_open=True)
        if protocol is not None and protocol.levels and self._levels is None:
            raise ValueError(f"levels=True needs the vertical family, not {self._config.maneuver_family!r}")
        if protocol is not None and protocol.alert_reports > 1 and self._trigger == "witness":
            raise ValueError(f"alert_reports={protocol.alert_reports} needs the decision trigger 'periodic' or "
                             "'external' (it counts the sensor's checks; a witness has none)")
        old = self.get_setup(context)
        setup = DecisionSetup(
            nominal_plan=nominal_plan, detection_range_m=float(detection_range_m),
            policy=old.policy if policy is None else as_batch_policy(policy),
            frame_heading_rad=float(frame_heading_rad), protocol=protocol or ProtocolConfig())
        context.get_mutable_abstract_parameter(self._setup_index).set_value(setup)
        context.get_mutable_abstract_state(self._plan_index).set_value(self._output_nominal(setup))
        context.get_mutable_abstract_state(self._decision_index).set_value(DecisionOutput())
        context.get_mutable_abstract_state(self._alerts_index).set_value(())

    def DoGetWitnessFunctions(self, context):
        # Once decided the witness is retired: the Simulator re-asks for the active witnesses
        # after every unrestricted update (the decision is one). With levels the witness of the
        # cluster's growth takes over while some peer is outside the cluster.
        if self._witness is None:
            return []
        if self.get_record(context) is None:
            return [self._witness]
        active = [self._new_witness] if self._watching(context) else []
        # the return is checked among two or more peers (with one, the pair's conflict is past:
        # a two-UAV flight stays the one without the levels, bit for bit)
        if self._levels is not None and self.get_setup(context).protocol.levels and len(self._tracks.Eval(context)) > 1:
            out = context.get_abstract_state(self._decision_index).get_value()
            start = self._levels.return_start(out.breaks_s, out.coefficients)
            if start is not None and start > context.get_time():
                active.append(self._return_witness)
        return active

    def _return_margin(self, context) -> float:
        """Witness of the return's start: the time to it (1 without a return)."""
        out = context.get_abstract_state(self._decision_index).get_value()
        start = self._levels.return_start(out.breaks_s, out.coefficients)
        return 1.0 if start is None else start - context.get_time()

    def _check_return(self, context, state):
        """``levels``, at the return's start: hold longer if it is not clear (module docstring)."""
        setup, out = self.get_setup(context), context.get_abstract_state(self._decision_index).get_value()
        t = context.get_time()
        nom = self._evaluators(setup.nominal_plan).reference(t, 0.0)
        res = self._levels_of(setup).wait_to_return(t, make_view(self._own.Eval(context), self._tracks.Eval(context)),
                                          breaks_s=out.breaks_s, coefficients=out.coefficients,
                                          p_line=np.array(nom[0:2]), v_line=np.array(nom[3:5]),
                                          climb_band_m=setup.protocol.level_climb_band_m)
        if res is None:
            return EventStatus.DidNothing()
        version = context.get_abstract_state(self._plan_index).get_value().version + 1
        self._adopt(state, setup, {"breaks": res[0], "coefficients": res[1], "cluster": out.cluster,
                                   "checked": out.checked}, out, version=version)
        return EventStatus.Succeeded()

    def _levels_of(self, setup: DecisionSetup) -> LevelDecider:
        """The levels' decider for the protocol's noise allowance (its tolerances, once per value)."""
        key = (setup.protocol.level_noise_std_m, setup.protocol.level_noise_std_m_s)
        if key not in self._deciders:
            self._deciders[key] = LevelDecider(self._config, self._altitude_m, CruiseTolerance.for_noise(*key))
        return self._deciders[key]

    def _watching(self, context) -> bool:
        """``levels``, decided, and some sensed peer outside the cluster or not yet checked."""
        if not self.get_setup(context).protocol.levels:
            return False
        out = context.get_abstract_state(self._decision_index).get_value()
        return len(out.cluster) < len(self._tracks.Eval(context)) or not set(out.cluster) <= set(out.checked)

    def _new_margin(self, context) -> float:
        """Witness of the cluster's growth (:func:`~drake_ca.systems.decision_trigger.growth_margin`)."""
        out = context.get_abstract_state(self._decision_index).get_value()
        return growth_margin(self._own.Eval(context).tolist(), self._tracks.Eval(context), out.cluster, out.checked,
                             self.get_setup(context).detection_range_m, self._witness_margin)

    def _margin(self, context) -> float:
        """Witness: > 0 until the trigger holds for some peer (1 once decided, or no track)."""
        if self.get_record(context) is not None:
            return 1.0
        return detection_margin(self._own.Eval(context), self._tracks.Eval(context),
                                self.get_setup(context).detection_range_m, self._witness_margin)

    def protocol_roles(self, context, protocol: ProtocolConfig, peer: int = 0) -> dict:
        """The family's protocol arguments against sensed peer ``peer``: the hedge level and, with
        ``broadcast_id``, the role the identities order (a peer not heard: the upper's, alone)."""
        upper = None
        if protocol.coordination == "broadcast_id":
            heard = self._identities.Eval(context)[peer]
            upper = True if heard is None else protocol.identity > heard
        three = {"middle_push_g": protocol.middle_push_g, "wrap_deg": protocol.wrap_deg} if protocol.three_levels else {}
        band = {"climb_band_m": protocol.climb_band_m} if protocol.climb_band_m else {}
        return {"upper": upper, "hedge_push_g": protocol.hedge_push_g, **three, **band}

    def get_record(self, context) -> DecisionRecord | None:
        """The decision stored in ``context`` (None before the decision)."""
        return context.get_abstract_state(self._decision_index).get_value().record

    def get_redecisions(self, context) -> tuple:
        """The records of the decisions taken again (the levels protocol; () without)."""
        return context.get_abstract_state(self._decision_index).get_value().redecisions

    def get_threat(self, context) -> int | None:
        """The index, in the sensed peers, of the peer decided against (None before the decision)."""
        out = context.get_abstract_state(self._decision_index).get_value()
        return None if out.record is None else out.peer

    def needs_reports(self, context) -> bool:
        """Whether the system still uses reports: until it has decided (with ``levels``, while
        some sensed peer is outside the cluster)."""
        return self.get_record(context) is None or self._watching(context)

    def _calc_plan(self, context, output) -> None:
        output.set_value(context.get_abstract_state(self._plan_index).get_value())

    def _calc_decision(self, context, output) -> None:
        output.set_value(context.get_abstract_state(self._decision_index).get_value())

    def _update(self, context, state):
        if self.get_record(context) is not None:
            if self.get_setup(context).protocol.levels:
                return self._redecide(context, state)
            return EventStatus.DidNothing()
        threat, alerts = self._threat(context)
        if alerts is not None:
            state.get_mutable_abstract_state(self._alerts_index).set_value(alerts)
        if threat is None:
            return EventStatus.Succeeded()
        peer, sep, p_oth, v_oth = threat
        t = context.get_time()
        setup = self.get_setup(context)
        own = self._own.Eval(context)
        p_own, v_own = own[0:2], own[6:8]
        cluster = (peer,)
        if setup.protocol.levels:
            nom = self._evaluators(setup.nominal_plan).reference(t, 0.0)
            res = self._levels_of(setup).decide(t, make_view(own, self._tracks.Eval(context)), threat=peer,
                                      p_line=np.array(nom[0:2]), v_line=np.array(nom[3:5]),
                                      climb_band_m=setup.protocol.level_climb_band_m,
                                      detection_range_m=setup.detection_range_m)
            if res is not None:
                self._adopt(state, setup, res, DecisionOutput(record_of(res, t, sep), peer=peer), version=1)
                return EventStatus.Succeeded()
        track = self._tracks.Eval(context)[peer] if setup.protocol.displaced_m else None
        if track is not None and displaced(own, track, setup.protocol.displaced_m):
            plan, out = away_decision(t, sep, own, track, peer, setup=setup, evaluators=self._evaluators,
                                      config=self._config, altitude_m=self._altitude_m)
        else:
            rec = plan_decision(self._family, self._config, setup.policy, t, p_own, v_own, p_oth, v_oth,
                                **self.protocol_roles(context, setup.protocol, peer))
            plan, out = adopt_decision(rec, t, sep, p_own, v_own, setup=setup, evaluators=self._evaluators,
                                       altitude_m=self._altitude_m, version=1, peer=peer)
            if setup.protocol.levels:
                out = replace(out, cluster=cluster, checked=cluster)
        if plan is not None:
            state.get_mutable_abstract_state(self._plan_index).set_value(plan)
        state.get_mutable_abstract_state(self._decision_index).set_value(out)
        return EventStatus.Succeeded()

    def _adopt(self, state, setup: DecisionSetup, res: dict, out: DecisionOutput, *, version: int) -> None:
        """Adopt a levels decision ``res`` (:class:`drake_ca.systems.level_decision.LevelDecider`'s:
        world breaks and coefficients, its cluster) with ``out``'s records."""
        breaks, world = np.asarray(res["breaks"], dtype=float), np.asarray(res["coefficients"], dtype=float)
        coeffs = world.copy()
        if setup.frame_heading_rad:
            coeffs[..., :2] = world_to_frame_xy(coeffs[..., :2], setup.frame_heading_rad)
        state.get_mutable_abstract_state(self._plan_index).set_value(Plan(version, plan_trajectory(breaks, coeffs)))
        state.get_mutable_abstract_state(self._decision_index).set_value(
            replace(out, breaks_s=breaks, coefficients=world, cluster=tuple(res["cluster"]),
                    checked=tuple(res.get("checked", res["cluster"]))))

    def _redecide(self, context, state):
        """``levels``, after the decision: the cluster's growth (module docstring)."""
        setup, out = self.get_setup(context), context.get_abstract_state(self._decision_index).get_value()
        own, tracks = self._own.Eval(context), self._tracks.Eval(context)
        t = context.get_time()
        nom = self._evaluators(setup.nominal_plan).reference(t, 0.0)
        res = self._levels_of(setup).redecide(t, make_view(own, tracks), cluster=out.cluster, checked=out.checked,
                                    breaks_s=out.breaks_s,
                                    coefficients=out.coefficients, p_line=np.array(nom[0:2]),
                                    v_line=np.array(nom[3:5]), climb_band_m=setup.protocol.level_climb_band_m,
                                    detection_range_m=setup.detection_range_m)
        if res is None:
            return EventStatus.DidNothing()
        if "strategy" not in res:  # the newcomers join; the current plan keeps them clear
            state.get_mutable_abstract_state(self._decision_index).set_value(
                replace(out, cluster=res["cluster"], checked=res["checked"]))
            return EventStatus.Succeeded()
        threat = res["threat"]
        p_own, v_own = own[0:2], own[6:8]
        p_oth, v_oth = tracks[threat][0][0:2], tracks[threat][1][0:2]
        sep = float(math.hypot(*(p_oth - p_own)))
        version = context.get_abstract_state(self._plan_index).get_value().version + 1
        if res["strategy"] is not None:
            self._adopt(state, setup, res, replace(out, redecisions=out.redecisions + (record_of(res, t, sep),)),
                        version=version)
            return EventStatus.Succeeded()
        rec = plan_decision(self._family, self._config, setup.policy, t, p_own, v_own, p_oth, v_oth,
                            **self.protocol_roles(context, setup.protocol, threat))
        plan, again = adopt_decision(rec, t, sep, p_own, v_own, setup=setup, evaluators=self._evaluators,
                                     altitude_m=self._altitude_m, version=version, peer=threat)
        new_out = replace(out, cluster=res["cluster"], checked=res["checked"],
                          redecisions=out.redecisions + (again.record,))
        if plan is not None:
            state.get_mutable_abstract_state(self._plan_index).set_value(plan)
            new_out = replace(new_out, breaks_s=again.breaks_s, coefficients=again.coefficients)
        state.get_mutable_abstract_state(self._decision_index).set_value(new_out)
        return EventStatus.Succeeded()

    def _threat(self, context):
        """:func:`drake_ca.systems.decision_trigger.find_threat` on the current tracks."""
        setup = self.get_setup(context)
        need = setup.protocol.alert_reports
        return find_threat(self._own.Eval(context), self._tracks.Eval(context),
                           detection_range_m=setup.detection_range_m, config=self._config, alert_reports=need,
                           alerts=context.get_abstract_state(self._alerts_index).get_value() if need > 1 else ())


__all__ = ["DecisionOutput", "DecisionSystem", "adopt_decision", "plan_decision"]
