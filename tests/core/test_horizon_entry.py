"""The vertical family's decision horizon counts to the first predicted entry within the conflict
distance, not to the closest approach (near parallel, the UAVs are inside long before it); the
lateral families keep the paper's horizon on t_min. Expected times from hand geometry."""

import math

import numpy as np
import pytest

from drake_ca.core.config import EncounterConfig
from drake_ca.core.encounter import Encounter, decision_time, predict_collision
from tests.legacy_vc import legacy_vc

VC = legacy_vc(vertical_profile="step", conflict_margin_m=0.5)


def _pair(sep_x, miss, closing):
    """A at the origin along +x at 15 m/s; B ``sep_x`` ahead, ``miss`` to the side, slower by
    ``closing``: straight flight's closest approach is ``miss`` at t = sep_x / closing."""
    return Encounter(np.array([[0.0, 0.0]]), np.array([[15.0, 0.0]]), np.array([[sep_x, miss]]),
                     np.array([[15.0 - closing, 0.0]]))


def test_near_parallel_the_vertical_family_decides_at_the_entry_not_ten_s_before_the_closest_approach():
    enc = _pair(20.0, 0.5, 0.5)  # closest approach 0.5 m at 40 s
    d_c = VC.conflict_distance_m
    entry = (20.0 - math.sqrt(d_c**2 - 0.5**2)) / 0.5  # |B - A| = d_c first
    t1_vc = decision_time(enc, detection_range_m=30.0, config=VC)[0]
    assert t1_vc == pytest.approx(entry - VC.horizon_s, abs=1e-9)
    lateral = EncounterConfig()
    assert decision_time(enc, detection_range_m=30.0, config=lateral)[0] == pytest.approx(40.0 - lateral.horizon_s)


def test_already_inside_the_conflict_distance_the_prediction_holds_at_once():
    enc = _pair(1.2, 0.5, 0.05)  # 1.3 m apart, closest approach in 24 s
    assert bool(predict_collision(enc, horizon_s=VC.horizon_s, collision_distance_m=VC.conflict_distance_m,
                                  config=VC).predicted[0])
    assert not bool(predict_collision(enc, horizon_s=VC.horizon_s, collision_distance_m=VC.conflict_distance_m)
                    .predicted[0])  # the paper's horizon on t_min: not yet
    assert decision_time(enc, detection_range_m=1.62, config=VC)[0] == 0.0


def test_head_on_the_two_horizons_agree_where_the_range_decides():
    enc = _pair(11.0, 0.0, 33.0)  # closes in 1/3 s: the range crossing comes first either way
    for cfg in (VC, EncounterConfig()):
        assert decision_time(enc, detection_range_m=11.5, config=cfg)[0] == 0.0
