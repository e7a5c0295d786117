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
plus the vertical family's ``conflict_margin_m``; t_h is the family's horizon time). The first
time it holds for some peer, the system decides against the *threat*: of the peers for which it
holds, the one with the smallest predicted time to the closest approach ``t_min`` (ties: the
first listed). The policy's outputs for that pair become the family's plan
(:meth:`ManeuverFamily.plan_own`), stored with a :class:`DecisionRecord` (plan version 1), and the
threat's index is kept (:meth:`DecisionSystem.get_threat`; a monitor watches that peer). The
system never decides again: a peer that comes into conflict after the decision is not decided
against (no re-decision; docs/traffic.md measures what that costs). With one peer this is the
two-UAV decision, bit for bit. A lateral plan has 2 rows (x, y; the trajectory source adds the
cruise altitude); a vertical plan 3, z being ``altitude_m`` plus the vertical offset.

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
from drake_ca.core.family import family_of
from drake_ca.core.maneuvers import canonical_inputs
from drake_ca.core.policy import as_batch_policy
from drake_ca.core.rotations import world_to_frame_xy
from drake_ca.core.sensing import ProtocolConfig
from drake_ca.systems.decision_state import DecisionRecord, DecisionSetup, plan_trajectory
from drake_ca.systems.events import declare_check_events, resolve_trigger
from drake_ca.systems.plant import STATE_SIZE
from drake_ca.systems.trajectory import EvaluatorCache, Plan, straight_plan

RANGE_TOLERANCE_M = 1e-6
"""Slack of the range test: integrated states differ from the exact lines by ~1e-12 m."""


@dataclass(frozen=True)
class DecisionOutput:
    """What a decision system has decided: its record (None before) and, when active, its plan
    in the world frame (normalised coefficients ``(S, 8, d)`` with absolute z for 3 rows)."""

    record: DecisionRecord | None = None
    breaks_s: np.ndarray | None = None
    coefficients: np.ndarray | None = None
    peer: int = 0
    """The index (in the UAV's sensed peers) of the threat it decided against."""

    def __deepcopy__(self, memo) -> DecisionOutput:
        return self  # immutable by convention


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
        self._horizon_s, self._conflict_distance_m = config.horizon_s, config.conflict_distance_m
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
        self.DeclareAbstractOutputPort(
            "plan", lambda: AbstractValue.Make(initial), self._calc_plan,
            prerequisites_of_calc={self.abstract_state_ticket(self._plan_index)})
        self.DeclareAbstractOutputPort(
            "decision", lambda: AbstractValue.Make(DecisionOutput()), self._calc_decision,
            prerequisites_of_calc={self.abstract_state_ticket(self._decision_index)})
        self._witness = None
        declare_check_events(self, self._trigger, self._update, period_s)
        if self._trigger == "witness":
            self._witness = self.MakeWitnessFunction(
                "detection", WitnessFunctionDirection.kPositiveThenNonPositive, self._margin,
                UnrestrictedUpdateEvent(lambda context, event, state: self._update(context, state)))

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
        old = self.get_setup(context)
        setup = DecisionSetup(
            nominal_plan=nominal_plan, detection_range_m=float(detection_range_m),
            policy=old.policy if policy is None else as_batch_policy(policy),
            frame_heading_rad=float(frame_heading_rad), protocol=protocol or ProtocolConfig())
        context.get_mutable_abstract_parameter(self._setup_index).set_value(setup)
        context.get_mutable_abstract_state(self._plan_index).set_value(self._output_nominal(setup))
        context.get_mutable_abstract_state(self._decision_index).set_value(DecisionOutput())

    def DoGetWitnessFunctions(self, context):
        # Once decided the witness is retired: the Simulator re-asks for the active witnesses
        # after every unrestricted update (the decision is one).
        if self._witness is None or self.get_record(context) is not None:
            return []
        return [self._witness]

    def _margin(self, context) -> float:
        """Witness: > 0 until the trigger holds for some peer (1 once decided, or no track)."""
        if self.get_record(context) is not None:
            return 1.0
        g = None
        own, r = None, self.get_setup(context).detection_range_m
        for track in self._tracks.Eval(context):
            if track is None:
                continue
            if own is None:
                own = self._own.Eval(context)
            g_peer = self._peer_margin(own, track, r)
            g = g_peer if g is None else min(g, g_peer)
        return 1.0 if g is None else g

    def _peer_margin(self, own, track, detection_range_m: float) -> float:
        """The witness of one peer's track (module docstring)."""
        (p, v) = track
        px, py = p[0] - own[0], p[1] - own[1]
        wx, wy = v[0] - own[6], v[1] - own[7]
        ww = wx * wx + wy * wy
        t_min = -(px * wx + py * wy) / ww if ww > 0.0 else 0.0
        d_min = math.hypot(px + wx * t_min, py + wy * t_min)
        t_h = self._family.horizon_time_s(t_min, d_min, ww, self._conflict_distance_m)
        return max(math.hypot(px, py) - detection_range_m,
                   t_h - self._horizon_s, d_min - self._conflict_distance_m, -t_min)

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

    def get_threat(self, context) -> int | None:
        """The index, in the sensed peers, of the peer decided against (None before the decision)."""
        out = context.get_abstract_state(self._decision_index).get_value()
        return None if out.record is None else out.peer

    def needs_reports(self, context) -> bool:
        """Whether the system still uses reports: until it has decided."""
        return self.get_record(context) is None

    def _calc_plan(self, context, output) -> None:
        output.set_value(context.get_abstract_state(self._plan_index).get_value())

    def _calc_decision(self, context, output) -> None:
        output.set_value(context.get_abstract_state(self._decision_index).get_value())

    def _update(self, context, state):
        if self.get_record(context) is not None:
            return EventStatus.DidNothing()
        threat = self._threat(context)
        if threat is None:
            return EventStatus.Succeeded()
        peer, sep, p_oth, v_oth = threat
        t = context.get_time()
        setup = self.get_setup(context)
        own = self._own.Eval(context)
        p_own, v_own = own[0:2], own[6:8]
        rec = plan_decision(self._family, self._config, setup.policy, t, p_own, v_own, p_oth, v_oth,
                            **self.protocol_roles(context, setup.protocol, peer))
        plan, out = adopt_decision(rec, t, sep, p_own, v_own, setup=setup, evaluators=self._evaluators,
                                   altitude_m=self._altitude_m, version=1, peer=peer)
        if plan is not None:
            state.get_mutable_abstract_state(self._plan_index).set_value(plan)
        state.get_mutable_abstract_state(self._decision_index).set_value(out)
        return EventStatus.Succeeded()


    def _threat(self, context):
        """``(peer index, separation, position, velocity)`` of the threat now (module docstring:
        in range and in predicted conflict, the smallest ``t_min``), or None."""
        setup, cfg = self.get_setup(context), self._config
        own = self._own.Eval(context)
        p_own, v_own = own[0:2], own[6:8]
        best = None
        for i, track in enumerate(self._tracks.Eval(context)):
            if track is None:
                continue
            p_oth, v_oth = track[0][0:2], track[1][0:2]
            sep = float(math.hypot(*(p_oth - p_own)))
            if sep > setup.detection_range_m + RANGE_TOLERANCE_M:
                continue
            pred = predict_collision(Encounter(p_own, v_own, p_oth, v_oth), horizon_s=cfg.horizon_s,
                                     collision_distance_m=cfg.conflict_distance_m, config=cfg)
            if bool(pred.predicted) and (best is None or float(pred.t_min_s) < best[0]):
                best = (float(pred.t_min_s), (i, sep, p_oth, v_oth))
        return None if best is None else best[1]


