"""The decision's output and how a policy's answer becomes a plan (:class:`DecisionOutput`,
:func:`plan_decision`, :func:`adopt_decision`), shared by the decision system and the monitor;
:func:`away_decision`, the decision against a displaced threat (the hedge in traffic).

:func:`plan_decision` asks the policy once from the horizontal own and peer states (the canonical
inputs) and has the config's family plan it; :func:`adopt_decision` anchors that plan on the
nominal reference (continuity, docs/simulation.md), makes z absolute for a vertical plan and
rotates it into the own frame. :class:`DecisionOutput` is what a
:class:`drake_ca.systems.decision.DecisionSystem` has decided (its abstract state and output).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_ca.core.config import EncounterConfig, as_vertical_config
from drake_ca.core.maneuvers import canonical_inputs
from drake_ca.core.rotations import world_to_frame_xy
from drake_ca.core.vertical.monitor_rule import line_plan
from drake_ca.core.vertical.other_threats import escape_away
from drake_ca.systems.decision_state import DecisionRecord, DecisionSetup, plan_trajectory
from drake_ca.systems.trajectory import Plan


@dataclass(frozen=True)
class DecisionOutput:
    """What a decision system has decided: its record (None before) and, when active, its plan
    in the world frame (normalised coefficients ``(S, 8, d)`` with absolute z for 3 rows)."""

    record: DecisionRecord | None = None
    breaks_s: np.ndarray | None = None
    coefficients: np.ndarray | None = None
    peer: int = 0
    """The index (in the UAV's sensed peers) of the threat it decided against."""
    cluster: tuple = ()
    """``levels``: the sensed peers of the own cluster (the threat's cluster at the decision, and
    every peer that joined it since, in a trigger with the own UAV or through others)."""
    checked: tuple = ()
    """``levels``: the sensed peers the current plan accounts for (the cluster at the decision,
    and the peers found clear or decided against since); a peer that joined the cluster through
    others is not, until its trigger with the own UAV holds."""
    redecisions: tuple = ()
    """``levels``: the records of the decisions taken again, in order."""

    def __deepcopy__(self, memo) -> DecisionOutput:
        return self  # immutable by convention


def plan_decision(
    family, config: EncounterConfig, policy, t, p_own, v_own, p_oth, v_oth, **protocol
) -> dict:
    """The policy's decision from horizontal own and peer states at ``t`` (not yet adopted).

    Args:
        family: The config's maneuver family (:func:`drake_ca.core.family.family_of`).
        config: The encounter's settings.
        policy: A batch policy (canonical inputs ``(1, 1, k)`` to outputs).
        t: Now (s).
        p_own: The own horizontal position (m).
        v_own: The own horizontal velocity (m/s).
        p_oth: The threat's horizontal position (m).
        v_oth: The threat's horizontal velocity (m/s).
        **protocol: The family's ``upper`` and ``hedge_push_g``
            (:meth:`drake_ca.systems.decision.DecisionSystem.protocol_roles`).

    Returns:
        The family's decision record (``active``, ``strategy``, ``breaks``, ``coefficients``, ...).
    """
    inputs = canonical_inputs(p_own, v_own, p_oth, v_oth, config=config)
    outputs = np.asarray(policy(inputs[None, None, :]), dtype=float)[0, 0]
    return family.plan_own(
        p_own, v_own, p_oth, v_oth, t_now_s=t, outputs=outputs, config=config, **protocol
    )


def adopt_decision(
    rec: dict,
    t: float,
    sep: float,
    p_own,
    v_own,
    *,
    setup: DecisionSetup,
    evaluators,
    altitude_m: float | None,
    version: int,
    peer: int = 0,
):
    """A decision record made into the plan a UAV flies.

    Args:
        rec: The record of :func:`plan_decision`.
        t: Its time (s).
        sep: The horizontal distance to the threat then (m).
        p_own: The own horizontal position (m).
        v_own: The own horizontal velocity (m/s).
        setup: The decision system's settings (the nominal plan, the own frame's heading).
        evaluators: The decision system's plan evaluators (the nominal reference).
        altitude_m: The cruise altitude (m; a vertical plan's z is made absolute with it).
        version: The new plan's version.
        peer: The sensed peer decided against.

    Returns:
        ``(plan or None, DecisionOutput)``: the plan anchored on the nominal reference
        (continuity, docs/simulation.md) in the own frame (None if the record is inactive), and
        the output with the record and, for a vertical plan, the world plan.
    """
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
        time_s=t,
        active=rec["active"],
        strategy=rec["strategy"],
        magnitude=rec["magnitude"],
        role=rec["role"],
        is_reference=rec["is_reference"],
        inputs=tuple(rec["inputs"]),
        separation_m=sep,
        breaks_s=breaks,
    )
    return plan, DecisionOutput(record, *world, peer=peer)


def away_decision(t: float, sep: float, own, track, peer: int, *, setup: DecisionSetup, evaluators,
                  config: EncounterConfig, altitude_m: float):
    """The decision against a displaced threat (``ProtocolConfig.displaced_m``): an ``"away"``
    escape from the nominal line (:func:`drake_ca.core.vertical.other_threats.escape_away`, clear
    above the conflict distance), or an inactive ``"away"`` record when the threat passes clear as
    it flies.

    Args:
        t: Now (s).
        sep: The horizontal distance to the threat (m).
        own: The own state (12, world frame).
        track: The threat's 3-D ``(position, velocity)`` estimate.
        peer: The sensed peer decided against.
        setup: The decision system's settings (the nominal plan, the frame heading, the protocol).
        evaluators: The decision system's plan evaluators (the nominal reference).
        config: The encounter's (vertical) settings.
        altitude_m: The cruise altitude (m).

    Returns:
        ``(plan or None, DecisionOutput)`` as :func:`adopt_decision`'s (version 1).
    """
    nom = evaluators(setup.nominal_plan).reference(t, 0.0)
    p_line, v_line = np.array(nom[0:2]), np.array(nom[3:5])
    cfg, protocol = as_vertical_config(config), setup.protocol
    away = escape_away(t, *line_plan(t, p_line, v_line, altitude_m), own_state=own, p_line=p_line, v_line=v_line,
                       p_oth=track[0], v_oth=track[1], config=cfg, altitude_m=altitude_m,
                       clear_m=cfg.conflict_distance_m, displaced_m=protocol.displaced_m,
                       climb_band_m=protocol.climb_band_m)
    if away is None:
        record = DecisionRecord(time_s=t, active=False, strategy="away", magnitude=0.0, role=0, is_reference=False,
                                inputs=(), separation_m=sep)
        return None, DecisionOutput(record, peer=peer)
    esc, world, fields = away
    coeffs = world.copy()
    if setup.frame_heading_rad:
        coeffs[..., :2] = world_to_frame_xy(coeffs[..., :2], setup.frame_heading_rad)
    record = DecisionRecord(**{**fields, "strategy": "away"}, separation_m=sep)
    return Plan(1, plan_trajectory(esc.breaks_s, coeffs)), DecisionOutput(record, esc.breaks_s, world, peer=peer)


__all__ = ["DecisionOutput", "adopt_decision", "away_decision", "plan_decision"]
