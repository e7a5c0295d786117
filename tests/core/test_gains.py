"""The gains base shared by both tracking controllers (drake_ca.core.gains)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from drake_ca.core.flatness_law import FlatnessGains
from drake_ca.core.gains import TrackingGains


def test_flatness_gains_derive_from_the_base():
    gains = FlatnessGains()
    assert isinstance(gains, TrackingGains)
    # wn = 5, 30, 10 rad/s, critically damped: kp = wn^2, kd = 2 wn
    assert (gains.position_kp_1_s2, gains.position_kd_1_s) == (25.0, 10.0)
    assert (gains.attitude_kp_1_s2, gains.attitude_kd_1_s) == (900.0, 60.0)
    assert (gains.yaw_kp_1_s2, gains.yaw_kd_1_s) == (100.0, 20.0)
    assert gains.max_collective_fraction == 1.0 and gains.max_rate_rad_s == math.inf


def test_gains_are_frozen_and_keyword_only():
    with pytest.raises(dataclasses.FrozenInstanceError):
        FlatnessGains().position_kp_1_s2 = 1.0
    with pytest.raises(TypeError):
        TrackingGains(25.0)


@pytest.mark.parametrize("kwargs, name", [
    (dict(yaw_kd_1_s=0.0), "yaw_kd_1_s"),
    (dict(max_collective_fraction=1.5), "max_collective_fraction"),
    (dict(min_collective_fraction=0.5, max_collective_fraction=0.4), "min_collective_fraction"),
    (dict(max_rate_rad_s=0.0), "max_rate_rad_s"),
])
def test_flatness_gains_validation_names_the_setting(kwargs, name):
    with pytest.raises(ValueError, match=name):
        FlatnessGains(**kwargs)


def test_force_bounds_are_fractions_of_four_rotor_limits():
    from drake_ca.core.config import VehicleConfig

    total = 4 * 2.0 * 9.81  # 4 rotors of 2 m g each for the 1 kg vehicle
    low, high = FlatnessGains(max_collective_fraction=0.5).force_bounds_n(VehicleConfig())
    assert low == pytest.approx(0.02 * total) and high == pytest.approx(0.5 * total)
