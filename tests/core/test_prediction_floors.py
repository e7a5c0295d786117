"""The exact short cuts of the per-tick checks: each may only skip work whose answer it proves.

- :func:`drake_ca.core.vertical.escape.horizontal_floor_m` is never above the sampled 3-D minimum
  that :func:`~drake_ca.core.vertical.escape.predicted_min_separation` reports, and on one straight
  line it is the closed-form miss distance.
- :func:`drake_ca.core.encounter.trigger_prediction` gives what the array prediction alone gives
  (its plain-float pre-check only says "no" where the prediction says "no").
"""

import math

import numpy as np

from drake_ca.core.config import EncounterConfig
from drake_ca.core.encounter import (
    RANGE_TOLERANCE_M,
    Encounter,
    predict_collision,
    trigger_prediction,
)
from drake_ca.core.vertical.escape import (
    escape_coefficients,
    horizontal_floor_m,
    plan_escape,
    predicted_min_separation,
)


def _random_plan(rng):
    s = int(rng.integers(1, 6))
    breaks = np.cumsum(np.r_[rng.uniform(0.0, 3.0), rng.uniform(0.05, 2.0, s)])
    coeffs = np.zeros((s, 8, 3))
    coeffs[:, 0, :2] = rng.normal(0.0, 20.0, (s, 2))
    coeffs[:, 1, :2] = rng.normal(0.0, 20.0, (s, 2))
    coeffs[:, :, 2] = rng.normal(0.0, 3.0, (s, 8))
    return breaks, coeffs


def test_the_floor_is_never_above_the_sampled_minimum():
    rng = np.random.default_rng(7)
    for _ in range(500):
        breaks, coeffs = _random_plan(rng)
        p, v = rng.normal(0.0, 20.0, 3), rng.normal(0.0, 20.0, 3)
        t0 = rng.uniform(breaks[0] - 1.0, breaks[-1])
        t1 = t0 + rng.uniform(0.0, 4.0)
        floor = horizontal_floor_m(breaks, coeffs, p, v, t0, t1)
        assert floor <= predicted_min_separation(breaks, coeffs, p, v, t0, t1)[0] + 1e-12


def test_on_one_line_the_floor_is_the_miss_distance():
    # own UAV on the x axis at 10 m/s, z an escape; the peer head-on at 10 m/s, 3 m to the side:
    # the horizontal closest approach is 3 m, at t = 100 / 20 = 5 s
    esc = plan_escape(t0_s=0.0, z0_m=10.0, vz0_m_s=0.0, az0_m_s2=0.0, sense=1, push_m_s2=20.0, brake_m_s2=10.0,
                      t_cpa_s=5.0, reaction_s=0.1, hold_s=1.0, cruise_altitude_m=10.0, band_m=20.0)
    coeffs = escape_coefficients(esc, (0.0, 0.0), (10.0, 0.0), 0.0)
    peer_p, peer_v = np.array([100.0, 3.0, 10.0]), np.array([-10.0, 0.0, 0.0])
    assert math.isclose(horizontal_floor_m(esc.breaks_s, coeffs, peer_p, peer_v, 0.0, 6.0), 3.0, abs_tol=1e-12)
    # the window ends before the closest approach: the distance at its end, 2 s early (40 m closing)
    assert math.isclose(horizontal_floor_m(esc.breaks_s, coeffs, peer_p, peer_v, 0.0, 3.0), math.hypot(40.0, 3.0),
                        abs_tol=1e-9)


def test_a_curved_horizontal_plan_gets_no_floor():
    breaks, coeffs = np.array([0.0, 1.0]), np.zeros((1, 8, 3))
    coeffs[0, 2, 0] = 1.0  # x has a quadratic term: not on a line
    assert horizontal_floor_m(breaks, coeffs, np.array([50.0, 0.0, 0.0]), np.zeros(3), 0.0, 1.0) == 0.0


def test_the_trigger_is_the_array_predictions_answer():
    cfg = EncounterConfig()
    rng = np.random.default_rng(3)
    agree = hits = 0
    for _ in range(4000):
        p_own, p_oth = rng.uniform(-15.0, 15.0, 2), rng.uniform(-15.0, 15.0, 2)
        v_own = rng.normal(0.0, 12.0, 2)
        # a third of the peers on a near-collision course, so the predicted branch is exercised
        v_oth = (v_own - (p_oth - p_own) * rng.uniform(0.1, 2.0) + rng.normal(0.0, 0.3, 2)
                 if rng.random() < 0.33 else rng.normal(0.0, 12.0, 2))
        got = trigger_prediction(p_own, v_own, p_oth, v_oth, range_m=20.0, config=cfg)
        sep = math.hypot(*(p_oth - p_own))
        pred = predict_collision(Encounter(p_own, v_own, p_oth, v_oth), horizon_s=cfg.horizon_s,
                                 collision_distance_m=cfg.conflict_distance_m, config=cfg)
        want = sep <= 20.0 + RANGE_TOLERANCE_M and bool(pred.predicted)
        assert (got is not None) == want
        if got is not None:
            assert got[0] == sep and float(got[1].t_min_s) == float(pred.t_min_s)
            hits += 1
        agree += 1
    assert hits > 100  # the predicted branch was exercised
