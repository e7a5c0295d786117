"""How often the two UAVs' vertical roles disagree under sensing noise (issue 17, item 2).

Roles are the one choice of the vertical family that both UAVs must make alike: if both climb
(or both descend) the maneuver separates nothing. Each UAV decides from its own view: its own
state exactly, the peer's with Gaussian position and velocity errors (latency compensated, so
only the noise is left). :func:`role_disagreement` draws encounters like the campaign's
(approach angle uniform over (0, 180] deg, 80 % conflicts with a miss distance uniform over
[0, d_col] on a random side, 20 % near misses up to 3 d_col), each turned by a uniform world
heading (the campaign's encounters all start with A along +x, which would hide a rule anchored
to the world frame), at the detection range of the full push (the geometric r* of the vertical
maneuver at 5 g), and counts the encounters whose two roles are not complementary. The rules
are :func:`drake_ca.core.vertical.plan.a_takes_reference_role`'s.

:func:`course_rule_disagreement_floor` is the same rate for the course rule in closed form
(docs/safety.md, "What the unmet targets need"), derived independently of the draws.
"""

from __future__ import annotations

import math
from dataclasses import replace
from functools import lru_cache

import numpy as np

from drake_ca.core.config import EncounterConfig, as_vertical_config
from drake_ca.core.detection import detection_ranges
from drake_ca.core.encounter import Encounter, general_encounter
from drake_ca.core.errors import check_range
from drake_ca.core.maneuvers import decision_context
from drake_ca.core.sensing import check_setting
from drake_ca.core.vertical.flyability import VerticalFlyability
from drake_ca.core.vertical.plan import VerticalManeuverBatch, a_takes_reference_role

_GRID_DEG = np.linspace(0.5, 180.0, 360)


@lru_cache(maxsize=8)
def _full_push_ranges(cfg) -> np.ndarray:
    """Geometric r* of the full push on :data:`_GRID_DEG` (the detection range of the draws)."""
    return detection_ranges(VerticalManeuverBatch([cfg.max_push_g], config=cfg), _GRID_DEG, config=cfg,
                            flyability=VerticalFlyability(cfg)).r_star_m[0]


def draw_encounters(n: int, *, seed: int, config: EncounterConfig) -> Encounter:
    """``n`` world-frame encounters of the module docstring's distribution at detection."""
    rng = np.random.default_rng(seed)
    cfg = as_vertical_config(config)
    d_col = cfg.collision_distance_m
    angle = 180.0 - rng.random(n) * 180.0
    conflict = rng.random(n) >= 0.2
    u = rng.random(n)
    miss = np.where(conflict, u * d_col, d_col + (1.0 - u) * 2.0 * d_col)
    side = np.where(rng.random(n) < 0.5, 1.0, -1.0)
    r = np.maximum(np.interp(angle, _GRID_DEG, _full_push_ranges(replace(cfg, role_rule="reference"))), miss + 1e-3)
    enc = general_encounter(angle, r, speed_a_m_s=cfg.speed_m_s, speed_b_m_s=cfg.speed_m_s,
                            miss_distance_m=miss, miss_side=side)
    heading = rng.uniform(0.0, 2.0 * np.pi, n)
    return enc.turned(heading)


