"""The levels' escape: what a UAV senses, the sense two UAVs agree on, and the escape among
several threats (docs/traffic.md, "Several threats"), in plain values.

:class:`LevelEscape` is what :class:`drake_ca.systems.level_decision.LevelDecider` asks when the own
UAV must escape from one member of its cluster (a member off its cruise altitude at the trigger,
or a newcomer its moved plan does not clear). The escape is the monitor's
(:func:`drake_ca.core.vertical.level_plan.escape_from`) in the sense both agree on
(:func:`escape_sense`). Its *threats* are that member and every other UAV whose straight line
conflicts with the own no later than :data:`~drake_ca.core.vertical.escape.PREDICTION_AFTER_S`
after the member's closest approach. With the member alone the escape is taken as it is. With
others it is taken if it clears every threat by d_col + the monitor's margin, each threat
predicted at its constant 3-D velocity and escaping from the own UAV in its agreed sense, the
worse of the two (:meth:`LevelEscape.clearance`); else the best by that clearance of the escape,
the current plan and, when the member will not act on the own UAV (:meth:`LevelEscape.acts`),
the other sense.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drake_ca.core.config import EncounterConfig, as_vertical_config
from drake_ca.core.sensing import MonitorConfig
from drake_ca.core.vertical.escape import PREDICTION_AFTER_S, closest_approach_time
from drake_ca.core.vertical.level_plan import escape_from, worst_clearance
from drake_ca.core.vertical.levels import conflict_edges, order_keys
from drake_ca.core.vertical.monitor_rule import band_of

AT_CRUISE_M = 0.1
"""A UAV within this of its cruise altitude (and climbing slower than 0.5 m/s) is at cruise."""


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


def prediction_end(p_line, v_line, p_peer, v_peer, t: float) -> float:
    """The end of a prediction against a peer: its horizontal closest approach to the own nominal
    line (not before ``t``) + :data:`~drake_ca.core.vertical.escape.PREDICTION_AFTER_S`."""
    return max(closest_approach_time(p_line, v_line, p_peer, v_peer, t), t) + PREDICTION_AFTER_S


def line_coefficients(breaks, p_line, v_line, t_ref: float) -> np.ndarray:
    """``(S, 8, 3)`` normalised coefficients of the line ``p_line + v_line (t - t_ref)`` in x-y, 0 in z."""
    b = np.asarray(breaks, dtype=float)
    h = np.diff(b)
    c = np.zeros((len(h), 8, 3))
    c[:, 0, :2] = np.asarray(p_line, float) + np.asarray(v_line, float) * (b[:-1, None] - t_ref)
    c[:, 1, :2] = np.asarray(v_line, float) * h[:, None]
    return c


def line_3d(t0: float, t1: float, p, v):
    """The straight line ``p + v (t - t0)`` (3-D) as a one-segment world plan on [t0, max(t1, t0 + 1 s)]."""
    breaks = np.array([t0, max(t1, t0 + 1.0)])
    c = np.zeros((1, 8, 3))
    c[0, 0], c[0, 1] = np.asarray(p, float)[:3], np.asarray(v, float)[:3] * (breaks[1] - breaks[0])
    return breaks, c


def cruise_line(t: float, p_line, v_line, altitude_m: float):
    """The nominal line at the cruise altitude as a one-segment world plan from ``t``."""
    breaks = np.array([t, t + 1.0])
    c = line_coefficients(breaks, p_line, v_line, t)
    c[0, 0, 2] = altitude_m
    return breaks, c


class LevelEscape:
    """The escapes of one UAV of the levels (module docstring)."""

    def __init__(self, config: EncounterConfig, altitude_m: float) -> None:
        self._config, self._cfg, self._altitude_m = config, as_vertical_config(config), float(altitude_m)
        self.clear_m = self._cfg.collision_distance_m + MonitorConfig().margin_m
        """d_col + the monitor's margin: the clearance a plan must keep (m)."""

    def escape(self, t, view, q, p_line, v_line, climb_band_m, current, peers) -> dict | None:
        """The escape from view member ``q`` in the sense both agree on (:func:`escape_sense`).

        With other threats (view members whose lines conflict with the own by ``q``'s closest
        approach + :data:`PREDICTION_AFTER_S`), that escape is kept if it clears all of them by
        d_col + the monitor's margin; else the best by their smallest clearance (:meth:`clearance`)
        of it, the current plan and, when ``q`` will not act on the own UAV (:meth:`acts`), the
        other sense. None: keep the current plan.
        """
        current = current if current is not None else cruise_line(t, p_line, v_line, self._altitude_m)
        sense = escape_sense(view, q)
        esc, c = self._plan(t, view, q, sense, current, p_line, v_line, climb_band_m)
        threats = self.threats(view, q)
        if len(threats) > 1:
            best = self.clearance(esc.breaks_s, c, view, threats, t, p_line, v_line, climb_band_m)
            if best < self.clear_m:
                d_keep = self.clearance(*current, view, threats, t, p_line, v_line, climb_band_m)
                d_other = -math.inf
                if not self.acts(view, q, t, p_line, v_line, climb_band_m):  # q will not take the other role
                    other, c_other = self._plan(t, view, q, -sense, current, p_line, v_line, climb_band_m)
                    d_other = self.clearance(other.breaks_s, c_other, view, threats, t, p_line, v_line, climb_band_m)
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

    def clearance(self, breaks_s, coefficients, view: View, members, t, p_line, v_line, climb_band_m) -> float:
        """The own plan's smallest predicted distance to ``members``, each flying on at its constant
        velocity or escaping from the own UAV in the sense the two agree on (its push after the
        reaction time): the worse of the two, as the plan cannot know which each will do."""
        ends = [prediction_end(p_line, v_line, view.positions[i], view.velocities[i], t) for i in members]
        z_range = self._z_range(climb_band_m)
        g = self._cfg.vehicle.gravity_m_s2
        away = [-self._cfg.descent_push_g * g if escape_sense(view, i) > 0 else self._cfg.max_push_g * g
                for i in members]  # the member goes the other way: down when the own climbs
        p, v = view.positions[members], view.velocities[members]
        return min(
            worst_clearance(breaks_s, coefficients, p, v, t=t, t_end_s=ends, z_range_m=z_range),
            worst_clearance(breaks_s, coefficients, p, v, t=t, t_end_s=ends, z_range_m=z_range,
                            peers_a_m_s2=away, reaction_s=self._cfg.reaction_time_s),
        )

    def acts(self, view: View, q: int, t, p_line, v_line, climb_band_m) -> bool:
        """Whether member ``q`` will act on the own UAV: the two flying on at their constant 3-D
        velocities (as ``q``'s check of its own plan predicts the own UAV) come closer than
        d_col + the monitor's margin. A ``q`` already climbing or descending clear does not."""
        t_end = prediction_end(p_line, v_line, view.positions[q], view.velocities[q], t)
        line = line_3d(t, t_end, view.positions[0], view.velocities[0])
        return worst_clearance(*line, view.positions[[q]], view.velocities[[q]], t=t, t_end_s=[t_end],
                               z_range_m=self._z_range(climb_band_m)) < self.clear_m

    def _z_range(self, climb_band_m: float) -> tuple:
        """The altitudes a peer is predicted inside: the bands below and above the cruise altitude."""
        return (self._altitude_m - band_of(-1, self._cfg), self._altitude_m + band_of(1, self._cfg, climb_band_m))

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

    def threats(self, view: View, q: int) -> list:
        """``q`` and every other view member whose straight line conflicts with the own (at any
        range) no later than :data:`PREDICTION_AFTER_S` after ``q``'s closest approach: the
        threats this escape meets (a later one is decided against when it comes)."""
        edges = conflict_edges(view.positions[:, :2], view.velocities[:, :2], config=self._config)
        t_q = next((s for a, b, s in edges if a == 0 and b == q), None)
        if t_q is None:
            return [q]
        return [q] + sorted(b for a, b, s in edges if a == 0 and b != q and s <= t_q + PREDICTION_AFTER_S)

    def hold(self, t, p_line, v_line, peers) -> dict:
        """The decision to keep the nominal line (:meth:`escape` found no escape better)."""
        breaks, c = cruise_line(t, p_line, v_line, self._altitude_m)
        return {"breaks": breaks, "coefficients": c, "cluster": peers, "strategy": "hold", "role": 0,
                "magnitude": 0.0, "inputs": ()}


__all__ = ["AT_CRUISE_M", "LevelEscape", "View", "cruise_line", "escape_sense", "line_3d", "line_coefficients",
           "make_view", "prediction_end"]
