"""The miss-aware DC sense: a miss that both-turn-left closes, the miss-aware sense widens."""

import numpy as np
import pytest

from drake_ca.core.config import EncounterConfig
from drake_ca.core.encounter import Encounter, general_encounter
from drake_ca.core.maneuvers import (
    dc_turn_senses,
    decision_context,
    plan_encounter,
    trajectory_coefficients,
)
from drake_ca.core.policy import DC
from drake_ca.core.separation import minimum_separation

CFG = EncounterConfig()


def _dense_dmin(plan, i):
    """Independent check: both plans' positions sampled densely from their normalised
    polynomials (Horner by hand) over [t1, t5]."""
    b = plan.context.breaks_s[i]
    t = np.linspace(b[0], b[-1], 40_001)
    seg = np.clip(np.searchsorted(b, t, side="right") - 1, 0, 3)
    s = ((t - b[seg]) / np.diff(b)[seg])[:, None]
    pos = {}
    for k in ("a", "b"):
        c = trajectory_coefficients(plan, k)[i][seg]  # (T, 8, 2)
        val = np.zeros((t.size, 2))
        for p in range(7, -1, -1):
            val = val * s + c[:, p, :]
        pos[k] = val
    return np.linalg.norm(pos["b"] - pos["a"], axis=1).min()


@pytest.mark.parametrize("angle", [180.0, 150.0, 120.0])
def test_a_miss_that_turning_left_closes_is_widened_by_the_miss_aware_sense(angle):
    miss = 1.0
    for side in (1.0, -1.0):
        enc = general_encounter(np.array([angle]), 30.0, speed_a_m_s=16.67, speed_b_m_s=16.67,
                                miss_distance_m=miss, miss_side=side)
        ctx = decision_context(enc, detection_range_m=np.array([30.0]), config=CFG)
        left = plan_encounter(ctx, np.array([DC]), np.array([3.0]))
        aware = plan_encounter(ctx, np.array([DC]), np.array([3.0]), dc_sense="miss")
        d_left, d_aware = minimum_separation(left)[0], minimum_separation(aware)[0]
        assert d_aware <= _dense_dmin(aware, 0) + 1e-9 and d_aware == pytest.approx(_dense_dmin(aware, 0), abs=2e-3)
        assert d_aware > miss + 0.3  # widened
        sa, sb = dc_turn_senses(enc)
        if sa[0] == 1.0 and sb[0] == 1.0:  # the peer passes on the right: left widens too
            assert d_left == pytest.approx(d_aware)
        else:  # on the left: turning left first closes the miss
            assert d_left < d_aware - 0.3
    assert {tuple(dc_turn_senses(general_encounter(np.array([180.0]), 30.0, speed_a_m_s=16.67, speed_b_m_s=16.67,
                                                   miss_distance_m=miss, miss_side=sd)))[0][0] for sd in (1, -1)} \
        == {1.0, -1.0}


def test_both_views_choose_senses_that_each_widen_and_a_small_miss_turns_left():
    rng = np.random.default_rng(2)
    enc = general_encounter(rng.uniform(1, 180, 500), 20.0, speed_a_m_s=rng.uniform(10, 16.67, 500),
                            speed_b_m_s=rng.uniform(10, 16.67, 500), miss_distance_m=rng.uniform(0, 1.4, 500),
                            miss_side=np.where(rng.random(500) < 0.5, 1.0, -1.0))
    sa, sb = dc_turn_senses(enc)
    tb, ta = dc_turn_senses(Encounter(enc.p_b, enc.v_b, enc.p_a, enc.v_a))
    np.testing.assert_array_equal(sa, ta)
    np.testing.assert_array_equal(sb, tb)
    small = general_encounter(np.array([180.0]), 20.0, speed_a_m_s=16.67, speed_b_m_s=16.67, miss_distance_m=0.1)
    assert tuple(float(x[0]) for x in dc_turn_senses(small)) == (1.0, 1.0)
    with pytest.raises(ValueError, match="dc_sense='up' is not allowed; use one of left, miss"):
        plan_encounter(decision_context(small, detection_range_m=np.array([20.0]), config=CFG), np.array([DC]),
                       np.array([3.0]), dc_sense="up")
