"""The ORCA velocity rule (Van den Berg et al. 2011): pure maths, no Drake.

Written out from RVO2's ``Agent::computeNewVelocity`` with no obstacles: for one neighbour
(:func:`orca_velocity`, the two-agent rule), and for many (:func:`orca_velocity_many`: one
half-plane per neighbour, nearest first, and RVO2's 2-D linear program over them,
``linearProgram1/2/3``: the velocity closest to the preferred one in every half-plane and the
speed disc, or, when no velocity is in all of them, the one that least violates the worst).
The steps and the defaults of :class:`OrcaConfig` are described in
:mod:`drake_ca.evaluation.orca`, which flies it on the Drake UAVs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drake_ca.core.errors import check_range
from drake_ca.core.portable import dot


@dataclass(frozen=True, kw_only=True)
class OrcaConfig:
    """ORCA and reference-generation parameters (see the module docstring)."""

    time_horizon_s: float = 10.0
    radius_scale: float = 1.1
    """Combined radius = radius_scale x d_col."""
    max_speed_m_s: float = 16.67 + 5.0
    accel_limit_m_s2: float = 15.0
    rate_hz: float = 20.0
    filter_omega_rad_s: float = 8.0
    """Natural frequency of the reference's velocity filter."""
    own_velocity: str = "measured"
    """ORCA's own velocity: "measured" (plant state, like the peer's) or "command" (the last
    ORCA velocity, as in RVO2's kinematic agents)."""
    return_gain_1_s: float = 0.5

    def __post_init__(self) -> None:
        check_range("time_horizon_s", self.time_horizon_s, 0.0, math.inf, low_open=True)
        check_range("radius_scale", self.radius_scale, 0.0, math.inf, low_open=True)
        check_range("max_speed_m_s", self.max_speed_m_s, 0.0, math.inf, low_open=True)
        check_range("accel_limit_m_s2", self.accel_limit_m_s2, 0.0, math.inf, low_open=True)
        check_range("rate_hz", self.rate_hz, 0.1, 1000.0)
        check_range("filter_omega_rad_s", self.filter_omega_rad_s, 0.0, math.inf, low_open=True)
        check_range("return_gain_1_s", self.return_gain_1_s, 0.0, math.inf)