def plan_decision(family, config: EncounterConfig, policy, t, p_own, v_own, p_oth, v_oth, **protocol) -> dict:
    """The policy's decision from horizontal own and peer states at ``t`` (not yet adopted);
    ``protocol``: the family's ``upper`` and ``hedge_push_g`` (:meth:`DecisionSystem.protocol_roles`)."""
    inputs = canonical_inputs(p_own, v_own, p_oth, v_oth, config=config)
    outputs = np.asarray(policy(inputs[None, None, :]), dtype=float)[0, 0]
    return family.plan_own(p_own, v_own, p_oth, v_oth, t_now_s=t, outputs=outputs, config=config, **protocol)


def adopt_decision(rec: dict, t: float, sep: float, p_own, v_own, *, setup: DecisionSetup, evaluators,
                   altitude_m: float | None, version: int, peer: int = 0):
    """``(plan or None, DecisionOutput)`` of a decision record against sensed peer ``peer``: its
    plan anchored on the nominal reference (continuity, docs/simulation.md), with absolute z for 3
    rows, in the own frame."""
    breaks, plan, world = (), None, (None, None)
    if rec["active"]:
        nom = evaluators(setup.nominal_plan).reference(t, 0.0)
        dp = np.array(nom[0:2]) - p_own
        dv = np.array(nom[3:5]) - v_own
        b = np.asarray(rec["breaks"], dtype=float)
        coeffs = np.array(rec["coefficients"], dtype=float)
        coeffs[:, 0, :2] += dp + dv * (b[:-1, None] - t)
        coeffs[:, 1, :2] += dv * np.diff(b)[:, None]
        if coeffs.shape[-1] == 3:  # a vertical plan: z relative to the cruise altitude
            coeffs[:, 0, 2] += altitude_m
            world = (b.copy(), coeffs.copy())
        if setup.frame_heading_rad:
            # rotate x-y only (z is the same in every frame about the vertical)
            coeffs[..., :2] = world_to_frame_xy(coeffs[..., :2], setup.frame_heading_rad)
        plan = Plan(version, plan_trajectory(b, coeffs))
        breaks = tuple(b.tolist())
    record = DecisionRecord(
        time_s=t, active=rec["active"], strategy=rec["strategy"], magnitude=rec["magnitude"],
        role=rec["role"], is_reference=rec["is_reference"], inputs=tuple(rec["inputs"]),
        separation_m=sep, breaks_s=breaks)
    return plan, DecisionOutput(record, *world, peer=peer)


__all__ = ["RANGE_TOLERANCE_M", "DecisionOutput", "DecisionSystem", "adopt_decision", "plan_decision"]
