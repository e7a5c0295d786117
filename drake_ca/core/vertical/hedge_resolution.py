"""The hedge's resolution (docs/protocol.md, "The protocols"), in plain values.

After a hedged decision each UAV watches the peer's climb rate until it tells apart the
candidates that call for different actions (by :data:`HEDGE_CONFIDENCE_M_S`): a level peer
(straight, ORCA, a peer that has not decided) and each level's push. A peer climbing at a higher
level's push sends the own UAV down; a level peer, or one at a lower level's push, sends it up at
the upper's push (the top keeps its push); a peer at the own level (a tie: two identities not
heard, the course rule's roles disagree, or two middles whose courses both lie at the wrap) is
ordered by who pushed first, the later one descending, or by the SC reference rule where the two
pushes began too close together to tell.

The peer's level is read from its climb since its own onset (the first report of its current run
of |vz| above :data:`VERTICAL_SPEED_THRESHOLD_M_S`), not from the own decision time: a twin's
noisy range crosses R_req at another instant than the own one (far apart at small angles, where
the closing speed is small), so it may push well before or after the own UAV. While the peer has
not pushed, the candidates are timed from the own push; a lower level that so reads the peer as
level climbs at once, and watches until the predicted closest approach for a twin that decided
later: if that one's push then shows, the lower level descends where its climb would not keep
clear of it. With three levels, a peer whose course is not near the wrap cannot be the middle,
so the bottom does not read a peer of its own that climbs at about half a level's push as one.
"""

from __future__ import annotations

import math
from dataclasses import replace

from drake_ca.core.config import VerticalEncounterConfig
from drake_ca.core.maneuvers import sees_other_on_left
from drake_ca.core.vertical.escape import (
    VERTICAL_SPEED_THRESHOLD_M_S,
    closest_approach_time,
    evaluate,
)
from drake_ca.core.vertical.level_plan import escape_from
from drake_ca.core.vertical.monitor_rule import Action, MonitorState, band_of

HEDGE_LAG_S = 0.01
"""A push shows in the reports this much later than planned (a sensor tick, and the flown climb
rate follows the plan's with a few ms of lag); half of it centres a peer's onset."""
HEDGE_CONFIDENCE_M_S = 2.0 * VERTICAL_SPEED_THRESHOLD_M_S
"""The hedge resolves once the candidate climb rates are this far apart (a two-sided 5 sigma test
of the nominal vz noise); the peer is the candidate whose band, between midpoints, holds its rate."""
ONSET_ORDER_S = 0.04
"""Two pushes of one level that began closer together than this are a tie for the SC reference
rule; farther apart, the later one descends (each UAV's estimate of the other's push start is off
by at most about a sensor tick, so beyond this the two agree on the order)."""
MIDDLE_COURSE_MARGIN_DEG = 3.0
"""With three levels, a peer whose reported course is farther than ``wrap_deg`` plus this from the
0/360 deg wrap cannot be the middle (the middle is the UAV whose own course is within
``wrap_deg`` of it): about 9 sigma of the nominal course noise at 16.67 m/s, 5 sigma at 10 m/s."""
LEVEL_NAMES = {1: "top", 2: "middle", -1: "bottom"}
"""A decision record's role -> its level (:data:`drake_ca.core.vertical.family.MIDDLE` is 2)."""


def _resolution_candidates(levels: dict, own: str, agreed_roles: bool, peer_levels=None) -> list:
    """``[(rate factor in g, action)]`` of every peer the own UAV may face, sorted by rate: a level
    peer (0 g) and each level's push (of ``peer_levels`` only, when given). The own level is a tie
    where two UAVs can share it: the top (two unheard identities, or the course rule's order
    misread), the bottom of two observed levels (the course rule's roles disagree), and the middle
    of three when the peer may be a middle too (both courses near the wrap: ``peer_levels`` holds
    it); with identities the lower levels are never shared, so their resolution waits only for
    the candidates it acts on."""
    shared = (own == "top" or (own == "bottom" and not agreed_roles and "middle" not in levels)
              or (own == "middle" and (peer_levels is None or own in peer_levels)))
    out = [(0.0, "climb")]
    for name, g in levels.items():
        if peer_levels is not None and name not in peer_levels:
            continue
        if name == own:
            if shared:
                out.append((g, "tie"))
        else:
            out.append((g, "descend" if g > levels[own] else "climb"))
    return sorted(out)


