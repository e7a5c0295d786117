"""How late a ``vc`` UAV can learn that its peer's sense is wrong, and what it can still do then.

Two targets of issue 17 are not met at R_req: the nominal collision rate (the roles of the
course rule disagree at the 0/360 deg wrap) and a peer that flies straight (a descender alone
cannot make the separation). This module bounds both from the timing of information alone
(docs/safety.md, "What the unmet targets need"), independently of the monitor's code:

* A UAV can learn the peer's sense only from its climb rate: not before the peer's reaction,
  plus the time its push takes to reach the detection threshold, plus the sensor latency.
* Any new command then waits the reaction time, as the decision does.
* From then on the best it can do is the family's full push (``max_push_g`` up,
  ``descent_push_g`` down) against the peer's, from relative rest (both moved alike so far).
* The encounter collides if the vertical separation at the horizontal closest approach is
  below sqrt(d_col^2 - miss^2).

:func:`late_recoveries` gives, per case, the time after the decision by which the separation
can be made at the earliest; a time to go shorter than that collides whatever the monitor
does. :func:`collision_floors` turns that into lower bounds on P(collision) over the
campaign's draw (angle uniform over (0, 180] deg, miss uniform over [0, d_col] for the
conflicts) at the times to go of an R_req table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drake_ca.core.config import EncounterConfig, as_vertical_config
from drake_ca.core.errors import check_range
from drake_ca.core.required_range import RequiredRange
from drake_ca.core.sensing import check_setting
from drake_ca.core.vertical.escape import VERTICAL_SPEED_THRESHOLD_M_S
from drake_ca.evaluation.coherence import course_rule_disagreement_floor

CASES = ("coherent", "roles_both_climb", "roles_both_descend", "straight_peer_climber", "straight_peer_descender")
"""The cases of :func:`late_recoveries` (``coherent`` is the cooperative reference)."""


@dataclass(frozen=True, kw_only=True)
class LateRecovery:
    """One case's earliest timeline, in seconds after the own decision."""

    case: str
    learn_s: float
    """When the own UAV can know the peer's sense at the earliest (0: nothing to learn)."""
    push_start_s: float
    """When its push that makes the separation starts."""
    separated_s: float
    """When the vertical separation reaches sqrt(d_col^2 - miss^2) at the earliest."""


def _push_time(gap_m: float, z0_m: float, v0_m_s: float, accel_m_s2: float) -> float:
    """Smallest t >= 0 with z0 + v0 t + a t^2 / 2 = gap (z0 < gap, a > 0)."""
    b = v0_m_s
    return (-b + math.sqrt(b * b + 2.0 * accel_m_s2 * (gap_m - z0_m))) / accel_m_s2


def late_recoveries(config: EncounterConfig, *, latency_s: float, miss_m: float = 0.0,
                    threshold_m_s: float = VERTICAL_SPEED_THRESHOLD_M_S) -> dict[str, LateRecovery]:
    """The earliest timelines of :data:`CASES` (module docstring).

    Args:
        config: a ``vc`` encounter config (its pushes, reaction time, d_col, gravity).
        latency_s: the sensor latency (s, >= 0).
        miss_m: the horizontal miss distance at the closest approach (m, in [0, d_col)).
        threshold_m_s: the climb rate a report must show to reveal a sense (m/s, >= 0; the
            monitor's is 0.5 m/s, 5 sigma of the nominal noise; 0 still waits for the reaction).

    Returns:
        ``{case: LateRecovery}`` for every case of :data:`CASES`.
    """
    cfg = as_vertical_config(config)
    d_col = cfg.collision_distance_m
    check_setting("latency_s", latency_s)
    check_range("miss_m", miss_m, 0.0, d_col, high_open=True)
    check_range("threshold_m_s", threshold_m_s, 0.0, 10.0)
    g, react = cfg.vehicle.gravity_m_s2, cfg.reaction_time_s
    up, down = cfg.max_push_g * g, cfg.descent_push_g * g
    gap = math.sqrt(d_col * d_col - miss_m * miss_m)
    rel = up + down
    out = {"coherent": LateRecovery(case="coherent", learn_s=0.0, push_start_s=react,
                                    separated_s=react + math.sqrt(2.0 * gap / rel))}
    for case, peer_push in (("roles_both_climb", up), ("roles_both_descend", down)):
        learn = react + threshold_m_s / peer_push + latency_s
        start = learn + react
        out[case] = LateRecovery(case=case, learn_s=learn, push_start_s=start,
                                 separated_s=start + math.sqrt(2.0 * gap / rel))
    out["straight_peer_climber"] = LateRecovery(case="straight_peer_climber", learn_s=0.0, push_start_s=react,
                                                separated_s=react + math.sqrt(2.0 * gap / up))
    # The descender learns when a cooperating climber would have shown the threshold; it has
    # descended since its own reaction, and then either climbs alone or keeps descending.
    learn = react + threshold_m_s / up + latency_s
    start = learn + react
    t_down = start - react
    climb = start + _push_time(gap, -0.5 * down * t_down**2, -down * t_down, up)
    keep = react + math.sqrt(2.0 * gap / down)
    out["straight_peer_descender"] = LateRecovery(case="straight_peer_descender", learn_s=learn,
                                                  push_start_s=start if climb <= keep else react,
                                                  separated_s=min(climb, keep))
    return out


