"""The levels protocol's decisions in a UAV's pipeline: levels for a cluster, and re-deciding.

:class:`LevelDecider` is what a :class:`drake_ca.systems.decision.DecisionSystem` asks when its
protocol has ``levels`` (:class:`drake_ca.core.sensing.ProtocolConfig`; docs/traffic.md). It
works on the own world state and every sensed peer's 3-D track, in plain values:

* **At the trigger** (:meth:`LevelDecider.decide`): the cluster of the own UAV in the trigger
  graph of everything it senses (:mod:`drake_ca.core.vertical.levels`). Two members, both at
  their cruise altitude: None, and the system takes its two-UAV decision unchanged. Three or
  more, all at cruise: the own rank's level plan (:mod:`drake_ca.core.vertical.level_plan`),
  from the cluster's first to its last conflict, the ranks by
  :func:`drake_ca.core.vertical.levels.urgent_ranks` (the pair meeting first the lowest and the
  highest level), when those two levels are at least d_col apart at the first conflict
  (:meth:`LevelDecider.in_time`: levels planned from rest too late to separate a pair that
  decided a moment earlier are not taken). A member
  already off its cruise altitude (it decided earlier), or levels too late: the levels cannot
  be shared, and the own UAV escapes from its threat (or,
  when the threat's line does not conflict with the own, from the member met first:
  :meth:`LevelDecider.escape_target`; none: a hold on the nominal line)
  (:func:`drake_ca.core.vertical.level_plan.escape_from`), the higher of the two up and the
  lower down (:func:`escape_sense`: both agree, as both see the same two states; at equal
  altitudes a maneuver begun goes on, else the levels' order decides). With other threats the
  escape is checked against all of them (:mod:`drake_ca.systems.level_escape`; docs/traffic.md,
  "Several threats"): kept if it clears every one, else the best of it, escapes stopping part
  of the way, the current plan and (when the threat will not act) the other sense; a UAV at
  cruise between a threat passing above it and one passing below holds its altitude.
* **After it** (:meth:`LevelDecider.redecide`): the own cluster *grows* when a UAV outside it
  comes into a trigger with a member (grown from every member, as the system's witness watches
  them). If the own UAV is still at cruise, by the test its members apply to it
  (:meth:`LevelDecider.still_at_cruise`: in its reaction time, early in its push, or back on the
  line), the UAV decides again as at the trigger, with the grown cluster: so a cluster whose
  triggers come a few milliseconds apart (a circle moved by a millimetre) still ends with one
  level each, planned at its last trigger (levels too late: the plan stays, and the new
  threats are checked as below). Otherwise a peer in a
  trigger with the own UAV that the plan does not yet account for (a *new threat*: a newcomer,
  or a member that joined through others; the plan accounts for the cluster it was decided
  with and the peers checked since, ``checked``) is checked: if the current plan keeps it
  at least d_col + the monitor's margin away (the own plan exactly, the peer anywhere between
  flying on at its constant 3-D velocity, levelling off now, escaping from the own UAV and, off
  cruise and on its way back to it, returning there:
  :meth:`drake_ca.systems.level_escape.LevelEscape.clearance`) nothing
  changes; else the UAV escapes from it, from its current state. Either way the newcomers join
  the cluster and the new threats count as checked.
* **At the return** (:meth:`LevelDecider.wait_to_return`): a plan's return to the cruise
  altitude, planned at the decision, is checked when it begins against every peer whose line
  conflicts with the own one (a peer at cruise escaping in either sense), and the UAV holds its
  altitude :data:`RETURN_WAIT_S` longer while it is not clear (the system's witness of the
  return's start; with perfect sensing).

A member is *at cruise* when its altitude is within :data:`AT_CRUISE_M` of the cruise altitude and
its climb rate within the monitor's 0.5 m/s (:data:`drake_ca.core.vertical.escape.VERTICAL_SPEED_THRESHOLD_M_S`);
under sensor noise within the decider's :class:`~drake_ca.systems.level_escape.CruiseTolerance`
(5 stds of the noise, when that is more), for the own state and the peers' alike.
"""

from __future__ import annotations

import numpy as np

from drake_ca.core.config import EncounterConfig, as_vertical_config
from drake_ca.core.vertical.level_plan import level_plan, level_shapes
from drake_ca.core.vertical.levels import (
    cluster_of,
    cluster_times,
    conflict_edges,
    order_keys,
    urgent_ranks,
)
from drake_ca.systems.decision_state import DecisionRecord
from drake_ca.systems.level_escape import (
    AT_CRUISE_M,
    EXACT,
    CruiseTolerance,
    LevelEscape,
    View,
    at_cruise,
    cruise_line,
    escape_sense,
    line_coefficients,
    make_view,
)

