"""The decision's trigger over a UAV's tracks: which peer is the threat now (plain floats, no Drake).

:class:`drake_ca.systems.decision.DecisionSystem` asks :func:`find_threat` at each check. A peer is a
threat when it is within the detection range and a conflict is predicted
(:func:`drake_ca.core.encounter.trigger_prediction`); of the threats, the one with the smallest
predicted time to the closest approach (ties: the first listed). With the alert confirmation
(``ProtocolConfig.alert_reports`` = N > 1) a conflict in the margin (d_col to d_col + the conflict
margin) must have been predicted on N consecutive checks of that peer, in range or not; a predicted
collision (below d_col itself) is a threat at once (docs/safety.md, "Unnecessary maneuvers").
"""

from __future__ import annotations

import math

from drake_ca.core.config import EncounterConfig
from drake_ca.core.encounter import RANGE_TOLERANCE_M, trigger_prediction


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


__all__ = ["find_threat"]
