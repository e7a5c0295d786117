"""The plans of the altitude levels: two shapes, every UAV of a cluster flies one of them scaled.

A cluster of m >= 3 UAVs (:mod:`drake_ca.core.vertical.levels`) decides together at ``t_d``; its
first conflict is at ``t_c``. Two **shapes** are planned from rest at the cruise altitude by
:func:`drake_ca.core.vertical.escape.plan_escape` (offsets, cruise 0):

* the **climb** C(t) of the top level: after the reaction time a push at ``max_push_g``, held
  until ``t_c`` or until braking at push / ``brake_ratio`` would just reach the climb band, then
  that braking to rest, a hold, and the rest-to-rest septic back to the cruise altitude;
* the **descent** D(t) of the bottom level: the same down, pushing and braking at the climb's
  braking, push / ``brake_ratio`` (5 / 6 g: rotors at 17 % and 183 % of hover thrust), to keep to
  the band below (the ground side, ``altitude_band_m``). Not the two-UAV descender's 0.9 g: the
  tracking controllers command no less than 2 % of the rotors' 8 m g (0.84 g down,
  :class:`drake_ca.core.gains.TrackingGains`), which a push held for a second shows (0.28 m
  behind its plan at 8 UAVs), and a 0.83 g descent leaves them that margin.

Both hold until the cluster's last conflict plus ``hold_factor`` x tau (tau = ``t_c - t_d - t_r``,
as the step profile's), then return. At ``t_c`` the m **levels** are evenly spaced from the
bottom of the descent to the top of the climb (:func:`level_altitudes`): x_k = -D_c + k (C_c +
D_c) / (m - 1). UAV k flies C scaled by x_k / C_c if x_k >= 0, else D scaled by |x_k| / D_c: the
pushes, brakes and the return scale with it, the breaks do not. So every climber is a multiple
of one curve, every descender of another, and the order of the UAVs in altitude is the order of
their levels at every instant, inside the band, with every acceleration at most the top's or the
bottom's. With m = 2 this would be a climb against a descent; the decision keeps the committed
two-UAV plan there instead.

:func:`escape_from` is the plan when the levels cannot be shared (a UAV already off its cruise
altitude): the monitor's escape from the current state (docs/safety.md, "Monitor"), in a sense
the caller agrees with the threat (the pipeline's levels decision: the higher one
climbs).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_ca.core.config import EncounterConfig, as_vertical_config
from drake_ca.core.vertical.escape import (
    Escape,
    closest_approach_time,
    escape_coefficients,
    evaluate,
    plan_escape,
)
from drake_ca.core.vertical.monitor_rule import band_of


@dataclass(frozen=True)
class LevelShapes:
    """The two shapes of one cluster's decision (module docstring) and their offsets at ``t_c``."""

    climb: Escape
    descent: Escape
    climb_at_cpa_m: float
    """C(t_c) >= 0."""
    descent_at_cpa_m: float
    """-D(t_c) >= 0: the depth of the descent at t_c."""

    def __deepcopy__(self, memo) -> LevelShapes:
        return self  # immutable by convention


def _offset(escape: Escape, t: float) -> float:
    return float(evaluate(escape.breaks_s, escape.z_coefficients[:, :, None], [t])[0, 0])


def level_shapes(
    *,
    t_decision_s: float,
    t_cpa_s: float,
    t_last_s: float,
    config: EncounterConfig,
    climb_band_m: float,
) -> LevelShapes:
    """The climb and descent shapes of one cluster's decision (module docstring).

    Args:
        t_decision_s: The cluster's decision instant (s, absolute).
        t_cpa_s: Its first predicted conflict (s, absolute).
        t_last_s: Its last predicted conflict (s, absolute); the hold lasts past it.
        config: The encounter's settings (vertical family: pushes, brake ratio, band below).
        climb_band_m: The band above the cruise altitude (m).

    Returns:
        The :class:`LevelShapes`, offsets from the cruise altitude.
    """
    cfg = as_vertical_config(config)
    g = cfg.vehicle.gravity_m_s2
    tau = max(t_cpa_s - t_decision_s - cfg.reaction_time_s, 0.0)
    hold = max(t_last_s - t_cpa_s, 0.0) + cfg.hold_factor * max(tau, cfg.reaction_time_s)
    common = dict(
        t0_s=t_decision_s,
        z0_m=0.0,
        vz0_m_s=0.0,
        az0_m_s2=0.0,
        t_cpa_s=t_cpa_s,
        reaction_s=cfg.reaction_time_s,
        hold_s=hold,
        cruise_altitude_m=0.0,
    )
    up = cfg.max_push_g * g
    cut = up / cfg.brake_ratio
    climb = plan_escape(sense=1, push_m_s2=up, brake_m_s2=cut, band_m=climb_band_m, **common)
    descent = plan_escape(
        sense=-1, push_m_s2=cut, brake_m_s2=cut, band_m=cfg.altitude_band_m, **common
    )
    return LevelShapes(
        climb, descent, max(_offset(climb, t_cpa_s), 0.0), max(-_offset(descent, t_cpa_s), 0.0)
    )