KEEP: dict = {"keep": True}
""":meth:`LevelDecider.decide`'s answer when deciding again and the levels would be too late."""

RETURN_WAIT_S = 0.25
"""How much longer a UAV holds its altitude when its return is not clear, before it checks again (s)."""


class LevelDecider:
    """The levels protocol's decisions of one UAV (module docstring)."""

    def __init__(self, config: EncounterConfig, altitude_m: float, tolerance: CruiseTolerance = EXACT) -> None:
        self._config, self._cfg, self._altitude_m = (
            config,
            as_vertical_config(config),
            float(altitude_m),
        )
        self._escape = LevelEscape(config, altitude_m, tolerance)
        self._return_key: tuple = (None, None, None)

    def _at_cruise(self, z: float, vz: float) -> bool:
        return at_cruise(z, vz, self._altitude_m, self._escape.tolerance)

    def cluster(self, view: View, detection_range_m: float, cluster: tuple = ()) -> tuple:
        """``(members, (first, last), edges)``: the own cluster in the trigger graph of the view
        (indices of the view; with ``cluster``, sensed peers already members, the component of
        them all), the times from now of the first and the last predicted conflict among its
        members, and the predicted conflicts of the view (both at any range)."""
        p, v = view.positions[:, :2], view.velocities[:, :2]
        members = cluster_of(
            0,
            conflict_edges(p, v, config=self._config, range_m=detection_range_m),
            len(view.peer_of),
            members=[view.index_of(k) for k in cluster if k in view.peer_of],
        )
        edges = conflict_edges(p, v, config=self._config)
        return members, cluster_times(members, edges), edges

    def decide(
        self,
        t: float,
        view: View,
        *,
        threat: int,
        p_line,
        v_line,
        climb_band_m: float,
        detection_range_m: float,
        current=None,
        keep_plan: bool = False,
    ) -> dict | None:
        """The decision at the trigger (module docstring).

        Args:
            t: Now (s).
            view: What the own UAV senses (:func:`make_view`).
            threat: The sensed peer the trigger picked.
            p_line: The own nominal line's horizontal position at ``t`` (m).
            v_line: Its horizontal velocity (m/s).
            climb_band_m: The levels' band above the cruise altitude (m).
            detection_range_m: The detection range (m), the trigger graph's.
            current: The own world plan ``(breaks, coefficients)`` the escapes start from and
                are scored against; None: the nominal line at cruise. A plan kept (no escape
                scores better) is the nominal line either way (``"hold"``).
            keep_plan: Deciding again (:meth:`redecide`): when the levels would be too late
                (:meth:`in_time`), return :data:`KEEP` (the own plan stays and the new threats
                are checked against it) instead of an escape.

        Returns:
            None: the cluster is a pair at cruise, and the caller takes the two-UAV decision.
            Else ``{"breaks", "coefficients"`` (world, absolute z), ``"cluster"`` (sensed
            peers), ``"strategy"`` (``"level"`` or ``"escape"``), ``"role"``, ``"magnitude"``,
            ``"inputs"}``: a level plan, or an escape when a member is off its cruise altitude
            or the top and the bottom level would be less than d_col apart at the first
            conflict (too late). :data:`KEEP` with ``keep_plan`` in that case.
        """
        members, (first, last), edges = self.cluster(view, detection_range_m)
        peers = tuple(view.peer_of[i] for i in members if i)
        cruising = all(
            self._at_cruise(view.positions[i, 2], view.velocities[i, 2]) for i in members
        )
        if cruising and len(members) <= 2:
            return None
        if cruising:
            shapes = level_shapes(
                t_decision_s=t,
                t_cpa_s=t + first,
                t_last_s=t + last,
                config=self._config,
                climb_band_m=climb_band_m,
            )
            if self.in_time(shapes):
                rank = urgent_ranks(members, order_keys(view.positions[:, :2], view.velocities[:, :2]), edges)[0]
                breaks, z, role, push = level_plan(rank, len(members), shapes)
                coeffs = line_coefficients(breaks, p_line, v_line, t)
                coeffs[:, :, 2] = z
                coeffs[:, 0, 2] += self._altitude_m
                return {
                    "breaks": breaks,
                    "coefficients": coeffs,
                    "cluster": peers,
                    "strategy": "level",
                    "role": role,
                    "magnitude": abs(push) / self._cfg.vehicle.gravity_m_s2,
                    "inputs": (float(rank), float(len(members))),
                }
            if keep_plan:  # too late, deciding again: the own plan stays
                return KEEP
        q = self.escape_target(view, threat, members, edges)
        if q is None:
            return self._escape.hold(t, p_line, v_line, peers)
        out = self._escape.escape(t, view, q, p_line, v_line, climb_band_m, current, peers)
        return self._escape.hold(t, p_line, v_line, peers) if out is None else out

    def in_time(self, shapes) -> bool:
        """Whether a cluster's levels are in time: the top and the bottom level, the pair meeting
        first's (:func:`urgent_ranks`), at least d_col apart at its closest approach,
        ``C(t_c) + D(t_c)`` of the :class:`~drake_ca.core.vertical.level_plan.LevelShapes`. Else
        the levels, planned from rest, are too late to separate it, and a pair that decided a
        moment ago does better keeping its plan."""
        return shapes.climb_at_cpa_m + shapes.descent_at_cpa_m >= self._cfg.collision_distance_m

    @staticmethod
    def escape_target(view: View, threat: int, members, edges) -> int | None:
        """The view index of the member to escape from: ``threat`` when its line conflicts with the
        own (a member that joined through others may not: an escape from it would leave the own
        UAV's real threats to chance), else the member whose conflict with the own comes first;
        None when no member's does (the caller holds the nominal line)."""
        links = {b: s for a, b, s in edges if a == 0 and b in members}
        q = view.index_of(threat)
        if q in links:
            return q
        return min(links, key=lambda b: (links[b], b)) if links else None

    def still_at_cruise(self, view: View) -> bool:
        """Whether the own UAV may decide again as at the trigger: at cruise by the test every
        member applies to its state (:meth:`decide`'s), so that a member planning levels for it and
        the own UAV agree (a plan 0.1 s into its push, still within 0.5 m/s, is at cruise to both)."""
        return bool(self._at_cruise(float(view.positions[0, 2]), float(view.velocities[0, 2])))

    def redecide(
        self,
        t: float,
        view: View,
        *,
        cluster: tuple,
        checked: tuple = (),
        breaks_s,
        coefficients,
        p_line,
        v_line,
        climb_band_m: float,
        detection_range_m: float,
    ) -> dict | None:
        """After the decision: the cluster's growth (module docstring).

        Args:
            t: Now (s).
            view: What the own UAV senses (:func:`make_view`).
            cluster: The sensed peers of the own cluster so far.
            checked: Those the current plan accounts for (checked against, or decided with).
            breaks_s: The own current world plan's breaks; None: the nominal line.
            coefficients: Its normalised world coefficients (absolute z); None with ``breaks_s``.
            p_line: The own nominal line's horizontal position at ``t`` (m).
            v_line: Its horizontal velocity (m/s).
            climb_band_m: The levels' band above the cruise altitude (m).
            detection_range_m: The detection range (m).

        Returns:
            None if the cluster has not grown beyond ``cluster`` and no peer outside ``checked``
            is in a trigger with the own UAV; ``{"cluster", "checked"}`` alone when the plan
            stays; else a decision as :meth:`decide`'s with ``"cluster"``, ``"checked"`` and
            ``"threat"`` (``"strategy"`` None: the two-UAV decision against ``"threat"``).
        """
        # from every member, as the growth's witness watches them (a member whose link with the
        # own UAV has passed still brings in the UAVs it meets)
        members, _, _ = self.cluster(view, detection_range_m, cluster)
        grown = {view.peer_of[i] for i in members if i}
        new = grown - set(cluster)
        joined = tuple(sorted(set(cluster) | grown))
        # in a trigger with the own UAV and not yet accounted for: a newcomer, or a member that
        # joined through others (the own plan was never checked against it)
        direct = self._direct(view, set(joined) - set(checked), detection_range_m)
        if not new and not direct:
            return None
        now_checked = tuple(sorted(set(checked) | set(direct)))
        current = (
            (breaks_s, coefficients)
            if breaks_s is not None
            else cruise_line(t, p_line, v_line, self._altitude_m)
        )
        if new and self.still_at_cruise(view):  # not moved yet: decide again
            fresh = [k for k in direct if k in new]
            threat = fresh[0] if fresh else min(new)
            out = self.decide(
                t,
                view,
                threat=threat,
                p_line=p_line,
                v_line=v_line,
                climb_band_m=climb_band_m,
                detection_range_m=detection_range_m,
                current=current,
                keep_plan=True,
            )
            if out is None:
                return {"cluster": joined, "checked": joined, "strategy": None, "threat": threat}
            if out is not KEEP:
                return {**out, "cluster": joined, "checked": joined, "threat": threat}
        for peer in direct:
            i = view.index_of(peer)
            # flying on, levelling off (a newcomer braking at its own level: the pigeonhole of two
            # pairs' descents) or escaping from the own UAV: the trigger between the two holds for
            # both at once, so the peer checks its own plan against the own UAV now too
            d = self._escape.clearance(*current, view, [i], t, p_line, v_line, climb_band_m)
            if d < self._escape.clear_m:
                out = self._escape.escape(t, view, i, p_line, v_line, climb_band_m, current, joined)
                keep = {"cluster": joined, "checked": now_checked}
                return keep if out is None else {**out, **keep, "threat": peer}
        return {"cluster": joined, "checked": now_checked}

    def return_start(self, breaks_s, coefficients) -> float | None:
        """When the own plan's return to the cruise altitude starts: the start of its last segment
        when the one before holds an altitude off the cruise altitude (every plan of the vertical
        family ends so); None for a plan without one (the nominal line, a hold at cruise)."""
        # asked at every witness evaluation of the same plan: the last answer kept, by identity
        # (a decision's breaks and coefficients are never changed in place)
        key = self._return_key
        if key[0] is breaks_s and key[1] is coefficients:
            return key[2]
        start = None
        if breaks_s is not None and len(breaks_s) >= 3:
            hold = np.asarray(coefficients)[-2, :, 2]
            if not np.any(hold[1:] != 0.0) and abs(float(hold[0]) - self._altitude_m) > AT_CRUISE_M:
                start = float(breaks_s[-2])
        self._return_key = (breaks_s, coefficients, start)
        return start

    def wait_to_return(self, t: float, view: View, *, breaks_s, coefficients, p_line, v_line,
                       climb_band_m: float) -> tuple | None:
        """At the start of the own plan's return: the plan holding its altitude
        :data:`RETURN_WAIT_S` longer when the return does not keep every peer whose line
        conflicts with the own one (any range) d_col + the monitor's margin away, each anywhere
        between flying on and levelling off, or returning, and a peer at cruise anywhere up to its
        escape from the own UAV in either sense (:meth:`LevelEscape.clearance`); None when it does
        (the plan stays). A return is planned at the decision, before the UAVs that meet it later
        are known: so it is checked when it begins, and again after each wait. A peer at cruise
        may be in its reaction time, or decide any moment, and the sense it takes depends on UAVs
        the own one does not rank (a climb towards a holder to clear a third UAV below), so both
        senses. Returns ``(breaks, coefficients)`` (world, absolute z)."""
        p, v = view.positions[:, :2], view.velocities[:, :2]
        peers = [b for a, b, _ in conflict_edges(p, v, config=self._config) if a == 0]
        if not peers:
            return None
        d = self._escape.clearance(breaks_s, coefficients, view, peers, t, p_line, v_line, climb_band_m,
                                   escapes=self.either_way(view, peers, t, climb_band_m))
        if d >= self._escape.clear_m:
            return None
        breaks = np.array(breaks_s, dtype=float)
        breaks[-2:] += RETURN_WAIT_S  # the hold longer, the return as it was, later
        coeffs = line_coefficients(breaks, p_line, v_line, t)
        coeffs[:, :, 2] = np.asarray(coefficients)[:, :, 2]
        return breaks, coeffs

    def either_way(self, view: View, peers, t: float, climb_band_m: float) -> dict:
        """The escapes :meth:`wait_to_return` predicts, by view member: for a peer at cruise its
        escape from the own UAV up and down (:meth:`LevelEscape.escape_of`), for one off it none."""
        return {
            i: tuple(self._escape.escape_of(view, i, t, climb_band_m, sense=s) for s in (1, -1))
            if self._at_cruise(view.positions[i, 2], view.velocities[i, 2]) else ()
            for i in peers
        }

    def _direct(self, view: View, peers, detection_range_m: float) -> list:
        """Those of ``peers`` whose trigger with the own UAV holds, soonest closest approach first."""
        p, v = view.positions[:, :2], view.velocities[:, :2]
        edges = conflict_edges(p, v, config=self._config, range_m=detection_range_m)
        own = {view.peer_of[b]: t for a, b, t in edges if a == 0}
        return sorted((k for k in peers if k in own), key=lambda k: (own[k], k))


def record_of(out: dict, t: float, separation_m: float) -> DecisionRecord:
    """The :class:`DecisionRecord` of a level decision, escape or re-decision.

    Args:
        out: A decision of :meth:`LevelDecider.decide` or :meth:`LevelDecider.redecide`.
        t: Its time (s).
        separation_m: The horizontal distance to the threat then (m).

    Returns:
        The record (``inputs``: the rank and the cluster size for a level plan, else empty).
    """
    return DecisionRecord(
        time_s=t,
        active=True,
        strategy=out["strategy"],
        magnitude=float(out["magnitude"]),
        role=int(out["role"]),
        is_reference=False,
        inputs=tuple(out["inputs"]),
        separation_m=float(separation_m),
        breaks_s=tuple(np.asarray(out["breaks"]).tolist()),
    )


__all__ = ["AT_CRUISE_M", "LevelDecider", "View", "escape_sense", "make_view", "record_of"]