def _det(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def orca_half_plane(p_a, v_a, p_b, v_b, *, radius_m: float, time_horizon_s: float, time_step_s: float):
    """ORCA line ``(point, direction)`` for A induced by B; permitted side: left of direction."""
    rel_pos = np.asarray(p_b, float) - np.asarray(p_a, float)
    rel_vel = np.asarray(v_a, float) - np.asarray(v_b, float)
    dist_sq = float(dot(rel_pos, rel_pos))
    r, r_sq = radius_m, radius_m * radius_m
    inv_tau = 1.0 / time_horizon_s
    if dist_sq > r_sq:
        w = rel_vel - inv_tau * rel_pos
        w_len_sq = float(dot(w, w))
        dot1 = float(dot(w, rel_pos))
        if dot1 < 0.0 and dot1 * dot1 > r_sq * w_len_sq:  # cut-off circle
            w_len = math.sqrt(w_len_sq)
            unit_w = w / w_len
            direction = np.array([unit_w[1], -unit_w[0]])
            u = (r * inv_tau - w_len) * unit_w
        else:  # legs
            leg = math.sqrt(dist_sq - r_sq)
            if _det(rel_pos, w) > 0.0:
                direction = np.array([rel_pos[0] * leg - rel_pos[1] * r, rel_pos[0] * r + rel_pos[1] * leg]) / dist_sq
            else:
                direction = -np.array([rel_pos[0] * leg + rel_pos[1] * r, -rel_pos[0] * r + rel_pos[1] * leg]) / dist_sq
            u = float(dot(rel_vel, direction)) * direction - rel_vel
    else:  # overlapping: resolve within one time step
        inv_dt = 1.0 / time_step_s
        w = rel_vel - inv_dt * rel_pos
        w_len = math.sqrt(float(dot(w, w)))
        unit_w = w / w_len if w_len > 0 else np.array([1.0, 0.0])
        direction = np.array([unit_w[1], -unit_w[0]])
        u = (r * inv_dt - w_len) * unit_w
    point = np.asarray(v_a, float) + 0.5 * u
    return point, direction


def closest_permitted(point, direction, v_pref, max_speed: float) -> np.ndarray:
    """Velocity closest to ``v_pref`` left of the line and within ``max_speed`` (RVO2's LP)."""
    v_pref = np.asarray(v_pref, float)
    speed = math.hypot(*v_pref)
    cand = v_pref if speed <= max_speed else v_pref * (max_speed / speed)
    if _det(direction, point - cand) <= 0.0:  # already permitted
        return cand
    # on the line, closest to v_pref, clipped to the disc
    along = float(dot(point, direction))
    disc = along * along + max_speed * max_speed - float(dot(point, point))
    if disc < 0.0:  # the disc misses the half-plane: go deepest into it
        normal = np.array([-direction[1], direction[0]])
        return max_speed * normal
    sq = math.sqrt(disc)
    t_left, t_right = -along - sq, -along + sq
    t = float(dot(direction, v_pref - point))
    return point + min(max(t, t_left), t_right) * direction


def orca_velocity(p_a, v_a, p_b, v_b, v_pref, *, radius_m: float, time_horizon_s: float,
                  max_speed_m_s: float, time_step_s: float = 0.05) -> np.ndarray:
    """A's new velocity under the two-agent ORCA rule (module docstring)."""
    point, direction = orca_half_plane(p_a, v_a, p_b, v_b, radius_m=radius_m,
                                       time_horizon_s=time_horizon_s, time_step_s=time_step_s)
    return closest_permitted(point, direction, v_pref, max_speed_m_s)


EPSILON = 1e-5
"""RVO2's ``RVO_EPSILON``: lines closer to parallel than this are treated as parallel."""


def _lp1(lines, i: int, radius: float, opt, direction_opt: bool):
    """RVO2's ``linearProgram1``: the optimum on line ``i`` within the disc and lines ``< i``
    (None: infeasible)."""
    point, direction = lines[i]
    along = float(dot(point, direction))
    disc = along * along + radius * radius - float(dot(point, point))
    if disc < 0.0:  # the speed disc misses line i
        return None
    sq = math.sqrt(disc)
    t_left, t_right = -along - sq, -along + sq
    for j in range(i):
        p_j, d_j = lines[j]
        denominator = _det(direction, d_j)
        numerator = _det(d_j, point - p_j)
        if abs(denominator) <= EPSILON:  # (almost) parallel
            if numerator < 0.0:
                return None
            continue
        t = numerator / denominator
        if denominator >= 0.0:
            t_right = min(t_right, t)
        else:
            t_left = max(t_left, t)
        if t_left > t_right:
            return None
    if direction_opt:
        return point + (t_right if float(dot(opt, direction)) > 0.0 else t_left) * direction
    t = float(dot(direction, opt - point))
    return point + min(max(t, t_left), t_right) * direction


def _lp2(lines, radius: float, opt, direction_opt: bool):
    """RVO2's ``linearProgram2``: ``(result, index of the first infeasible line or len(lines))``."""
    opt = np.asarray(opt, float)
    if direction_opt:
        result = opt * radius
    elif float(dot(opt, opt)) > radius * radius:
        result = opt / math.sqrt(float(dot(opt, opt))) * radius
    else:
        result = opt
    for i, (point, direction) in enumerate(lines):
        if _det(direction, point - result) > 0.0:  # result violates line i
            new = _lp1(lines, i, radius, opt, direction_opt)
            if new is None:
                return result, i
            result = new
    return result, len(lines)


def _lp3(lines, begin: int, radius: float, result):
    """RVO2's ``linearProgram3`` (no obstacle lines): minimise the largest violation."""
    distance = 0.0
    for i in range(begin, len(lines)):
        p_i, d_i = lines[i]
        if _det(d_i, p_i - result) > distance:
            projected = []
            for j in range(i):
                p_j, d_j = lines[j]
                determinant = _det(d_i, d_j)
                if abs(determinant) <= EPSILON:
                    if float(dot(d_i, d_j)) > 0.0:  # same direction
                        continue
                    point = 0.5 * (p_i + p_j)
                else:
                    point = p_i + (_det(d_j, p_i - p_j) / determinant) * d_i
                diff = d_j - d_i
                projected.append((point, diff / math.sqrt(float(dot(diff, diff)))))
            new, fail = _lp2(projected, radius, np.array([-d_i[1], d_i[0]]), True)
            if fail == len(projected):  # else rounding: keep the current result (RVO2)
                result = new
            distance = _det(d_i, p_i - result)
    return result


def orca_velocity_many(p_a, v_a, neighbours, v_pref, *, radius_m: float, time_horizon_s: float,
                       max_speed_m_s: float, time_step_s: float = 0.05) -> np.ndarray:
    """A's new velocity under ORCA against every neighbour ``(p_b, v_b)`` (module docstring):
    one :func:`orca_half_plane` each, nearest first (RVO2's neighbour order), then the linear
    program. No neighbour: ``v_pref`` within the speed disc."""
    p_a = np.asarray(p_a, float)
    order = sorted(neighbours, key=lambda n: float(dot(np.asarray(n[0], float) - p_a, np.asarray(n[0], float) - p_a)))
    lines = [orca_half_plane(p_a, v_a, p_b, v_b, radius_m=radius_m, time_horizon_s=time_horizon_s,
                             time_step_s=time_step_s) for p_b, v_b in order]
    result, fail = _lp2(lines, max_speed_m_s, v_pref, False)
    if fail < len(lines):
        result = _lp3(lines, fail, max_speed_m_s, result)
    return np.asarray(result, float)
