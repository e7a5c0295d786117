"""The altitude levels in closed form: the time to go and the detection range n levels need.

The antipodal circle (:func:`drake_ca.core.traffic.circle`) is the design case: n UAVs at the
cruise speed V meet at the centre at one instant, every pair head-on to its own angle, so every
pair must be vertically apart there. The levels protocol (:mod:`drake_ca.core.vertical.levels`,
:mod:`drake_ca.core.vertical.level_plan`) has the whole circle decide together, ``T`` before the
meeting, rank by world course (UAV k, course 2 pi k / n, takes level k) and fly the scaled climb
and descent shapes. This module gives, from constant accelerations only:

* :func:`level_commands`: a level plan as its piecewise-constant vertical accelerations (the
  commands of :mod:`drake_ca.evaluation.hedge_design`: reaction, push, brake, hold; the return
  comes after the hold, when every pair is far apart, which :func:`circle_margin` checks);
* :func:`circle_margin`: the smallest 3-D separation over all pairs and all time, exact per
  constant-acceleration piece (:func:`drake_ca.evaluation.hedge_design.min_separation`: pair
  (i, j) closes head-on at 2 V sin(pi |i - j| / n) with no miss);
* :func:`circle_time_needed`: the smallest ``T`` at which it is at least d_col + the separation
  margin (1.52 m, R_req's requirement), and :func:`circle_design` the table of docs/traffic.md:
  that time, the detection range it needs (the circle decides when neighbours, the closest
  pairs, come within range: R = 2 V T sin(pi / n)), the levels' spacing at the meeting and the
  highest climb and deepest descent.

The decision instant is the trigger itself (perfect sensing, as the Drake circle flies); R_req's
convention would add the sensor's latency and period to ``T`` (``latency_s``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drake_ca.core.config import EncounterConfig, as_vertical_config
from drake_ca.core.errors import check_int, check_range
from drake_ca.core.vertical.level_plan import level_plan, level_shapes, level_spacing_m
from drake_ca.evaluation.hedge_design import min_separation

SCAN_STEP_S = 0.01
"""The time to go is scanned on this grid before it is bisected."""
T_MAX_S = 6.0
"""No time to go longer than this is searched."""


def level_commands(breaks_s, z_coefficients) -> list:
    """A level plan as its piecewise-constant vertical accelerations.

    Args:
        breaks_s: The plan's breaks (s).
        z_coefficients: Its normalised z coefficients ``(S, 8)``.

    Returns:
        ``[(t, a), ...]``: each quadratic piece's acceleration ``a`` (m/s^2) from its start ``t``
        (s after the first break), up to the first piece of higher degree (the return), which is
        listed with ``a`` = 0.
    """
    b = np.asarray(breaks_s, dtype=float)
    out = []
    for k, c in enumerate(np.asarray(z_coefficients, dtype=float)):
        if np.any(np.abs(c[3:]) > 1e-12):
            out.append((b[k] - b[0], 0.0))
            break
        h = b[k + 1] - b[k]
        out.append((b[k] - b[0], 2.0 * c[2] / (h * h)))
    return out


def _plans(n: int, t_go_s: float, config: EncounterConfig, climb_band_m: float):
    shapes = level_shapes(
        t_decision_s=0.0, t_cpa_s=t_go_s, t_last_s=t_go_s, config=config, climb_band_m=climb_band_m
    )
    return shapes, [level_plan(k, n, shapes) for k in range(n)]


def circle_margin(
    n: int,
    t_go_s: float,
    *,
    config: EncounterConfig,
    climb_band_m: float = 20.0,
    strict: bool = True,
) -> float:
    """The smallest 3-D separation of the n-circle deciding ``t_go_s`` before the meeting.

    Args:
        n: The number of UAVs.
        t_go_s: The time from the decision to the meeting (s).
        config: The encounter's settings (vertical family).
        climb_band_m: The levels' band above the cruise altitude (m).
        strict: What a plan whose return starts while its pair is closer horizontally than
            3 x d_col (the commands stop there) does: raise (True) or count as no separation.

    Returns:
        The smallest separation over all pairs and all time (m; 0 for the case above with
        ``strict=False``: so short a time to go is not designed for).

    Raises:
        ValueError: That case, with ``strict=True``.
    """
    cfg = as_vertical_config(config)
    v = cfg.speed_m_s
    _, plans = _plans(n, t_go_s, cfg, climb_band_m)
    cmds = [level_commands(b, z) for b, z, _, _ in plans]
    worst = math.inf
    for i in range(n):
        for j in range(i + 1, n):
            closing = 2.0 * v * abs(math.sin(math.pi * (j - i) / n))
            for c in (cmds[i], cmds[j]):
                if (
                    c
                    and c[-1][1] == 0.0
                    and closing * abs(c[-1][0] - t_go_s) < 3.0 * cfg.collision_distance_m
                ):
                    if not strict:
                        return 0.0
                    raise ValueError(
                        f"n={n}, t_go_s={t_go_s}: a return starts {c[-1][0]:.3f} s in, near the meeting"
                    )
            worst = min(
                worst, min_separation(cmds[i], cmds[j], t_cpa_s=t_go_s, closing_m_s=closing)
            )
    return worst


def circle_time_needed(
    n: int, *, config: EncounterConfig, climb_band_m: float = 20.0, required_m: float | None = None
) -> float:
    """The smallest time to go at which the n-circle keeps the required separation.

    The first safe point of a :data:`SCAN_STEP_S` grid, bisected from the last unsafe one to
    1e-6 s.

    Args:
        n: The number of UAVs, 2 ... 64.
        config: The encounter's settings (vertical family).
        climb_band_m: The levels' band above the cruise altitude (m).
        required_m: The separation to keep (m); None: d_col + the separation margin.

    Returns:
        The time from decision to meeting (s); inf if none up to :data:`T_MAX_S` is safe.

    Raises:
        InputError: ``n`` outside [2, 64].
    """
    check_int("n", n, 2, 64)
    cfg = as_vertical_config(config)
    need = cfg.required_separation_m if required_m is None else float(required_m)

    def ok(t):
        return circle_margin(n, t, config=cfg, climb_band_m=climb_band_m, strict=False) >= need

    lo = cfg.reaction_time_s
    hi = lo + SCAN_STEP_S
    while not ok(hi):
        lo, hi = hi, hi + SCAN_STEP_S
        if hi > T_MAX_S:
            return math.inf
    while hi - lo > 1e-6:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return hi


@dataclass(frozen=True)
class CircleDesign:
    """One row of the design table (module docstring)."""

    n: int
    time_to_go_s: float
    detection_range_m: float
    """2 V T sin(pi / n): the neighbours' range when the circle decides."""
    detection_range_rreq_m: float
    """The same with the latency and sensor period added to T (R_req's convention)."""
    spacing_m: float
    """The levels' spacing at the meeting."""
    climb_m: float
    """The top level's highest offset (the climb band bounds it)."""
    descent_m: float
    """The bottom level's deepest offset (the band below bounds it)."""