def collision_floors(required_range: RequiredRange, config: EncounterConfig, *, conflict_share: float = 0.8,
                     speed_m_s: tuple | None = None, grid: int = 400) -> dict:
    """Lower bounds on P(collision) over the campaign's draw at the table's times to go.

    A conflict at angle theta with miss m collides whatever the monitor does where the case's
    separation time exceeds the time left after the decision, t_req(theta) = the table's time
    to go less its latency and sensor period. Theta is uniform over (0, 180] deg and m over
    [0, d_col) (a midpoint grid of ``grid`` x ``grid``); the sensor's noise and latency are the
    table's. ``speed_m_s``: both UAVs' speed range ``(lo, hi)`` for the role disagreement (None:
    the config's cruise speed, as the campaign flies without ``speed_mismatch``).

    Returns:
        ``{"role_disagreement": rate per decided encounter (closed form),
        "unrecoverable_share": {case: share of conflicts}, "nominal_floor": conflict_share x
        the disagreement rate x the mean unrecoverable share of the two incoherent cases,
        "straight_peer_floor": conflict_share x 1/2 x the descender's unrecoverable share (a
        straight peer's partner is the descender half the time over a mirror-symmetric
        draw), "time_to_go_needed_s": {case: the time to go (with the latency and period, as
        in the table) at which even a zero miss is recovered}}``.
    """
    check_range("conflict_share", conflict_share, 0.0, 1.0)
    check_range("grid", grid, 2, 10_000)
    cfg = as_vertical_config(config)
    sensor = required_range.sensor
    theta = (np.arange(grid) + 0.5) * 180.0 / grid
    t_left = np.interp(theta, required_range.angles_deg, required_range.time_to_go_s) \
        - sensor.latency_s - sensor.sensor_period_s
    misses = (np.arange(grid) + 0.5) * cfg.collision_distance_m / grid
    share = {case: 0.0 for case in CASES}
    for m in misses:
        rec = late_recoveries(cfg, latency_s=sensor.latency_s, miss_m=float(m))
        for case in CASES:
            share[case] += float(np.mean(rec[case].separated_s > t_left)) / grid
    lo, hi = (cfg.speed_m_s, cfg.speed_m_s) if speed_m_s is None else speed_m_s
    disagree = course_rule_disagreement_floor(velocity_noise_std_m_s=sensor.velocity_noise_std_m_s,
                                              speed_min_m_s=lo, speed_max_m_s=hi)
    incoherent = 0.5 * (share["roles_both_climb"] + share["roles_both_descend"])
    worst = late_recoveries(cfg, latency_s=sensor.latency_s, miss_m=0.0)
    needed = {case: worst[case].separated_s + sensor.latency_s + sensor.sensor_period_s for case in CASES}
    return {"role_disagreement": disagree, "unrecoverable_share": share, "time_to_go_needed_s": needed,
            "nominal_floor": conflict_share * disagree * incoherent,
            "straight_peer_floor": conflict_share * 0.5 * share["straight_peer_descender"]}


__all__ = ["CASES", "LateRecovery", "collision_floors", "late_recoveries"]
