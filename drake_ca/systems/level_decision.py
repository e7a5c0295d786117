"""The levels protocol's decisions in a UAV's pipeline: levels for a cluster, and re-deciding.

:class:`LevelDecider` is what a :class:`drake_ca.systems.decision.DecisionSystem` asks when its
protocol has ``levels`` (:class:`drake_ca.core.sensing.ProtocolConfig`; docs/traffic.md). It
works on the own world state and every sensed peer's 3-D track, in plain values:

* **At the trigger** (:meth:`LevelDecider.decide`): the cluster of the own UAV in the trigger
  graph of everything it senses (:mod:`drake_ca.core.vertical.levels`). Two members, both at
  their cruise altitude: None, and the system takes its two-UAV decision unchanged. Three or
  more, all at cruise: the own rank's level plan (:mod:`drake_ca.core.vertical.level_plan`),
  from the cluster's first to its last conflict. A member already off its cruise altitude (it
  decided earlier): the levels cannot be shared, and the own UAV escapes from its threat
  (:func:`drake_ca.core.vertical.level_plan.escape_from`), the higher of the two up and the
  lower down (:func:`escape_sense`: both agree, as both see the same two altitudes).
* **After it** (:meth:`LevelDecider.redecide`): the own cluster *grows* when a UAV outside it
  comes into a trigger with a member. If the own plan has not moved yet (still in its reaction
  time, or back on the line at rest), the UAV decides again as at the trigger, with the grown
  cluster: so a cluster whose triggers come a few milliseconds apart (a circle moved by a
  millimetre) still ends with one level each, planned at its last trigger. Otherwise only a
  newcomer in a trigger with the own UAV (a *new threat*) matters: if the current plan keeps it
  at least d_col + the monitor's margin away (the monitor's prediction: the own plan exactly, the
  peer at its constant 3-D velocity) nothing changes; else the UAV escapes from it, from its
  current state. Either way the newcomers join the cluster.

A member is *at cruise* when its altitude is within :data:`AT_CRUISE_M` of the cruise altitude and
its climb rate within the monitor's 0.5 m/s (:data:`drake_ca.core.vertical.escape.VERTICAL_SPEED_THRESHOLD_M_S`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drake_ca.core.config import EncounterConfig, as_vertical_config
from drake_ca.core.sensing import MonitorConfig
from drake_ca.core.vertical.escape import (
    PREDICTION_AFTER_S,
    VERTICAL_SPEED_THRESHOLD_M_S,
    closest_approach_time,
    evaluate,
    predicted_min_separation,
)
from drake_ca.core.vertical.level_plan import escape_from, level_plan, level_shapes, worst_clearance
from drake_ca.core.vertical.levels import (
    cluster_of,
    cluster_times,
    conflict_edges,
    order_keys,
    ranks,
)
from drake_ca.core.vertical.monitor_rule import band_of
from drake_ca.systems.decision_state import DecisionRecord

AT_CRUISE_M = 0.1
"""A UAV within this of its cruise altitude (and climbing slower than 0.5 m/s) is at cruise."""
REST_M = 1e-6
REST_M_S = 1e-6
"""The own plan has not moved yet (still in its reaction time, or back on the line at rest) when
it is within these of the cruise altitude and of rest: it can take a shared level again."""


@dataclass(frozen=True)
class View:
    """What the own UAV senses at one instant: index 0 is itself, 1 + k the sensed peer k (a
    peer without a track is left out; ``peer_of`` maps the view's indices back)."""

    positions: np.ndarray
    """(n, 3) world positions."""
    velocities: np.ndarray
    """(n, 3) world velocities."""
    peer_of: tuple
    """``peer_of[i]``: the sensed peer of view index i (None for the own UAV)."""

    def index_of(self, peer: int) -> int:
        """The view index of sensed peer ``peer`` (ValueError if it has no track)."""
        return self.peer_of.index(peer)


def make_view(own, tracks) -> View:
    """What the own UAV senses now, as a :class:`View`.

    Args:
        own: The own 12-state (position at 0:3, velocity at 6:9, world).
        tracks: The estimator's tracks, one per sensed peer: ``(position, velocity)`` or None.

    Returns:
        The :class:`View`: the own UAV first, then every peer with a track.
    """
    p, v, peers = [np.asarray(own[0:3], dtype=float)], [np.asarray(own[6:9], dtype=float)], [None]
    for k, track in enumerate(tracks):
        if track is not None:
            p.append(np.asarray(track[0], dtype=float)[:3])
            v.append(np.asarray(track[1], dtype=float)[:3])
            peers.append(k)
    return View(np.array(p), np.array(v), tuple(peers))


class LevelDecider:
    """The levels protocol's decisions of one UAV (module docstring)."""

    def __init__(self, config: EncounterConfig, altitude_m: float) -> None:
        self._config, self._cfg, self._altitude_m = (
            config,
            as_vertical_config(config),
            float(altitude_m),
        )
        self._clear_m = self._cfg.collision_distance_m + MonitorConfig().margin_m

    def _at_cruise(self, z: float, vz: float) -> bool:
        return abs(z - self._altitude_m) <= AT_CRUISE_M and abs(vz) <= VERTICAL_SPEED_THRESHOLD_M_S

    def cluster(self, view: View, detection_range_m: float) -> tuple:
        """``(members, (first, last))``: the own cluster in the trigger graph of the view (indices
        of the view), and the times from now of the first and the last predicted conflict among
        its members (at any range)."""
        p, v = view.positions[:, :2], view.velocities[:, :2]
        members = cluster_of(
            0,
            conflict_edges(p, v, config=self._config, range_m=detection_range_m),
            len(view.peer_of),
        )
        return members, cluster_times(members, conflict_edges(p, v, config=self._config))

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
            current: The own world plan ``(breaks, coefficients)``; None: the nominal line at
                cruise.

        Returns:
            None: the cluster is a pair at cruise, and the caller takes the two-UAV decision.
            Else ``{"breaks", "coefficients"`` (world, absolute z), ``"cluster"`` (sensed
            peers), ``"strategy"`` (``"level"`` or ``"escape"``), ``"role"``, ``"magnitude"``,
            ``"inputs"}``: a level plan, or an escape when a member is off its cruise altitude.
        """
        members, (first, last) = self.cluster(view, detection_range_m)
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
            rank = ranks(members, order_keys(view.positions[:, :2], view.velocities[:, :2]))[0]
            breaks, z, role, push = level_plan(rank, len(members), shapes)
            coeffs = _line_coefficients(breaks, p_line, v_line, t)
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
        out = self._escape(t, view, view.index_of(threat), p_line, v_line, climb_band_m, current, peers)
        return self._hold(t, p_line, v_line, peers) if out is None else out

    def _escape(self, t, view, q, p_line, v_line, climb_band_m, current, peers) -> dict | None:
        """The escape from view member ``q`` in the sense both agree on (:func:`escape_sense`).

        With other threats (view members whose lines conflict with the own by ``q``'s closest
        approach + :data:`PREDICTION_AFTER_S`), that escape is kept if it clears all of them by
        d_col + the monitor's margin; else the best of it, the other sense and the current plan
        by their smallest clearance (:meth:`_clearance`). None: keep the current plan.
        """
        current = current if current is not None else _cruise_line(t, p_line, v_line, self._altitude_m)
        sense = escape_sense(view, q)
        esc, c = self._plan(t, view, q, sense, current, p_line, v_line, climb_band_m)
        threats = self._threats(view, q)
        if len(threats) > 1:
            best = self._clearance(esc.breaks_s, c, view, threats, t, p_line, v_line, climb_band_m)
            if best < self._clear_m:
                d_keep = self._clearance(*current, view, threats, t, p_line, v_line, climb_band_m)
                d_other = -math.inf
                if not self._acts(view, q, t, p_line, v_line, climb_band_m):  # q will not take the other role
                    other, c_other = self._plan(t, view, q, -sense, current, p_line, v_line, climb_band_m)
                    d_other = self._clearance(other.breaks_s, c_other, view, threats, t, p_line, v_line, climb_band_m)
                if d_keep > best and d_keep >= d_other:
                    return None
                if d_other > best:
                    esc, c, sense = other, c_other, -sense
        return {
            "breaks": esc.breaks_s,
            "coefficients": c,
            "cluster": peers,
            "strategy": "escape",
            "role": sense,
            "magnitude": esc.push_m_s2 / self._cfg.vehicle.gravity_m_s2,
            "inputs": (),
        }

    def _clearance(self, breaks_s, coefficients, view: View, members, t, p_line, v_line, climb_band_m) -> float:
        """The own plan's smallest predicted distance to ``members``, each flying on at its constant
        velocity or escaping from the own UAV in the sense the two agree on (its push after the
        reaction time): the worse of the two, as the plan cannot know which each will do."""
        ends = [max(closest_approach_time(p_line, v_line, view.positions[i], view.velocities[i], t), t)
                + PREDICTION_AFTER_S for i in members]
        z_range = (self._altitude_m - band_of(-1, self._cfg), self._altitude_m + band_of(1, self._cfg, climb_band_m))
        g = self._cfg.vehicle.gravity_m_s2
        away = [-self._cfg.descent_push_g * g if escape_sense(view, i) > 0 else self._cfg.max_push_g * g
                for i in members]  # the member goes the other way: down when the own climbs
        p, v = view.positions[members], view.velocities[members]
        return min(
            worst_clearance(breaks_s, coefficients, p, v, t=t, t_end_s=ends, z_range_m=z_range),
            worst_clearance(breaks_s, coefficients, p, v, t=t, t_end_s=ends, z_range_m=z_range,
                            peers_a_m_s2=away, reaction_s=self._cfg.reaction_time_s),
        )

    def _acts(self, view: View, q: int, t, p_line, v_line, climb_band_m) -> bool:
        """Whether member ``q`` will act on the own UAV: the two flying on at their constant 3-D
        velocities (as ``q``'s check of its own plan predicts the own UAV) come closer than
        d_col + the monitor's margin. A ``q`` already climbing or descending clear does not."""
        t_end = max(closest_approach_time(p_line, v_line, view.positions[q], view.velocities[q], t), t)
        t_end += PREDICTION_AFTER_S
        line = _line_3d(t, t_end, view.positions[0], view.velocities[0])
        z_range = (self._altitude_m - band_of(-1, self._cfg), self._altitude_m + band_of(1, self._cfg, climb_band_m))
        return worst_clearance(*line, view.positions[[q]], view.velocities[[q]], t=t, t_end_s=[t_end],
                               z_range_m=z_range) < self._clear_m

    def _plan(self, t, view, q, sense, current, p_line, v_line, climb_band_m) -> tuple:
        """:func:`escape_from` member ``q`` in ``sense`` from the plan ``current``."""
        return escape_from(
            t=t,
            breaks_s=current[0],
            coefficients=current[1],
            p_line=p_line,
            v_line=v_line,
            p_oth=view.positions[q],
            v_oth=view.velocities[q],
            sense=sense,
            config=self._config,
            altitude_m=self._altitude_m,
            climb_band_m=climb_band_m,
        )

    def _threats(self, view: View, q: int) -> list:
        """``q`` and every other view member whose straight line conflicts with the own (at any
        range) no later than :data:`PREDICTION_AFTER_S` after ``q``'s closest approach: the
        threats this escape meets (a later one is decided against when it comes)."""
        edges = conflict_edges(view.positions[:, :2], view.velocities[:, :2], config=self._config)
        t_q = next((s for a, b, s in edges if a == 0 and b == q), None)
        if t_q is None:
            return [q]
        return [q] + sorted(b for a, b, s in edges if a == 0 and b != q and s <= t_q + PREDICTION_AFTER_S)

    def _hold(self, t, p_line, v_line, peers) -> dict:
        """The decision to keep the nominal line (:meth:`_escape` found no escape better)."""
        breaks, c = _cruise_line(t, p_line, v_line, self._altitude_m)
        return {"breaks": breaks, "coefficients": c, "cluster": peers, "strategy": "hold", "role": 0,
                "magnitude": 0.0, "inputs": ()}

    def redecide(
        self,
        t: float,
        view: View,
        *,
        cluster: tuple,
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
            breaks_s: The own current world plan's breaks; None: the nominal line.
            coefficients: Its normalised world coefficients (absolute z); None with ``breaks_s``.
            p_line: The own nominal line's horizontal position at ``t`` (m).
            v_line: Its horizontal velocity (m/s).
            climb_band_m: The levels' band above the cruise altitude (m).
            detection_range_m: The detection range (m).

        Returns:
            None if the cluster has not grown beyond ``cluster``; ``{"cluster"}`` alone when the
            newcomers join and the plan stays; else a decision as :meth:`decide`'s with
            ``"cluster"`` and ``"threat"`` (``"strategy"`` None: the two-UAV decision against
            ``"threat"``).
        """
        members, _ = self.cluster(view, detection_range_m)
        grown = {view.peer_of[i] for i in members if i}
        new = grown - set(cluster)
        if not new:
            return None
        joined = tuple(sorted(set(cluster) | grown))
        current = (
            (breaks_s, coefficients)
            if breaks_s is not None
            else _cruise_line(t, p_line, v_line, self._altitude_m)
        )
        z, vz = (float(evaluate(*current, [t], k)[0, 2]) for k in (0, 1))
        direct = self._direct(view, new, detection_range_m)
        if (
            abs(z - self._altitude_m) <= REST_M and abs(vz) <= REST_M_S
        ):  # not moved yet: decide again
            threat = direct[0] if direct else min(new)
            out = self.decide(
                t,
                view,
                threat=threat,
                p_line=p_line,
                v_line=v_line,
                climb_band_m=climb_band_m,
                detection_range_m=detection_range_m,
                current=current,
            )
            if out is None:
                return {"cluster": joined, "strategy": None, "threat": threat}
            return {**out, "cluster": joined, "threat": threat}
        for peer in direct:
            i = view.index_of(peer)
            t_c = closest_approach_time(p_line, v_line, view.positions[i], view.velocities[i], t)
            d, _ = predicted_min_separation(
                *current, view.positions[i], view.velocities[i], t, max(t_c, t) + PREDICTION_AFTER_S
            )
            if d < self._clear_m:
                out = self._escape(t, view, i, p_line, v_line, climb_band_m, current, joined)
                return {"cluster": joined} if out is None else {**out, "cluster": joined, "threat": peer}
        return {"cluster": joined}

    def _direct(self, view: View, peers, detection_range_m: float) -> list:
        """Those of ``peers`` whose trigger with the own UAV holds, soonest closest approach first."""
        p, v = view.positions[:, :2], view.velocities[:, :2]
        edges = conflict_edges(p, v, config=self._config, range_m=detection_range_m)
        own = {view.peer_of[b]: t for a, b, t in edges if a == 0}
        return sorted((k for k in peers if k in own), key=lambda k: (own[k], k))


def escape_sense(view: View, q: int) -> int:
    """The sense of the own escape from view member ``q``, agreed between the two.

    The higher one now climbs and the lower descends; at equal altitudes (within
    :data:`AT_CRUISE_M`) the levels' order decides (the larger course climbs,
    :func:`drake_ca.core.vertical.levels.order_keys`). Both compute it from the same two states
    (exact with perfect sensing).

    Args:
        view: What the own UAV senses (index 0 itself).
        q: The view index of the other UAV.

    Returns:
        +1 (climb) or -1 (descend).
    """
    dz = float(view.positions[0, 2] - view.positions[q, 2])
    if abs(dz) > AT_CRUISE_M:
        return 1 if dz > 0.0 else -1
    keys = order_keys(view.positions[[0, q], :2], view.velocities[[0, q], :2])
    return 1 if keys[0] > keys[1] else -1


def _line_coefficients(breaks, p_line, v_line, t_ref: float) -> np.ndarray:
    """``(S, 8, 3)`` normalised coefficients of the line ``p_line + v_line (t - t_ref)`` in x-y, 0 in z."""
    b = np.asarray(breaks, dtype=float)
    h = np.diff(b)
    c = np.zeros((len(h), 8, 3))
    c[:, 0, :2] = np.asarray(p_line, float) + np.asarray(v_line, float) * (b[:-1, None] - t_ref)
    c[:, 1, :2] = np.asarray(v_line, float) * h[:, None]
    return c


def _line_3d(t0: float, t1: float, p, v):
    """The straight line ``p + v (t - t0)`` (3-D) as a one-segment world plan on [t0, t1]."""
    breaks = np.array([t0, max(t1, t0 + 1.0)])
    c = np.zeros((1, 8, 3))
    c[0, 0], c[0, 1] = np.asarray(p, float)[:3], np.asarray(v, float)[:3] * (breaks[1] - breaks[0])
    return breaks, c


def _cruise_line(t: float, p_line, v_line, altitude_m: float):
    """The nominal line at the cruise altitude as a one-segment world plan from ``t``."""
    breaks = np.array([t, t + 1.0])
    c = _line_coefficients(breaks, p_line, v_line, t)
    c[0, 0, 2] = altitude_m
    return breaks, c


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