def _classify(cands: list, rate: float) -> str:
    """The action of the candidate whose band (between the midpoints of neighbours that act
    differently) holds ``rate``."""
    for (r, act), nxt in zip(cands[:-1], cands[1:], strict=True):
        if act != nxt[1] and rate < 0.5 * (r + nxt[0]):
            return act
        if act == nxt[1] and rate < nxt[0]:  # inside a run of one action: it is that action
            return act
    return cands[-1][1]


def _onset(mon: MonitorState, t_report: float, vz: float) -> float:
    """The peer's onset after this report: kept while its |vz| stays above the threshold, this
    report's time at the first one above, NaN below (a noise spike does not stay an onset)."""
    if abs(vz) <= VERTICAL_SPEED_THRESHOLD_M_S:
        return math.nan
    return t_report if math.isnan(mon.peer_onset_s) else mon.peer_onset_s


def resolve_hedge(mon: MonitorState, decision_time_s: float, *, t: float, p_line, v_line, p_oth, v_oth, own_p,
                  own_v, config: VerticalEncounterConfig, levels: dict, agreed_roles: bool,
                  latency_s: float, altitude_m: float, climb_band_m: float = 0.0,
                  wrap_deg: float | None = None) -> Action | None:
    """The hedge's resolution at this check (module docstring), or None: nothing changes yet.
    ``levels``: each level's first push in g (``top``, ``bottom`` and, with three levels,
    ``middle``); the own level is ``mon.hedge_pending``'s; ``agreed_roles`` (a broadcast
    identity): no lower level is shared; ``wrap_deg`` (three levels): the peer is no middle
    candidate when its reported course is farther than ``wrap_deg`` +
    :data:`MIDDLE_COURSE_MARGIN_DEG` from the wrap (a peer of its own climbing at about half a
    level's push is then a level peer to the bottom, not a middle twin to descend from). An
    :class:`Action` without an escape only updates the memory (the peer's onset, or the end of a
    watch)."""
    cfg = config
    g = cfg.vehicle.gravity_m_s2
    own = LEVEL_NAMES[mon.hedge_pending]
    vz = float(v_oth[2])
    t_report = t - latency_s
    push_s = decision_time_s + cfg.reaction_time_s  # the own first push
    t_cpa = max(closest_approach_time(p_line, v_line, p_oth, v_oth, t), t)
    onset = _onset(mon, t_report, vz)
    changed = not (onset == mon.peer_onset_s or (math.isnan(onset) and math.isnan(mon.peer_onset_s)))
    if changed:
        mon = replace(mon, peer_onset_s=onset)
    kw = dict(t=t, p_line=p_line, v_line=v_line, p_oth=p_oth, v_oth=v_oth, config=cfg, altitude_m=altitude_m,
              climb_band_m=climb_band_m, separation_m=float(math.hypot(*(p_oth[0:2] - own_p))))
    watching = not math.isnan(mon.watch_until_s)
    if watching and t > mon.watch_until_s:
        return Action(replace(mon, hedge_pending=0, watch_until_s=math.nan, escapes_off=True))
    pending = Action(mon) if changed else None
    peer_levels = None
    if wrap_deg is not None and "middle" in levels:
        course = math.degrees(math.atan2(float(v_oth[1]), float(v_oth[0]))) % 360.0
        if min(course, 360.0 - course) > wrap_deg + MIDDLE_COURSE_MARGIN_DEG:
            peer_levels = tuple(name for name in levels if name != "middle")
    cands_g = _resolution_candidates(levels, own, agreed_roles, peer_levels)
    if math.isnan(onset):
        if watching:
            return pending
        # the peer has not pushed: time the candidates from the own push (a twin in step)
        dt = max(t_report - push_s - HEDGE_LAG_S, 0.0)
        rate = 0.0
        if own == "top" and t_report - push_s < _tie_wait_s(levels[own] * g):
            return pending  # a top twin pushing just after it would be a tie: wait (the top climbs)
    else:
        dt = t_report - onset + 0.5 * HEDGE_LAG_S
        rate = vz - math.copysign(VERTICAL_SPEED_THRESHOLD_M_S, vz)
    cands = [(r * g * dt, action) for r, action in cands_g]
    cuts = [(a[0], b[0]) for a, b in zip(cands[:-1], cands[1:], strict=True) if a[1] != b[1]]
    if any(hi - lo < HEDGE_CONFIDENCE_M_S for lo, hi in cuts):
        return pending
    action = _classify(cands, rate)
    if action == "tie":
        action = _tie(mon, own_p, own_v, p_oth, v_oth, push_s=push_s, dt=dt, rate=rate,
                      level_m_s2=levels[own] * g)
    if watching:  # a lower level already climbing: a later push of a twin shows
        if action != "descend":
            return Action(replace(mon, hedge_pending=0, watch_until_s=math.nan, escapes_off=True))
        z_own = float(evaluate(mon.breaks_s, mon.coefficients, [t_cpa], 0)[0, 2])
        z_peer = _peer_altitude_at(p_oth, vz, rate / dt if dt > 0 else 0.0, t_report, t_cpa,
                                   ceiling_m=altitude_m + band_of(1, cfg, climb_band_m))
        if z_own - z_peer > cfg.vehicle.collision_distance_m:  # the own climb keeps above it
            return Action(replace(mon, hedge_pending=0, watch_until_s=math.nan, escapes_off=True))
        return _resolved(mon=mon, sense=-1, **kw)
    if own == "top" and action == "climb":  # the top keeps its climb: its peer is below, or level
        return Action(replace(mon, hedge_pending=0, escapes_off=True))
    resolved = _resolved(mon=mon, sense=1 if action == "climb" else -1, **kw)
    if action == "climb" and math.isnan(onset):  # read as level before any push showed: watch
        return replace(resolved, state=replace(resolved.state, hedge_pending=mon.hedge_pending,
                                               watch_until_s=t_cpa))
    return resolved


