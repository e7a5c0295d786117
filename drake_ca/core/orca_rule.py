"""The two-agent ORCA velocity rule (Van den Berg et al. 2011): pure maths, no Drake.

Written out from RVO2's ``Agent::computeNewVelocity`` for one neighbour and no obstacles;
the steps and the defaults of :class:`OrcaConfig` are described in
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