def circle_design(
    ns=(3, 4, 6, 8, 12, 16),
    *,
    config: EncounterConfig,
    climb_band_m: float = 20.0,
    latency_s: float = 0.06,
) -> list:
    """The design table of docs/traffic.md (module docstring).

    Args:
        ns: The circle sizes.
        config: The encounter's settings (vertical family).
        climb_band_m: The levels' band above the cruise altitude (m).
        latency_s: R_req's latency plus sensor period (s; 50 + 10 ms), for the second range.

    Returns:
        One :class:`CircleDesign` per n, in the order of ``ns``.
    """
    check_range("latency_s", latency_s, 0.0, 1.0)
    cfg = as_vertical_config(config)
    rows = []
    for n in ns:
        t = circle_time_needed(n, config=cfg, climb_band_m=climb_band_m)
        circle_margin(
            n, t, config=cfg, climb_band_m=climb_band_m
        )  # every return is after the meeting
        shapes, plans = _plans(n, t, cfg, climb_band_m)
        chord = 2.0 * cfg.speed_m_s * math.sin(math.pi / n)
        rows.append(
            CircleDesign(
                n,
                t,
                chord * t,
                chord * (t + latency_s),
                level_spacing_m(n, shapes),
                float(shapes.climb.z_coefficients[:, 0].max()),
                float(-shapes.descent.z_coefficients[:, 0].min()),
            )
        )
    return rows


__all__ = [
    "SCAN_STEP_S",
    "T_MAX_S",
    "CircleDesign",
    "circle_design",
    "circle_margin",
    "circle_time_needed",
    "level_commands",
]
