"""The speed order of the vertical roles (``VerticalEncounterConfig.speed_order_ratio``).

Where one UAV flies at least ``ratio`` times the other's speed the faster climbs, whatever the
courses say; between, the role rule decides as before; off (0) the configuration is the committed
one, bit for bit, and its training provenance does not change.
"""

from __future__ import annotations

import numpy as np
import pytest

from drake_ca.core.config import VerticalEncounterConfig, config_document
from drake_ca.core.errors import InputError
from drake_ca.core.vertical.plan import speed_order, upper_by_role_rule
from drake_ca.evaluation.campaign.factors import Factors


def test_the_faster_climbs_where_the_speeds_are_far_apart_and_the_rule_decides_between():
    fallback = np.array([True, False, True, False])
    v_a = np.array([[16.67, 0.0], [0.0, 16.67], [0.5, 0.0], [5.0, 0.0]])
    v_b = np.array([[0.0, 0.5], [0.3, 0.4], [0.0, 16.67], [0.0, 4.0]])
    # 33x and 33x: a climbs; 1/33: b climbs; 5 / 4 = 1.25 < 2.5: the fallback
    assert speed_order(v_a, v_b, ratio=2.5, fallback=fallback).tolist() == [True, True, False, False]
    # exactly the ratio counts as far apart: 5 / 2 = 2.5
    assert speed_order(np.array([5.0, 0.0]), np.array([0.0, 2.0]), ratio=2.5, fallback=False)


def test_both_uavs_take_complementary_roles_from_their_own_views():
    """Each UAV asks with itself as a: the views are swapped, so exactly one climbs."""
    cfg = VerticalEncounterConfig(speed_order_ratio=2.5)
    rng = np.random.default_rng(7)
    for _ in range(200):
        s = rng.uniform(0.3, 17.0, 2)
        c = rng.uniform(0.0, 2.0 * np.pi, 2)
        v_a, v_b = s[0] * np.array([np.cos(c[0]), np.sin(c[0])]), s[1] * np.array([np.cos(c[1]), np.sin(c[1])])
        ref = bool(rng.integers(2))
        a_up = bool(upper_by_role_rule(v_a, v_b, ref, cfg))
        b_up = bool(upper_by_role_rule(v_b, v_a, not ref, cfg))
        assert a_up != b_up


def test_off_is_the_role_rule_itself_and_leaves_the_provenance():
    off, on = VerticalEncounterConfig(), VerticalEncounterConfig(speed_order_ratio=2.5)
    v_a, v_b = np.array([16.67, 0.0]), np.array([0.0, 0.5])  # b's course is the larger
    assert not upper_by_role_rule(v_a, v_b, False, off)
    assert upper_by_role_rule(v_a, v_b, False, on)
    assert "speed_order_ratio" not in config_document(off)
    assert config_document(on)["speed_order_ratio"] == 2.5
    assert repr(off) == repr(on)  # the flyability predicate's hash reads the repr


@pytest.mark.parametrize("ratio", [1.0, 0.5, 101.0])
def test_a_ratio_out_of_range_is_one_line(ratio):
    with pytest.raises(ValueError, match=r"speed_order_ratio=.* is outside the allowed range \(1, 100\]"):
        VerticalEncounterConfig(speed_order_ratio=ratio)


def test_the_campaign_factor_needs_vehicles():
    with pytest.raises(InputError, match="speed_order_ratio=2.5 is not allowed without vehicle_a/vehicle_b"):
        Factors(speed_order_ratio=2.5)
    with pytest.raises(InputError, match="speed_order_ratio"):
        Factors(vehicle_a="mixed", vehicle_b="mixed", detection="r_req", speed_order_ratio=0.9)