def _tie_wait_s(level_m_s2: float) -> float:
    """After the own push, how long a level peer must stay level before it is not a twin of the own
    level that pushed up to :data:`ONSET_ORDER_S` later (its onset, a tick late, then shows)."""
    return ONSET_ORDER_S + 2.0 * HEDGE_LAG_S + VERTICAL_SPEED_THRESHOLD_M_S / level_m_s2


def _tie(mon: MonitorState, own_p, own_v, p_oth, v_oth, *, push_s: float, dt: float, rate: float,
         level_m_s2: float) -> str:
    """Both at the own level: the one that pushed later descends (it is below and slower); pushes
    less than :data:`ONSET_ORDER_S` apart go to the SC reference rule's winner, who climbs."""
    # the peer's push began its climb-to-threshold time before its onset
    peer_push_s = mon.peer_onset_s - VERTICAL_SPEED_THRESHOLD_M_S / level_m_s2
    if peer_push_s < push_s - ONSET_ORDER_S:
        return "descend"
    if peer_push_s > push_s + ONSET_ORDER_S:
        return "climb"
    return "climb" if sees_other_on_left(own_p, own_v, p_oth[0:2], v_oth[0:2]) else "descend"


def _peer_altitude_at(p_oth, vz: float, accel_m_s2: float, t_report: float, t_cpa: float, *,
                      ceiling_m: float) -> float:
    """The peer's altitude at ``t_cpa``, going on at its measured climb acceleration (a twin's
    push goes on: its constant climb rate would understate it), up to the climbers' ceiling."""
    h = max(t_cpa - t_report, 0.0)
    return min(float(p_oth[2]) + vz * h + 0.5 * max(accel_m_s2, 0.0) * h * h, max(ceiling_m, float(p_oth[2])))


def _resolved(*, mon: MonitorState, sense: int, t: float, p_line, v_line, p_oth, v_oth,
              config: VerticalEncounterConfig, altitude_m: float, climb_band_m: float, separation_m: float,
              strategy: str = "resolve") -> Action:
    """The resolution to ``sense`` at ``t``: the family's full push that way (a reaction time on),
    held through the closest approach, then back to the cruise altitude (the monitor's escape)."""
    esc, c = escape_from(t=t, breaks_s=mon.breaks_s, coefficients=mon.coefficients, p_line=p_line,
                         v_line=v_line, p_oth=p_oth, v_oth=v_oth, sense=sense, config=config,
                         altitude_m=altitude_m, climb_band_m=climb_band_m)
    g = config.vehicle.gravity_m_s2
    record = dict(time_s=t, active=True, strategy=strategy, magnitude=esc.push_m_s2 / g, role=sense,
                  is_reference=sense > 0, inputs=(), separation_m=separation_m,
                  breaks_s=tuple(esc.breaks_s.tolist()))
    return Action(replace(mon, breaks_s=esc.breaks_s, coefficients=c, hedge_pending=0, escapes_off=True),
                  esc, c, record)


__all__ = ["HEDGE_CONFIDENCE_M_S", "HEDGE_LAG_S", "LEVEL_NAMES", "MIDDLE_COURSE_MARGIN_DEG", "ONSET_ORDER_S",
           "resolve_hedge"]