def level_altitudes(m: int, shapes: LevelShapes) -> np.ndarray:
    """The m levels' offsets at the first conflict.

    Args:
        m: The cluster's size (>= 2).
        shapes: Its :class:`LevelShapes`.

    Returns:
        ``(m,)`` offsets from the cruise altitude (m), lowest first, evenly spaced from -D(t_c)
        to C(t_c).

    Raises:
        ValueError: ``m`` < 2.
    """
    if m < 2:
        raise ValueError(f"m={m!r}: levels need at least 2 UAVs")
    lo, hi = -shapes.descent_at_cpa_m, shapes.climb_at_cpa_m
    return lo + (hi - lo) * np.arange(m) / (m - 1)


def level_spacing_m(m: int, shapes: LevelShapes) -> float:
    """The spacing of the m levels at the first conflict (m): (C(t_c) + D(t_c)) / (m - 1).

    Args:
        m: The cluster's size (>= 2).
        shapes: Its :class:`LevelShapes`.

    Returns:
        The vertical distance between neighbouring levels at t_c (m).
    """
    return (shapes.climb_at_cpa_m + shapes.descent_at_cpa_m) / (m - 1)


def level_plan(rank: int, m: int, shapes: LevelShapes) -> tuple:
    """The plan of the UAV of one rank: its shape scaled to its level (module docstring).

    Args:
        rank: The UAV's rank, 0 the lowest level.
        m: The cluster's size.
        shapes: The cluster's :class:`LevelShapes`.

    Returns:
        ``(breaks (S + 1,), z offsets (S, 8) normalised, role, push)``: ``role`` +1 climbs, -1
        descends, 0 stays at the cruise altitude (a level at exactly 0); ``push`` is the signed
        push (m/s^2, the scale times the shape's push).

    Raises:
        ValueError: ``rank`` outside ``[0, m - 1]``.
    """
    if not 0 <= rank < m:
        raise ValueError(f"rank={rank!r} is outside [0, {m - 1}]")
    x = float(level_altitudes(m, shapes)[rank])
    if x > 0.0 and shapes.climb_at_cpa_m > 0.0:
        shape, scale, role = shapes.climb, x / shapes.climb_at_cpa_m, 1
    elif x < 0.0 and shapes.descent_at_cpa_m > 0.0:
        shape, scale, role = shapes.descent, -x / shapes.descent_at_cpa_m, -1
    else:
        shape, scale, role = shapes.climb, 0.0, 0
    return shape.breaks_s.copy(), shape.z_coefficients * scale, role, role * scale * shape.push_m_s2


