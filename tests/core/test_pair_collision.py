"""The collision distance of two different UAVs (:func:`pair_collision_distance_m`), by hand."""

import pytest

from drake_ca.core.config import VehicleConfig, pair_collision_distance_m
from drake_ca.core.vehicles import PRESETS, preset


@pytest.mark.parametrize(("a", "b", "by_hand"), [
    # the diameters of docs/vehicles.md, added: each UAV keeps one diameter about itself
    ("crazyflie", "paper", 2 * 0.028 * 2 ** 0.5 + 0.71),     # 0.7892 m
    ("x500", "px4_sih_quadx", 0.5 + 2 * 0.2 * 2 ** 0.5),      # 1.0657 m
    ("racing", "crazyflie_brushless", 2 * 0.041 * 2 ** 0.5 + 0.086),  # 0.2020 m
])
def test_pair_collision_distance_is_the_sum_of_the_diameters(a, b, by_hand):
    va, vb = preset(a).vehicle_config(), preset(b).vehicle_config()
    assert pair_collision_distance_m(va, vb) == pytest.approx(by_hand, abs=1e-12)
    assert pair_collision_distance_m(vb, va) == pair_collision_distance_m(va, vb)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_twins_keep_their_own_collision_distance_bit_for_bit(name):
    v = preset(name).vehicle_config()
    assert pair_collision_distance_m(v, v) == v.collision_distance_m


def test_the_pair_lies_between_its_two_vehicles():
    small, large = preset("crazyflie").vehicle_config(), VehicleConfig()
    d = pair_collision_distance_m(small, large)
    assert small.collision_distance_m < d < large.collision_distance_m
