"""The levels' escape: what a UAV senses, the sense two UAVs agree on, and the escape among
several threats (docs/traffic.md, "Several threats"), in plain values.

:class:`LevelEscape` is what :class:`drake_ca.systems.level_decision.LevelDecider` asks when the own
UAV must escape from one member of its cluster (a member off its cruise altitude at the trigger,
or a newcomer its moved plan does not clear). The escape is the monitor's
(:func:`drake_ca.core.vertical.level_plan.escape_from`) in the sense both agree on
(:func:`escape_sense`). Its *threats* are that member and every other UAV whose straight line
conflicts with the own no later than :data:`~drake_ca.core.vertical.escape.PREDICTION_AFTER_S`
after the member's closest approach. A UAV at cruise between two of them, one agreed to pass
above it and one below, holds its altitude instead (:meth:`LevelEscape.between`). With the member
alone the escape is taken as it is. With others it is taken if it clears every threat by d_col +
the monitor's margin, where each threat
may be anywhere in the envelope of flying on at its constant 3-D velocity, levelling off,
escaping from the own UAV as it would plan it and, off its cruise altitude and on its way back to
it, returning there (:meth:`LevelEscape.clearance`). Else the UAV
takes the best by that clearance of: the escape, *bounded* escapes in the same sense that stop
part of the way to the band's edge (:data:`BOUNDED_FRACTIONS`: between two threats), the current
plan and, when the member will not act on the own UAV (:meth:`LevelEscape.acts`), the full and
bounded escapes in the other sense.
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
)
from drake_ca.core.vertical.level_plan import envelope_clearance, escape_from
from drake_ca.core.vertical.levels import conflict_edges, order_keys
from drake_ca.core.vertical.monitor_rule import band_of

BOUNDED_FRACTIONS = (0.05, 0.1, 0.15, 0.2, 0.3, 0.45, 0.65)
"""Where the bounded escapes stop: these fractions of the way from the own altitude to the band's
edge on their side (the full escape goes all the way)."""
TIE_VZ_M_S = 0.1
"""A UAV moving away from its cruise altitude faster than this (m/s) has begun a maneuver
(:func:`leaving`)."""
AT_CRUISE_M = 0.1
"""A UAV within this of its cruise altitude (and climbing slower than 0.5 m/s) is at cruise."""
NOISE_SIGMAS = 5.0
"""How many stds of a sensor's report noise the tests of a vertical state allow for
(:meth:`CruiseTolerance.for_noise`; the course wrap's 5 sigma, ``ProtocolConfig.wrap_deg``)."""


@dataclass(frozen=True)
class CruiseTolerance:
    """The thresholds of the tests of a UAV's vertical state (:func:`at_cruise`, :func:`leaving`,
    :func:`returning`, :func:`escape_sense`). They apply alike to the own state and to every
    peer's track, so that two UAVs test each other's states alike. The defaults are for perfect
    sensing; under noise a peer at cruise must read at cruise, and one at rest must not read as
    leaving, on every report (:meth:`for_noise`)."""

    altitude_m: float = AT_CRUISE_M
    """Within this of the cruise altitude is at it (m)."""
    leaving_m_s: float = TIE_VZ_M_S
    """Faster than this away from (or back to) the cruise altitude is leaving (returning) (m/s)."""
    climb_m_s: float = VERTICAL_SPEED_THRESHOLD_M_S
    """At cruise climbs or descends no faster than this (m/s)."""

    @classmethod
    def for_noise(cls, std_m: float, std_m_s: float) -> CruiseTolerance:
        """The thresholds for tracks of this altitude and climb-rate noise (m, m/s): each the
        perfect-sensing one or :data:`NOISE_SIGMAS` stds, the larger (0, 0: the defaults exactly)."""
        k = NOISE_SIGMAS
        return cls(altitude_m=max(AT_CRUISE_M, k * std_m), leaving_m_s=max(TIE_VZ_M_S, k * std_m_s),
                   climb_m_s=max(VERTICAL_SPEED_THRESHOLD_M_S, k * std_m_s))


EXACT = CruiseTolerance()
"""The thresholds for perfect sensing."""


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


def seen_by(view: View, i: int) -> tuple:
    """``(view, own)``: the view re-ordered as member ``i`` sees it (``i`` first, then the others in
    their order), and the own UAV's index in it (``peer_of`` is left empty: indices only)."""
    order = [i] + [k for k in range(len(view.positions)) if k != i]
    return View(view.positions[order], view.velocities[order], ()), order.index(0)


def escape_sense(view: View, q: int, altitude_m: float, tol: CruiseTolerance = EXACT) -> int:
    """The sense of the own escape from view member ``q``, agreed between the two.

    The higher one now climbs and the lower descends. At equal altitudes (within ``tol``'s
    altitude, :data:`AT_CRUISE_M` by default):

    1. one of the two *leaving* the cruise altitude (:func:`leaving`: a maneuver begun) goes on
       the way it goes (both leaving: the one climbing faster climbs);
    2. else (both at it, or braking back to it) the levels' order (the larger course climbs,
       :func:`drake_ca.core.vertical.levels.order_keys`).

    Both compute it from the same two states (exact with perfect sensing).

    Args:
        view: What the own UAV senses (index 0 itself).
        q: The view index of the other UAV.
        altitude_m: The cruise altitude (m).
        tol: The tests' thresholds (:class:`CruiseTolerance`).

    Returns:
        +1 (climb) or -1 (descend).
    """
    z, vz = view.positions[[0, q], 2], view.velocities[[0, q], 2]
    dz = float(z[0] - z[1])
    if abs(dz) > tol.altitude_m:
        return 1 if dz > 0.0 else -1
    away = [leaving(z[k], vz[k], altitude_m, tol) for k in (0, 1)]
    if any(away):
        return 1 if float(vz[0] - vz[1]) > 0.0 else -1
    keys = order_keys(view.positions[[0, q], :2], view.velocities[[0, q], :2])
    return 1 if keys[0] > keys[1] else -1


def at_cruise(z: float, vz: float, altitude_m: float, tol: CruiseTolerance = EXACT) -> bool:
    """Within :data:`AT_CRUISE_M` of the cruise altitude and climbing slower than the monitor's
    0.5 m/s (:data:`~drake_ca.core.vertical.escape.VERTICAL_SPEED_THRESHOLD_M_S`) (m, m/s), or
    within ``tol``'s thresholds."""
    return abs(z - altitude_m) <= tol.altitude_m and abs(vz) <= tol.climb_m_s


def leaving(z: float, vz: float, altitude_m: float, tol: CruiseTolerance = EXACT) -> bool:
    """Moving away from the cruise altitude (or off it, from exactly there) faster than
    :data:`TIE_VZ_M_S` (or ``tol``'s): a maneuver begun, not one braking back to it (m, m/s)."""
    return abs(vz) > tol.leaving_m_s and (z - altitude_m) * vz >= 0.0


def returning(z: float, vz: float, altitude_m: float, tol: CruiseTolerance = EXACT) -> bool:
    """Moving back towards the cruise altitude faster than :data:`TIE_VZ_M_S` (or ``tol``'s):
    the other way from :func:`leaving` (m, m/s)."""
    return abs(vz) > tol.leaving_m_s and (z - altitude_m) * vz < 0.0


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

    def __init__(self, config: EncounterConfig, altitude_m: float, tolerance: CruiseTolerance = EXACT) -> None:
        self._config, self._cfg, self._altitude_m = config, as_vertical_config(config), float(altitude_m)
        self.tolerance = tolerance
        """The thresholds of its tests of vertical states (:class:`CruiseTolerance`)."""
        self.clear_m = self._cfg.collision_distance_m + MonitorConfig().margin_m
        """d_col + the monitor's margin: the clearance a plan must keep (m)."""

    def escape(self, t, view, q, p_line, v_line, climb_band_m, current, peers) -> dict | None:
        """The escape from view member ``q`` in the sense both agree on (:func:`escape_sense`).

        Between two threats at cruise (:meth:`between`: one agreed to pass above, one below), a
        hold on the nominal line instead. With other threats (view members whose lines conflict
        with the own by ``q``'s closest approach + :data:`PREDICTION_AFTER_S`), that escape is
        kept if it clears all of them by
        d_col + the monitor's margin; else the best by their smallest clearance (:meth:`clearance`;
        ties: the earlier) of it, the bounded escapes in its sense, the current plan (kept on a
        tie) and, when ``q`` will not act on the own UAV (:meth:`acts`), the full and bounded
        escapes in the other sense. None: keep the current plan.
        """
        threats = self.threats(view, q)
        if len(threats) > 1 and self.between(view, threats, t, p_line, v_line, climb_band_m):
            return self.hold(t, p_line, v_line, peers)
        current = current if current is not None else cruise_line(t, p_line, v_line, self._altitude_m)
        sense = escape_sense(view, q, self._altitude_m, self.tolerance)
        esc, c = self._plan(t, view, q, sense, current, p_line, v_line, climb_band_m)
        if len(threats) > 1:
            escapes = {i: (self.escape_of(view, i, t, climb_band_m),) for i in threats}  # the same for every option

            def score(plan):
                return self.clearance(*plan, view, threats, t, p_line, v_line, climb_band_m, escapes=escapes)

            best = score((esc.breaks_s, c))
            if best < self.clear_m:
                senses = (sense,) if self.acts(view, q, t, p_line, v_line, climb_band_m) else (sense, -sense)
                options = [(best, 0, esc, c, sense)]
                for s_ in senses:  # the full escape, then the bounded ones, nearest first
                    plans = [] if s_ == sense else [self._plan(t, view, q, s_, current, p_line, v_line, climb_band_m)]
                    plans += [self._plan(t, view, q, s_, current, p_line, v_line, climb_band_m, limit_m=z)
                              for z in self._limits(view, s_, climb_band_m)]
                    options += [(score((e.breaks_s, ce)), len(options), e, ce, s_) for e, ce in plans]
                d_keep = score(current)
                d, _, e, ce, s_ = max(options, key=lambda o: (o[0], -o[1]))
                if d_keep >= d:
                    return None
                esc, c, sense = e, ce, s_
        return {
            "breaks": esc.breaks_s,
            "coefficients": c,
            "cluster": peers,
            "strategy": "escape",
            "role": sense,
            "magnitude": esc.push_m_s2 / self._cfg.vehicle.gravity_m_s2,
            "inputs": (),
        }

    def clearance(self, breaks_s, coefficients, view: View, members, t, p_line, v_line, climb_band_m, *,
                  escaping: bool = True, escapes: dict | None = None) -> float:
        """The own plan's smallest predicted distance to ``members``, each anywhere between flying
        on at its constant climb rate, levelling off now (a member at the end of its maneuver, or
        braking back to its cruise altitude) and, with ``escaping``, escaping from the own UAV in
        the sense the two agree on (:meth:`escape_of`; ``escapes``: the escapes to predict instead, a
        tuple of plans by member, as when the caller scores several own plans), and, for a member
        that may be returning, at its cruise altitude (:meth:`return_to`): the envelope of them
        (:func:`~drake_ca.core.vertical.level_plan.envelope_clearance`), as the plan cannot know
        what each will do."""
        z_range, d = self._z_range(climb_band_m), math.inf
        for i in members:
            t_end = prediction_end(p_line, v_line, view.positions[i], view.velocities[i], t)
            plans = ()
            if escaping:
                plans = escapes[i] if escapes is not None else (self.escape_of(view, i, t, climb_band_m),)
            d = min(d, envelope_clearance(breaks_s, coefficients, view.positions[i], view.velocities[i], t=t,
                                          t_end_s=t_end, z_range_m=z_range, peer_plans=plans,
                                          return_to_m=self.return_to(view, i)))
        return d

    def return_to(self, view: View, i: int) -> float | None:
        """The cruise altitude when member ``i`` is returning to it: off it (beyond
        :data:`AT_CRUISE_M`) and on its way back, faster than :data:`TIE_VZ_M_S`. Every plan of the
        vertical family ends with that return, which accelerates and which neither its constant
        climb rate nor levelling off predicts; else None. A member still holding is not: its
        return is checked against the UAVs it meets before it begins
        (:meth:`drake_ca.systems.level_decision.LevelDecider.wait_to_return`), and predicting it
        anyway makes a UAV at cruise between two holders escape into one of them."""
        z, vz = float(view.positions[i, 2]), float(view.velocities[i, 2])
        if abs(z - self._altitude_m) <= self.tolerance.altitude_m or not returning(z, vz, self._altitude_m, self.tolerance):
            return None
        return self._altitude_m

    def escape_of(self, view: View, i: int, t, climb_band_m, sense: int | None = None) -> tuple:
        """Member ``i``'s escape from the own UAV as ``i`` would plan it (:func:`escape_from` in the
        sense the two agree on, or in ``sense`` (+1 up, -1 down), from its state now at no
        acceleration, on its straight line): its world plan ``(breaks, coefficients)``."""
        p, v = view.positions[i], view.velocities[i]
        sense = -escape_sense(view, i, self._altitude_m, self.tolerance) if sense is None else sense
        breaks, line = line_3d(t, t + 1.0, p, v)
        esc, c = escape_from(t=t, breaks_s=breaks, coefficients=line, p_line=p[:2], v_line=v[:2],
                             p_oth=view.positions[0], v_oth=view.velocities[0],
                             sense=sense, config=self._config,
                             altitude_m=self._altitude_m, climb_band_m=climb_band_m)
        return esc.breaks_s, c

    def between(self, view: View, threats, t, p_line, v_line, climb_band_m, *, mutual: bool = True) -> bool:
        """Whether the own UAV, at cruise, is between its threats: of those that may act on it
        (:meth:`acts`), one has agreed to pass above it and another below (:func:`escape_sense`).
        Each of them escapes from it in the sense the two agree on, so either escape of the own
        UAV would cross one of them; it holds its altitude, and they pass on either side.

        Not when one of them, level with the own UAV, is between its own threats as well (seen
        from its state, with the own UAV its first threat; ``mutual``): it holds too, and two
        level UAVs cannot both hold."""
        if not self._at_rest_at_cruise(view, 0):
            return False
        acting = [i for i in threats if self.acts(view, i, t, p_line, v_line, climb_band_m)]
        if len({escape_sense(view, i, self._altitude_m, self.tolerance) for i in acting}) < 2:
            return False
        for i in acting if mutual else ():
            if self._at_rest_at_cruise(view, i):
                seen, own = seen_by(view, i)
                theirs = self.threats(seen, own)
                if len(theirs) > 1 and self.between(seen, theirs, t, seen.positions[0, :2], seen.velocities[0, :2],
                                                    climb_band_m, mutual=False):
                    return False
        return True

    def _at_rest_at_cruise(self, view: View, i: int) -> bool:
        return at_cruise(float(view.positions[i, 2]), float(view.velocities[i, 2]), self._altitude_m, self.tolerance)

    def acts(self, view: View, q: int, t, p_line, v_line, climb_band_m) -> bool:
        """Whether member ``q`` may act on the own UAV: the own UAV flying on at its constant 3-D
        velocity (as ``q``'s check of its own plan predicts it) and ``q`` flying on or levelling off
        (:meth:`clearance` without the escape) come closer than d_col + the monitor's margin. Only
        a ``q`` clear either way (climbing or descending clear, and clear were it to stop there)
        does not."""
        t_end = prediction_end(p_line, v_line, view.positions[q], view.velocities[q], t)
        line = line_3d(t, t_end, view.positions[0], view.velocities[0])
        return self.clearance(*line, view, [q], t, p_line, v_line, climb_band_m, escaping=False) < self.clear_m

    def _limits(self, view: View, sense: int, climb_band_m: float) -> list:
        """The altitudes a bounded escape in ``sense`` stops at: :data:`BOUNDED_FRACTIONS` of the
        way from the own altitude to that side of the band (those beyond the own altitude)."""
        z0 = float(view.positions[0, 2])
        edge = self._altitude_m + sense * band_of(sense, self._cfg, climb_band_m)
        return [z0 + f * (edge - z0) for f in BOUNDED_FRACTIONS if sense * (edge - z0) * f > 0.0]

    def _z_range(self, climb_band_m: float) -> tuple:
        """The altitudes a peer is predicted inside: the bands below and above the cruise altitude."""
        return (self._altitude_m - band_of(-1, self._cfg), self._altitude_m + band_of(1, self._cfg, climb_band_m))

    def _plan(self, t, view, q, sense, current, p_line, v_line, climb_band_m, limit_m=None) -> tuple:
        """:func:`escape_from` member ``q`` in ``sense`` from the plan ``current`` (``limit_m``: a
        bounded escape's stop)."""
        return escape_from(
            limit_m=limit_m,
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


__all__ = ["AT_CRUISE_M", "BOUNDED_FRACTIONS", "EXACT", "NOISE_SIGMAS", "TIE_VZ_M_S", "CruiseTolerance", "LevelEscape", "View", "at_cruise", "cruise_line", "escape_sense",
           "leaving", "line_3d", "line_coefficients", "make_view", "prediction_end", "returning", "seen_by"]