def escape_from(
    *,
    t: float,
    breaks_s,
    coefficients,
    p_line,
    v_line,
    p_oth,
    v_oth,
    sense: int,
    config: EncounterConfig,
    altitude_m: float,
    climb_band_m: float,
    limit_m: float | None = None,
) -> tuple:
    """A new own plan from the current one's state: the monitor's escape in ``sense``.

    Full push, held through the threat's horizontal closest approach (from constant velocity),
    cut by the band of that side, braking at push / ``brake_ratio``, a hold of ``hold_factor`` x
    the time to go, and the return. A descent that would leave the band below even without a push
    (begun fast near its bottom) brakes harder, as little as stops at the band, at most at the
    climb's push (``max_push_g``).

    Args:
        t: Now (s, absolute).
        breaks_s: The current own plan's breaks (s).
        coefficients: Its normalised world coefficients ``(S, 8, 3)``, absolute z.
        p_line: The own nominal line's horizontal position at ``t`` (m).
        v_line: Its horizontal velocity (m/s).
        p_oth: The threat's position (m; its x-y is used).
        v_oth: The threat's velocity (m/s; its x-y is used).
        sense: +1 climbs, -1 descends.
        config: The encounter's settings (vertical family).
        altitude_m: The cruise altitude (m).
        climb_band_m: The band above the cruise altitude (m; 0: the config's band).
        limit_m: The altitude the push is cut at instead of that side of the band (m, absolute;
            a *bounded* escape, stopping between two threats); None: the band.

    Returns:
        ``(escape, world coefficients (S, 8, 3))``: the :class:`Escape` and its plan in world
        coordinates.

    Raises:
        ValueError: ``sense`` not +1 or -1.
    """
    if sense not in (1, -1):
        raise ValueError(f"sense={sense!r} must be +1 or -1")
    cfg = as_vertical_config(config)
    g = cfg.vehicle.gravity_m_s2
    z0, vz0, az0 = (float(evaluate(breaks_s, coefficients, [t], k)[0, 2]) for k in (0, 1, 2))
    t_cpa = max(closest_approach_time(p_line, v_line, p_oth, v_oth, t), t)
    push = (cfg.max_push_g if sense > 0 else cfg.descent_push_g) * g
    esc = plan_escape(
        t0_s=t,
        z0_m=z0,
        vz0_m_s=vz0,
        az0_m_s2=az0,
        sense=sense,
        push_m_s2=push,
        brake_m_s2=push / cfg.brake_ratio,
        t_cpa_s=t_cpa,
        reaction_s=cfg.reaction_time_s,
        hold_s=cfg.hold_factor * max(t_cpa - t, cfg.reaction_time_s),
        cruise_altitude_m=altitude_m,
        band_m=band_of(sense, cfg, climb_band_m) if limit_m is None else sense * (float(limit_m) - altitude_m),
        reverse_fully=True,
        # a descent begun fast near the band's bottom brakes as hard as a climb pushes (the ground)
        max_brake_m_s2=cfg.max_push_g * g if sense < 0 else None,
    )
    return esc, escape_coefficients(esc, p_line, v_line, t)


CHOICE_STEP_S = 0.02
"""The sampling of :func:`envelope_clearance` (s): it ranks plans, a few cm of path at the speeds."""


def envelope_clearance(breaks_s, coefficients, peer_p, peer_v, *, t: float, t_end_s: float, z_range_m,
                       peer_plans=(), return_to_m: float | None = None) -> float:
    """The smallest predicted 3-D distance from an own plan to a peer whose altitude is anywhere
    in the *envelope* of its predictions.

    The peer flies on its straight horizontal line ``peer_p + peer_v (s - t)``. Its altitude at
    each instant is anywhere between the lowest and the highest of: its constant climb rate (held
    inside ``z_range_m``: a climbing peer stops at the top of its band, not above it), its
    altitude now (levelling off), and the altitude of each plan in ``peer_plans``. So a peer doing
    anything in between (braking earlier than a full escape, say) is covered too: the own plan
    counts as clear of it only outside that envelope (with ``return_to_m``, that altitude too).
    Sampled every :data:`CHOICE_STEP_S` from ``t`` to ``t_end_s``.

    Args:
        breaks_s: The own plan's breaks (s).
        coefficients: Its normalised world coefficients ``(S, 8, 3)``, absolute z.
        peer_p: The peer's position at ``t`` (m, 3-D).
        peer_v: Its velocity (m/s, 3-D).
        t: Now (s).
        t_end_s: The end of the prediction (s, absolute).
        z_range_m: ``(lowest, highest)`` altitude of the constant climb rate's prediction (m).
        peer_plans: World plans ``(breaks, coefficients)`` the peer may fly (their altitudes).
        return_to_m: An altitude the peer may be at from now on (m; its cruise altitude, when it
            may be returning there); None: none.

    Returns:
        The smallest distance (m).
    """
    p, v = np.asarray(peer_p, float), np.asarray(peer_v, float)
    tt = np.linspace(t, max(t_end_s, t + CHOICE_STEP_S), max(int(np.ceil((t_end_s - t) / CHOICE_STEP_S)), 1) + 1)
    own = evaluate(breaks_s, coefficients, tt)
    z = [np.clip(p[2] + v[2] * (tt - t), *z_range_m), np.full(len(tt), p[2])]
    z += [evaluate(b, c, tt)[:, 2] for b, c in peer_plans]
    if return_to_m is not None:
        z.append(np.full(len(tt), float(return_to_m)))
    lo, hi = np.min(z, axis=0), np.max(z, axis=0)
    dz = np.maximum(np.maximum(lo - own[:, 2], own[:, 2] - hi), 0.0)
    dxy = own[:, :2] - (p[:2] + v[:2] * (tt - t)[:, None])
    return float(np.sqrt(np.min(np.einsum("ij,ij->i", dxy, dxy) + dz * dz)))


__all__ = [
    "CHOICE_STEP_S",
    "LevelShapes",
    "envelope_clearance",
    "escape_from",
    "level_altitudes",
    "level_plan",
    "level_shapes",
    "level_spacing_m",
]
