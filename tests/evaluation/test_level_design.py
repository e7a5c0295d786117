"""The altitude levels in closed form (evaluation/level_design; docs/traffic.md, "Levels: design")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drake_ca.core.config import VerticalEncounterConfig
from drake_ca.core.vertical.escape import evaluate
from drake_ca.core.vertical.level_plan import level_plan, level_shapes
from drake_ca.evaluation.level_design import (
    circle_design,
    circle_margin,
    circle_time_needed,
    level_commands,
)

CFG = VerticalEncounterConfig()
V, G, TR = CFG.speed_m_s, CFG.vehicle.gravity_m_s2, CFG.reaction_time_s


def _sampled_margin(n, t_go):
    """The same circle's smallest separation from the plans' polynomials, sampled every 0.1 ms
    (not the commands and not the cubic roots)."""
    s = level_shapes(t_decision_s=0.0, t_cpa_s=t_go, t_last_s=t_go, config=CFG, climb_band_m=20.0)
    t = np.arange(0.0, t_go + 1.0, 1e-4)
    z = [evaluate(b, c[:, :, None], t)[:, 0] for b, c, _, _ in (level_plan(k, n, s) for k in range(n))]
    worst = math.inf
    for i in range(n):
        for j in range(i + 1, n):
            h = 2.0 * V * abs(math.sin(math.pi * (j - i) / n)) * np.abs(t_go - t)
            worst = min(worst, float(np.min(np.hypot(h, z[i] - z[j]))))
    return worst


@pytest.mark.parametrize("n,t_go", [(3, 0.45), (4, 0.6), (8, 1.0)])
def test_the_exact_margin_is_the_sampled_one(n, t_go):
    exact = circle_margin(n, t_go, config=CFG)
    assert exact <= _sampled_margin(n, t_go) + 1e-9
    assert exact == pytest.approx(_sampled_margin(n, t_go), abs=2e-4)


def test_the_commands_of_a_level_plan_are_its_accelerations():
    # the top: 5 g from t_r to t_c = 0.35 s (tau 0.25 s: it stays under 20 m), braking at 5/6 g for
    # 6 tau, a hold (acceleration 0); the commands end at the return
    s = level_shapes(t_decision_s=0.0, t_cpa_s=0.35, t_last_s=0.35, config=CFG, climb_band_m=20.0)
    b, c, _, _ = level_plan(2, 3, s)
    cmds = np.array(level_commands(b, c))
    assert cmds == pytest.approx(np.array([(0.0, 0.0), (TR, 5 * G), (0.35, -5 * G / 6), (0.35 + 0.25 * 6, 0.0),
                                           (b[-2] - b[0], 0.0)]), abs=1e-9)


def test_two_uavs_need_the_time_of_a_climb_against_a_descent_by_hand():
    # n = 2 is head-on (closing 2 V): push 5 g up and 5/6 g down from t_r, held through t_c: the
    # vertical gap is (35/6) g (t - t_r)^2 / 2; the time to go is where the smallest 3-D distance,
    # found here on a fine grid of closest-approach times and instants, first reaches 1.52 m
    da = 35.0 / 6.0 * G
    t = np.linspace(0.0, 1.0, 20001)

    def margin(t_go):
        gap = 0.5 * da * np.clip(np.minimum(t, t_go) - TR, 0.0, None) ** 2  # only the part before t_c matters
        return float(np.min(np.hypot(2.0 * V * (t_go - t), gap)[t <= t_go]))

    grid = np.arange(0.30, 0.40, 1e-4)
    by_hand = grid[np.argmax([margin(x) >= CFG.required_separation_m for x in grid])]
    assert circle_time_needed(2, config=CFG) == pytest.approx(by_hand, abs=2e-4)


def _check_rows(rows):
    for r in rows.values():
        chord = 2.0 * V * math.sin(math.pi / r.n)
        assert r.detection_range_m == pytest.approx(chord * r.time_to_go_s)
        assert r.detection_range_rreq_m == pytest.approx(chord * (r.time_to_go_s + 0.06))
        assert r.spacing_m >= CFG.required_separation_m  # the levels' spacing at the meeting
        assert r.climb_m <= 20.0 + 1e-9 and r.descent_m <= 8.0 + 1e-9
        # just short of the time, some pair is closer than 1.52 m
        assert circle_margin(r.n, r.time_to_go_s - 2e-3, config=CFG, strict=False) < CFG.required_separation_m
    # every n is inside the committed model's 13.67 m (perfect sensing)
    assert max(r.detection_range_m for r in rows.values()) < 13.67


def test_three_and_four_levels_need_more_time_than_two_and_fit_the_model_range():
    rows = {r.n: r for r in circle_design((3, 4), config=CFG)}
    assert circle_time_needed(2, config=CFG) < rows[3].time_to_go_s < rows[4].time_to_go_s
    assert rows[3].detection_range_m > rows[4].detection_range_m
    _check_rows(rows)


@pytest.mark.slow
def test_more_levels_need_more_time_but_less_range_and_sixteen_fill_the_band():
    rows = {r.n: r for r in circle_design((4, 8, 16), config=CFG)}
    times = [rows[n].time_to_go_s for n in (4, 8, 16)]
    assert times == sorted(times)
    assert rows[4].detection_range_m > rows[8].detection_range_m > rows[16].detection_range_m
    _check_rows(rows)
    # 16 levels fill the band: the climb band at its 20 m, the ground side at its 8 m
    assert rows[16].climb_m == pytest.approx(20.0) and rows[16].descent_m == pytest.approx(8.0)


def test_bad_input_is_one_line():
    with pytest.raises(ValueError, match=r"n=1 is outside the allowed range \[2, 64\]"):
        circle_time_needed(1, config=CFG)