def role_disagreement(*, role_rule: str, position_noise_std_m: float, velocity_noise_std_m_s: float,
                      n: int = 20_000, seed: int = 0, config: EncounterConfig | None = None) -> dict:
    """Fraction of encounters whose two UAVs both take, or both refuse, the reference role.

    Returns:
        ``{"n", "disagreements", "rate", "rule", "position_noise_std_m", "velocity_noise_std_m_s"}``;
        only encounters both UAVs see as conflicts that need a maneuver count in ``n``.
    """
    check_setting("position_noise_std_m", position_noise_std_m)
    check_setting("velocity_noise_std_m_s", velocity_noise_std_m_s)
    check_range("n", n, 1, 10_000_000)
    cfg = replace(as_vertical_config(config or EncounterConfig(maneuver_family="vc")), role_rule=role_rule)
    enc = draw_encounters(n, seed=seed, config=cfg)
    rng = np.random.default_rng([seed, 1])
    noisy = lambda x, s: x + s * rng.standard_normal(x.shape)  # noqa: E731
    view_a = Encounter(enc.p_a, enc.v_a, noisy(enc.p_b, position_noise_std_m), noisy(enc.v_b, velocity_noise_std_m_s))
    view_b = Encounter(enc.p_b, enc.v_b, noisy(enc.p_a, position_noise_std_m), noisy(enc.v_a, velocity_noise_std_m_s))
    r = np.linalg.norm(enc.p_b - enc.p_a, axis=-1)
    ctx_a = decision_context(view_a, detection_range_m=r, config=cfg)
    ctx_b = decision_context(view_b, detection_range_m=r, config=cfg)
    both = ctx_a.active & ctx_b.active
    a_ref = a_takes_reference_role(ctx_a, cfg)
    b_ref = a_takes_reference_role(ctx_b, cfg)
    bad = both & (a_ref == b_ref)
    return {"rule": role_rule, "position_noise_std_m": position_noise_std_m,
            "velocity_noise_std_m_s": velocity_noise_std_m_s, "n": int(both.sum()),
            "disagreements": int(bad.sum()), "rate": float(bad.sum() / max(both.sum(), 1))}


def course_rule_disagreement_floor(*, velocity_noise_std_m_s: float, speed_min_m_s: float,
                                   speed_max_m_s: float | None = None, reports: int = 1) -> float:
    """Closed-form rate at which the course rule's two roles disagree (both UAVs decided).

    Each UAV knows its own course exactly and reads the peer's from a velocity report with
    isotropic Gaussian noise of std sigma_v per axis, the mean of ``reports`` independent
    reports: to first order the read course is off by a Gaussian angle of std
    sigma_c = sigma_v / (V sqrt(reports)). The roles disagree when the peer's reading of a
    course puts it on the other side of the 0/360 deg wrap. For a course at a distance x from
    the wrap that happens with probability Phi(-|x| / sigma_c); a uniform world heading makes x
    uniform, so per UAV the rate is (1 / 2 pi) int Phi(-|x| / sigma_c) dx = sigma_c / (pi sqrt(2 pi))
    (for sigma_c << pi), and for the two UAVs twice that. With both speeds equal to V uniform
    over [speed_min_m_s, speed_max_m_s] (the campaign's draw), 1 / V is replaced by its mean
    ln(max / min) / (max - min). Left out: the near-parallel fallback (courses closer than
    ``course_rule_min_deg``, where the reference rule decides) and both courses at the wrap.

    Args:
        velocity_noise_std_m_s: sigma_v (m/s per axis, >= 0).
        speed_min_m_s: the speed, or the lower end of its uniform range (m/s, > 0).
        speed_max_m_s: the upper end (None: the speed is ``speed_min_m_s``).
        reports: independent reports averaged into the read velocity (>= 1).

    Returns:
        The probability that the roles disagree, per encounter both UAVs decided.
    """
    check_setting("velocity_noise_std_m_s", velocity_noise_std_m_s)
    check_range("speed_min_m_s", speed_min_m_s, 0.0, 1e3, low_open=True)
    high = speed_min_m_s if speed_max_m_s is None else speed_max_m_s
    check_range("speed_max_m_s", high, speed_min_m_s, 1e3)
    check_range("reports", reports, 1, 100_000)
    inverse_speed = (1.0 / speed_min_m_s if high == speed_min_m_s
                     else math.log(high / speed_min_m_s) / (high - speed_min_m_s))
    sigma_c = velocity_noise_std_m_s * inverse_speed / math.sqrt(reports)
    return 2.0 * sigma_c / (math.pi * math.sqrt(2.0 * math.pi))


__all__ = ["course_rule_disagreement_floor", "draw_encounters", "role_disagreement"]
