"""The decision's trigger over a UAV's tracks: which peer is the threat now (plain floats, no Drake).

:class:`drake_ca.systems.decision.DecisionSystem` asks :func:`find_threat` at each check. A peer is a
threat when it is within the detection range and a conflict is predicted
(:func:`drake_ca.core.encounter.trigger_prediction`); of the threats, the one with the smallest
predicted time to the closest approach (ties: the first listed). With the alert confirmation
(``ProtocolConfig.alert_reports`` = N > 1) a conflict in the margin (d_col to d_col + the conflict
margin) must have been predicted on N consecutive checks of that peer, in range or not; a predicted
collision (below d_col itself) is a threat at once (docs/safety.md, "Unnecessary maneuvers").

With perfect sensing the decision checks by witness functions instead: :func:`detection_margin`
(the trigger for some peer) and :func:`growth_margin` (the levels' cluster growing), each the
smallest over the peers of ``max(sep - r, t_h - t_H, d_min - d_conflict, -t_min)``, on plain floats.
"""

from __future__ import annotations

import math

from drake_ca.core.config import EncounterConfig
from drake_ca.core.encounter import RANGE_TOLERANCE_M, closest_approach_floats, trigger_prediction


def find_threat(own, tracks, *, detection_range_m: float, config: EncounterConfig, alert_reports: int = 1,
                alerts: tuple = ()):
    """``(threat, alerts)``.

    Args:
        own: The own UAV's state (12, world frame).
        tracks: Each sensed peer's ``(position, velocity)``, or None (no track).
        detection_range_m: The decision range.
        config: The encounter config (its conflict distance, d_col and horizon).
        alert_reports: N (1: the first check in range, and nothing is counted).
        alerts: Each peer's count of consecutive conflict checks before this one (N > 1).

    Returns:
        ``threat``: ``(peer index, separation, position, velocity)`` of the threat now, or None;
        ``alerts``: with N > 1 each peer's count, this check included (None with 1).
    """
    p_own, v_own = own[0:2], own[6:8]
    counts = None
    if alert_reports > 1:
        counts = list(alerts) + [0] * (len(tracks) - len(alerts))
    best = None
    for i, track in enumerate(tracks):
        if track is None:
            if counts is not None:
                counts[i] = 0
            continue
        p_oth, v_oth = track[0][0:2], track[1][0:2]
        if counts is None:
            hit = trigger_prediction(p_own, v_own, p_oth, v_oth, range_m=detection_range_m, config=config)
        else:  # the conflict is counted on every check, in range or not; the range gates the decision
            hit = trigger_prediction(p_own, v_own, p_oth, v_oth, range_m=math.inf, config=config)
            counts[i] = counts[i] + 1 if hit is not None else 0
            # a predicted collision (below d_col itself) is a threat at once: the count is for the margin
            if hit is not None and (hit[0] > detection_range_m + RANGE_TOLERANCE_M or (
                    counts[i] < alert_reports and not float(hit[1].d_min_m) < config.collision_distance_m)):
                hit = None
        if hit is not None and (best is None or float(hit[1].t_min_s) < best[0]):
            best = (float(hit[1].t_min_s), (i, hit[0], p_oth, v_oth))
    return (None if best is None else best[1]), (None if counts is None else tuple(counts))


def witness_margin(*, family, horizon_s: float, conflict_distance_m: float):
    """``margin(g, own, track, detection_range_m)``: ``min(g, the peer's witness)`` (the witness
    with ``g`` None), on plain floats (``own`` a list: the same IEEE operations as on numpy's
    scalars, bit for bit), without the witness of a peer whose range term alone reaches ``g`` (its
    witness, a max over that term, cannot be smaller): with many peers most are far, and this is
    most of a traffic flight's decision time. ``family``: the
    :class:`~drake_ca.core.family.ManeuverFamily` (its horizon time). A closure: it runs at every
    integrator step for every peer."""
    horizon_time = family.horizon_time_s

    def margin(g: float | None, own, track, detection_range_m: float) -> float:
        p, v = track
        px, py = float(p[0]) - own[0], float(p[1]) - own[1]
        sep = math.hypot(px, py) - detection_range_m
        if g is not None and sep >= g:
            return g
        ww, t_min, d_min = closest_approach_floats(px, py, float(v[0]) - own[6], float(v[1]) - own[7])
        t_h = horizon_time(t_min, d_min, ww, conflict_distance_m)
        m = max(sep, t_h - horizon_s, d_min - conflict_distance_m, -t_min)
        return m if g is None else min(g, m)

    return margin


def detection_margin(own_state, tracks, detection_range_m: float, margin) -> float:
    """The decision's witness: > 0 until the trigger holds for some peer (1 with no track).
    ``own_state``: the own state (12), read only with a track; ``margin``: :func:`witness_margin`'s."""
    g, own = None, None
    for track in tracks:
        if track is None:
            continue
        if own is None:
            own = own_state.tolist()
        g = margin(g, own, track, detection_range_m)
    return 1.0 if g is None else g


def growth_margin(own, tracks, cluster, checked, detection_range_m: float, margin) -> float:
    """The levels' witness of the cluster's growth: > 0 until the trigger holds between the own
    UAV or a cluster member and a peer outside ``cluster``, or between the own UAV and a member
    not in ``checked`` (1 without any). ``own``: the own state as a list; ``margin``:
    :func:`witness_margin`'s."""
    g = 1.0
    inside = [own] + [(float(t[0][0]), float(t[0][1]), 0.0, 0.0, 0.0, 0.0, float(t[1][0]), float(t[1][1]))
                      for k, t in enumerate(tracks) if t is not None and k in cluster]
    for k, track in enumerate(tracks):
        if track is not None and k not in cluster:
            for state in inside:
                g = margin(g, state, track, detection_range_m)
        elif track is not None and k not in checked:
            g = margin(g, own, track, detection_range_m)
    return g


__all__ = ["detection_margin", "find_threat", "growth_margin", "witness_margin"]
