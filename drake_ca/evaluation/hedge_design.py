"""The hedge protocol of the vertical family in closed form: who pushes what, when, and the range it needs.

A ``vc`` UAV assigned the lower role descends at ``descent_push_g`` (0.9 g) and cannot separate
alone from a peer that flies straight (docs/safety.md, "What the unmet targets need"). In the
**hedge** the lower role first climbs at an intermediate level and decides once the peer's climb
rate shows: down at the descent push if the peer climbs above it, up at ``max_push_g`` if the
peer stays level. This module gives every timeline of such protocols from constant
accelerations (docs/protocol.md has the tables and the recommendation):

* Each UAV is a point whose vertical acceleration is a list of **commands** ``(t, a)`` (s after
  the decision, m/s^2), 0 before the first; the vehicle stays level, so collective thrust steps
  at once (:mod:`drake_ca.core.vertical.step`). The horizontal motion is the straight collision
  course: distance ``closing x (t_cpa - t)`` and a miss at the closest approach ``t_cpa``.
* A new command waits the reaction time after the information it needs: the decision's push at
  ``t_r``; a switch at ``learn + t_r``, where ``learn = t_r + threshold / da + latency + lag`` is
  when the peer's climb rate differs by the monitor's threshold (0.5 m/s) from every other
  candidate rate that calls for another action (``da``: the smallest such difference of
  accelerations; :mod:`drake_ca.evaluation.late_recovery`'s convention), reported ``latency``
  later and read at the next monitor check (``lag``, at most the monitor period).
* The last push is **held** through the closest approach and cut earlier where braking at
  push / ``brake_ratio`` would leave the altitude band (:func:`held`, the cut of
  :func:`drake_ca.core.vertical.escape.plan_escape` and of the step profile's push fraction);
  it then brakes to rest and holds.
* A case is safe at ``t_cpa`` when the 3-D separation stays at least ``d_col + separation_margin``
  (1.52 m, R_req's requirement and the limit's) at every time (:func:`min_separation`, exact:
  per constant-acceleration piece the stationary points of the squared distance are the roots
  of a cubic). :func:`time_needed` is the smallest such ``t_cpa`` (brentq; safety only grows
  with ``t_cpa``); the time to go adds the latency and the sensor period, as R_req does.

Protocols (:class:`Protocol`): ``committed`` (upper 5 g, lower descends, the monitor's late
reversals: :mod:`drake_ca.evaluation.late_recovery`'s cases), ``split`` (the same roles with the
monitor the model flies: against a level peer the lower role's first escape comes after the
monitor's grace, :func:`drake_ca.core.vertical.monitor_rule.grace_end_s`, one monitor lag and
the reaction time, in the sense it predicts best; the upper pushes ``upper_g``, the model's
``max_push_g`` for a vehicle of its own), ``two_level`` (upper ``upper_g``,
lower hedges at ``lower_g``) and ``three_level`` (levels ``upper_g`` > ``middle_g`` > ``lower_g``:
the course rule's roles, with the UAV whose own course lies near the 0/360 deg wrap at the
middle level, so that two cooperating UAVs share a level only when both courses lie at the wrap). Coordination sources: roles
from the course rule (``observed``: they may disagree) or from a broadcast identity
(``broadcast_id``: they agree; an unheard peer is treated as non-cooperating).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from drake_ca.core.config import EncounterConfig, as_vertical_config
from drake_ca.core.errors import check_range
from drake_ca.core.required_range import SensorModel
from drake_ca.core.sensing import MonitorConfig
from drake_ca.core.vertical.escape import VERTICAL_SPEED_THRESHOLD_M_S
from drake_ca.core.vertical.monitor_rule import grace_end_s

ANGLES_DEG = (5.0, 30.0, 60.0, 90.0, 120.0, 150.0, 180.0)
"""The angles of the tables (docs/safety.md's R_req table)."""
LIMIT_M = (1.737, 3.110, 5.208, 7.091, 8.705, 9.819, 10.096)
"""The physical limit at :data:`ANGLES_DEG`, at 16.67 m/s (docs/limit.md)."""
KINDS = ("committed", "split", "two_level", "three_level")
SOURCES = ("observed", "broadcast_id")
ACTIONS = ("descend", "keep")
"""What the lower role does once its peer climbs above it: descend at the descent push, or keep
its hedge climb (``two_level`` only)."""
CASES = {
    ("committed", "observed"): ("twin", "straight_upper", "straight_lower", "twin_both_upper", "twin_both_lower"),
    ("split", "observed"): ("twin", "straight_upper", "straight_lower"),
    ("two_level", "broadcast_id"): ("twin", "straight_upper", "straight_lower", "unheard_twin"),
    ("two_level", "observed"): ("twin", "straight_upper", "straight_lower", "twin_both_upper", "twin_both_lower"),
    ("three_level", "observed"): ("twin_top_bottom", "twin_top_middle", "twin_middle_bottom", "straight_top",
                                  "straight_middle", "straight_bottom"),
}
"""The cases of each (kind, source), own role first. ``straight_*``: the peer flies straight (an
ORCA peer is bounded by it: it stays level and its lateral turn only adds to the miss);
``twin_both_*``: the course rule's roles disagree; ``unheard_twin``: neither UAV has heard the
other's identity, so both climb alone and the monitor's tie-break reverses one (when only the
upper has heard, it learns the same a few ms later: its peer climbs at 5 g, not at the hedge)."""
RARE = ("twin_both_upper", "twin_both_lower", "unheard_twin")
"""Cases that happen only when the coordination fails (about 0.15 % of decided encounters for the
course rule; a lost identity broadcast)."""


@dataclass(frozen=True, kw_only=True)
class Protocol:
    """A vertical protocol's push levels (in g) and its coordination source."""

    kind: str = "two_level"
    source: str = "broadcast_id"
    upper_g: float = 5.0
    """The upper (top) role's push, held through the closest approach."""
    lower_g: float = 2.5
    """``two_level``: the lower role's hedge climb; ``three_level``: the bottom level (ignored by
    ``committed``, whose lower role descends at ``descent_push_g``)."""
    middle_g: float = 3.3
    """``three_level``: the middle level."""
    on_peer_above: str = "descend"

    def __post_init__(self) -> None:
        if self.kind not in KINDS or self.source not in SOURCES or (self.kind, self.source) not in CASES:
            raise ValueError(f"kind={self.kind!r}, source={self.source!r} is not one of {sorted(CASES)}")
        if self.on_peer_above not in ACTIONS:
            raise ValueError(f"on_peer_above={self.on_peer_above!r} is not allowed; use one of {', '.join(ACTIONS)}")
        check_range("upper_g", self.upper_g, 0.0, 20.0, low_open=True)
        check_range("lower_g", self.lower_g, -1.0, self.upper_g)
        if self.kind == "three_level":
            check_range("middle_g", self.middle_g, self.lower_g, self.upper_g)

    @property
    def cases(self) -> tuple[str, ...]:
        return CASES[(self.kind, self.source)]


@dataclass(frozen=True, kw_only=True)
class Timing:
    """When information arrives: the sensor (R_req's :class:`SensorModel`), the monitor's lag
    (at most its period, which also covers the sensor period's quantisation) and threshold."""

    latency_s: float = SensorModel().latency_s
    sensor_period_s: float = SensorModel().sensor_period_s
    monitor_lag_s: float = MonitorConfig().period_s
    threshold_m_s: float = VERTICAL_SPEED_THRESHOLD_M_S

    def __post_init__(self) -> None:
        for name in ("latency_s", "sensor_period_s", "monitor_lag_s"):
            check_range(name, getattr(self, name), 0.0, 1.0)
        check_range("threshold_m_s", self.threshold_m_s, 0.0, 10.0, low_open=True)


# ---- kinematics ------------------------------------------------------------------------------

def _knots(commands):
    """(t, z, v, a) arrays at each command's start, from rest at t = 0."""
    ts, zs, vs, acc = [0.0], [0.0], [0.0], [0.0]
    for t, a in sorted(commands):
        h = t - ts[-1]
        ts.append(t)
        zs.append(zs[-1] + vs[-1] * h + 0.5 * acc[-1] * h * h)
        vs.append(vs[-1] + acc[-1] * h)
        acc.append(a)
    return np.array(ts), np.array(zs), np.array(vs), np.array(acc)


def _state(knots, t):
    ts, zs, vs, acc = knots
    i = np.clip(np.searchsorted(ts, t, side="right") - 1, 0, None)
    h = np.asarray(t, dtype=float) - ts[i]
    return zs[i] + vs[i] * h + 0.5 * acc[i] * h * h, vs[i] + acc[i] * h, acc[i]


def altitude(commands, t_s):
    """Altitude change (m) at times ``t_s`` of a UAV flying ``commands`` from rest."""
    return _state(_knots(commands), np.asarray(t_s, dtype=float))[0]


def held(commands, t_cpa_s: float, *, band_m: float | tuple[float, float], brake_ratio: float):
    """``commands`` as flown through a closest approach at ``t_cpa_s``: commands from then on are
    dropped (the monitor acts only before it); the last push lasts until ``t_cpa_s`` or until
    braking at |push| / ``brake_ratio`` would just reach the band on its side (``band_m``: both
    sides, or ``(below, above)``), then brakes to rest and holds. A plan that already ends at
    rest (last acceleration 0) is flown as it is."""
    if not commands or sorted(commands)[-1][1] == 0.0:
        return sorted(commands)
    cmds = sorted(c for c in commands if c[0] < t_cpa_s)
    if not cmds or cmds[-1][1] == 0.0:
        return cmds
    t0, a = cmds[-1]
    z0, v0, _ = _state(_knots(cmds[:-1]), t0)
    sense, push = math.copysign(1.0, a), abs(a)
    brake = push / brake_ratio
    s = t_cpa_s - t0
    below, above = band_m if isinstance(band_m, tuple) else (band_m, band_m)
    band_m = above if sense > 0 else below
    if math.isfinite(band_m):  # sense z + (sense v)^2 / (2 brake) = band, once moving in the sense
        y, u = sense * z0, sense * v0
        qa, qb, qc = 0.5 * push * (1.0 + push / brake), u * (1.0 + push / brake), y + u * u / (2.0 * brake) - band_m
        cut = (-qb + math.sqrt(max(qb * qb - 4.0 * qa * qc, 0.0))) / (2.0 * qa)
        s = min(s, max(cut, -u / push, 0.0))
    v = v0 + a * s
    out = cmds + [(t0 + s, -math.copysign(brake, v) if v else 0.0)]
    return out + [(t0 + s + abs(v) / brake, 0.0)] if v else out


def min_separation(own, peer, *, t_cpa_s: float, closing_m_s: float, miss_m: float = 0.0) -> float:
    """Smallest 3-D distance over all time between two UAVs flying ``own`` and ``peer`` (held
    commands) on a straight collision course closing at ``closing_m_s`` with ``miss_m`` at
    ``t_cpa_s`` (exact). ``closing_m_s = inf``: the vertical separation at the closest approach
    alone (:mod:`drake_ca.evaluation.late_recovery`'s convention)."""
    ka, kb = _knots(own), _knots(peer)
    if math.isinf(closing_m_s):
        return math.hypot(miss_m, float(_state(ka, t_cpa_s)[0] - _state(kb, t_cpa_s)[0]))
    t_end = t_cpa_s + 10.0 * (1.0 + 1.0 / closing_m_s)  # the gap exceeds 10 m from here on
    bounds = np.array(sorted({0.0, t_end, *(t for t in np.concatenate([ka[0], kb[0]]) if 0.0 < t < t_end)}))
    t0, h, w = bounds[:-1], np.diff(bounds), closing_m_s
    (za, va, aa), (zb, vb, ab) = _state(ka, t0), _state(kb, t0)  # every piece at once
    z, v, a, x = za - zb, va - vb, aa - ab, w * (t_cpa_s - t0)
    # d/ds of (x - w s)^2 + (z + v s + a s^2 / 2)^2 vanishes at the roots of this cubic
    roots = _cubic_roots(0.5 * a * a, 1.5 * a * v, v * v + a * z + w**2, z * v - w * x)
    inside = (np.abs(roots.imag) < 1e-9) & (roots.real > 0.0) & (roots.real < h[:, None])
    s = np.concatenate([np.zeros((t0.size, 1)), h[:, None], np.where(inside, roots.real, 0.0)], axis=1)
    d2 = (x[:, None] - w * s) ** 2 + (z[:, None] + v[:, None] * s + 0.5 * a[:, None] * s * s) ** 2
    return math.sqrt(float(np.min(d2)) + miss_m * miss_m)


def _cubic_roots(c3, c2, c1, c0) -> np.ndarray:
    """``(pieces, 3)`` complex roots of c3 s^3 + c2 s^2 + c1 s + c0 per piece, as ``np.roots`` gives
    them (padded with 0, which no open interval (0, h) holds): the companion matrices of all the
    cubics in one eigenvalue call (``np.roots`` builds the same matrix), a line's one root
    -c0 / c1 where c3 = c2 = 0, and ``np.roots`` itself for anything else."""
    out = np.zeros((c3.size, 3), dtype=complex)
    cubic = (c3 != 0.0) & (c0 != 0.0)
    if np.any(cubic):
        comp = np.zeros((int(cubic.sum()), 3, 3))
        comp[:, 0, :] = -np.stack([c2[cubic], c1[cubic], c0[cubic]], axis=1) / c3[cubic][:, None]
        comp[:, 1, 0] = comp[:, 2, 1] = 1.0
        out[cubic] = np.linalg.eigvals(comp)
    line = (c3 == 0.0) & (c2 == 0.0) & (c1 != 0.0)
    out[line, 0] = -c0[line] / c1[line]
    for i in np.flatnonzero(~cubic & ~line):
        r = np.roots([c3[i], c2[i], c1[i], c0[i]])
        out[i, :r.size] = r
    return out


def time_needed(alternatives, *, closing_m_s: float, required_m: float, band_m: float | tuple[float, float],
                brake_ratio: float, miss_m: float = 0.0, t_max_s: float = 120.0) -> float:
    """The smallest decision-to-closest-approach time (s) at which the best of ``alternatives``
    (``[(own_commands, peer_commands), ...]``, before :func:`held`) keeps ``required_m``; the own
    UAV takes the alternative its monitor predicts best (both senses against a level peer)."""
    def margin(t_cpa):
        return max(min_separation(held(o, t_cpa, band_m=band_m, brake_ratio=brake_ratio),
                                  held(p, t_cpa, band_m=band_m, brake_ratio=brake_ratio),
                                  t_cpa_s=t_cpa, closing_m_s=closing_m_s, miss_m=miss_m)
                   for o, p in alternatives) - required_m
    lo, hi = 1e-3, 0.5
    while margin(hi) < 0.0:
        lo, hi = hi, 2.0 * hi
        if hi > t_max_s:
            return math.inf
    return float(brentq(margin, lo, hi, xtol=1e-7))


# ---- protocols -------------------------------------------------------------------------------

def learn_time(differences_m_s2, *, reaction_s: float, timing: Timing) -> float:
    """When the own UAV knows which of the peer's candidate pushes it flies (s after the decision):
    the smallest difference of candidate accelerations ``differences_m_s2`` that call for another
    action shows the threshold, reported ``latency`` later and read ``monitor_lag`` after that."""
    da = min(abs(d) for d in differences_m_s2)
    if da == 0.0:  # two candidates that call for different actions look alike: never known
        return math.inf
    return reaction_s + timing.threshold_m_s / da + timing.latency_s + timing.monitor_lag_s


def _switch(commands, t, a):
    return [c for c in commands if c[0] < t] + [(t, a)]


def case_commands(protocol: Protocol, config: EncounterConfig, *, timing: Timing,
                  band_m: float | tuple[float, float]) -> dict:
    """``{case: [(own_commands, peer_commands), ...]}`` of :data:`CASES` (own UAV first; several
    alternatives where the own UAV picks its sense against a level peer)."""
    cfg = as_vertical_config(config)
    g, r, kappa = cfg.vehicle.gravity_m_s2, cfg.reaction_time_s, cfg.brake_ratio
    up, low, mid = protocol.upper_g * g, protocol.lower_g * g, protocol.middle_g * g
    climb, down = cfg.max_push_g * g, -cfg.descent_push_g * g

    def switch_at(*diffs):
        return learn_time(diffs, reaction_s=r, timing=timing) + r

    def level_peer(own, t_sw):  # a level peer: climb or descend, whichever its monitor predicts best
        return [(_switch(own, t_sw, climb), []), (_switch(own, t_sw, down), [])]

    top = [(r, up)]
    if protocol.kind in ("committed", "split"):  # the step profile: the descender's push ends with the climber's
        above = band_m[1] if isinstance(band_m, tuple) else band_m
        cut = r + math.sqrt(2.0 * above / ((1.0 + kappa) * up)) if math.isfinite(above) else math.inf
        lower = [(r, down)] + ([(cut, -down / kappa), (cut + kappa * (cut - r), 0.0)] if math.isfinite(cut) else [])
        if protocol.kind == "split":  # the monitor as flown: its first escape after its grace, then the reaction
            sw = grace_end_s(0.0, cfg, latency_s=timing.latency_s, period_s=timing.sensor_period_s)
            sw += timing.monitor_lag_s + r
            return {"twin": [(top, lower)], "straight_upper": [(top, [])],
                    "straight_lower": level_peer(lower, sw) + [(lower, [])]}
        sw_u, sw_d = switch_at(up), switch_at(-down)
        return {"twin": [(top, lower)], "straight_upper": [(top, [])],
                "straight_lower": level_peer(lower, sw_u) + [(lower, [])],
                "twin_both_upper": [(top, _switch(top, sw_u, down))],
                "twin_both_lower": [(_switch(lower, sw_d, climb), lower)]}
    if protocol.kind == "two_level":
        hedge = [(r, low)]
        observed = protocol.source == "observed"
        sw_l = switch_at(up - low, low, up) if observed else switch_at(up)
        above = down if protocol.on_peer_above == "descend" else low
        out = {"twin": [(top, _switch(hedge, sw_l, above))], "straight_upper": [(top, [])],
               "straight_lower": level_peer(hedge, sw_l)}
        if observed:
            out["twin_both_upper"] = [(top, _switch(top, switch_at(up - low, up), down))]
            out["twin_both_lower"] = [(_switch(hedge, sw_l, climb), _switch(hedge, sw_l, above))]
        else:
            alone = [(r, climb)]
            out["unheard_twin"] = [(alone, _switch(alone, switch_at(climb), down))]
        return out
    bottom, middle = [(r, low)], [(r, mid)]
    sw_m, sw_b = switch_at(up - low, up), switch_at(mid, up)
    return {"twin_top_bottom": [(top, _switch(bottom, sw_b, down))],
            "twin_top_middle": [(top, _switch(middle, sw_m, down))],
            "twin_middle_bottom": [(_switch(middle, sw_m, climb), _switch(bottom, sw_b, down))],
            "straight_top": [(top, [])], "straight_middle": level_peer(middle, sw_m),
            "straight_bottom": level_peer(bottom, sw_b)}


def closing_speed_m_s(angle_deg, speed_m_s: float):
    """Closing speed of two UAVs at ``speed_m_s`` each at ``angle_deg``: 2 V sin(theta / 2)."""
    return 2.0 * speed_m_s * np.sin(np.radians(np.asarray(angle_deg, dtype=float)) / 2.0)


def case_times(protocol: Protocol, angles_deg=ANGLES_DEG, *, config: EncounterConfig, timing: Timing | None = None,
               speed_m_s: float = SensorModel().speed_min_m_s, band_m: float | tuple[float, float] | None = None,
               required_m: float | None = None, miss_m: float = 0.0) -> dict[str, np.ndarray]:
    """``{case: time needed (s, decision to closest approach) per angle}``.

    ``speed_m_s``: both UAVs' speed (default R_req's slowest, 10 m/s: the smallest closing speed of
    its speed range at every angle, so the largest time, which R_req's table takes); ``band_m``:
    the altitude band (default the config's; ``math.inf``: none); ``required_m``: default
    ``d_col + separation_margin_m``."""
    cfg = as_vertical_config(config)
    timing = Timing() if timing is None else timing
    band = cfg.altitude_band_m if band_m is None else band_m
    req = cfg.required_separation_m if required_m is None else float(required_m)
    if speed_m_s != math.inf:  # inf: the vertical separation at the closest approach alone
        check_range("speed_m_s", speed_m_s, 0.0, 100.0, low_open=True)
    check_range("miss_m", miss_m, 0.0, req, high_open=True)
    cases = case_commands(protocol, cfg, timing=timing, band_m=band)
    closing = np.atleast_1d(closing_speed_m_s(angles_deg, speed_m_s))
    return {name: np.array([time_needed(alt, closing_m_s=float(w), required_m=req, band_m=band,
                                        brake_ratio=cfg.brake_ratio, miss_m=miss_m) for w in closing])
            for name, alt in cases.items()}


def design_table(protocol: Protocol, angles_deg=ANGLES_DEG, *, config: EncounterConfig, timing: Timing | None = None,
                 include_rare: bool = False, limit_m=LIMIT_M, **kwargs) -> dict:
    """Per case and the worst over them: time to go (s, the time needed + latency + sensor period),
    R_req at nominal speed (m: the config's cruise speed's closing speed x the time to go) and
    R_req / ``limit_m``; the worst leaves out :data:`RARE` unless ``include_rare``."""
    cfg = as_vertical_config(config)
    timing = Timing() if timing is None else timing
    times = case_times(protocol, angles_deg, config=cfg, timing=timing, **kwargs)
    nominal = closing_speed_m_s(angles_deg, cfg.speed_m_s)
    rows = {}
    for name, t in times.items():
        t_go = t + timing.latency_s + timing.sensor_period_s
        rows[name] = {"time_to_go_s": t_go, "r_req_m": t_go * nominal, "ratio": t_go * nominal / np.asarray(limit_m)}
    counted = [n for n in rows if include_rare or n not in RARE]
    worst = np.max([rows[n]["time_to_go_s"] for n in counted], axis=0)
    worst_case = [counted[i] for i in np.argmax([rows[n]["time_to_go_s"] for n in counted], axis=0)]
    rows["worst"] = {"time_to_go_s": worst, "r_req_m": worst * nominal, "ratio": worst * nominal / np.asarray(limit_m),
                     "case": worst_case}
    return rows


def sweep_levels(base: Protocol, levels, *, field: str = "lower_g", angles_deg=ANGLES_DEG, config: EncounterConfig,
                 limit_m=LIMIT_M, **kwargs) -> dict:
    """The worst ratio (R_req / limit, :data:`RARE` left out) per value of ``field`` and angle:
    ``{"levels", "ratio" (levels, angles), "best_constant" (the level whose largest ratio over the
    angles is smallest), "best_constant_ratio" (per angle), "best_per_angle" (level per angle),
    "best_per_angle_ratio"}``."""
    levels = np.asarray(levels, dtype=float)
    ratio = np.array([design_table(Protocol(**{**base.__dict__, field: float(v)}), angles_deg, config=config,
                                   limit_m=limit_m, **kwargs)["worst"]["ratio"] for v in levels])
    k = int(np.argmin(ratio.max(axis=1)))
    j = np.argmin(ratio, axis=0)
    return {"levels": levels, "ratio": ratio, "best_constant": float(levels[k]), "best_constant_ratio": ratio[k],
            "best_per_angle": levels[j], "best_per_angle_ratio": ratio[j, np.arange(ratio.shape[1])]}


__all__ = ["ACTIONS", "ANGLES_DEG", "CASES", "KINDS", "LIMIT_M", "RARE", "SOURCES", "Protocol", "Timing", "altitude",
           "case_commands", "case_times", "closing_speed_m_s", "design_table", "held", "learn_time",
           "min_separation", "sweep_levels", "time_needed"]
