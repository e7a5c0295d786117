"""R_req: the robust required range of the vertical family, against independent checks."""

from dataclasses import replace

import numpy as np
import pytest

from drake_ca.core.config import EncounterConfig
from drake_ca.core.detection import detection_ranges
from drake_ca.core.encounter import general_encounter
from drake_ca.core.required_range import SensorModel, required_ranges, true_min_separation
from drake_ca.core.vertical.flyability import VerticalFlyability
from drake_ca.core.vertical.plan import VerticalManeuverBatch
from drake_ca.core.vertical.step import step_push
from tests.legacy_vc import legacy_vc

CFG = legacy_vc(vertical_profile="step", altitude_band_m=8.0, role_rule="course",
                              conflict_margin_m=0.5)
PUSH = VerticalManeuverBatch([5.0], config=CFG)
PERFECT = SensorModel(position_noise_std_m=0.0, velocity_noise_std_m_s=0.0, latency_s=0.0, sensor_period_s=0.0,
                      speed_min_m_s=16.67, speed_max_m_s=16.67, draws=6)


def test_without_perturbations_r_req_is_r_star_up_to_the_miss():
    """Equal nominal speeds, perfect sensing, no latency: the draws differ only in the miss
    distance, and a zero miss is the hardest head-on (the miss adds horizontal separation), so
    R_req is r* of the same maneuver within the bisection tolerance (and never below it)."""
    angles = np.array([30.0, 90.0, 180.0])
    r_star = detection_ranges(PUSH, angles, config=CFG, flyability=VerticalFlyability(CFG)).r_star_m[0]
    zero_miss = replace(PERFECT, draws=1, miss_fraction=0.0)
    res = required_ranges(PUSH, angles, config=CFG, sensor=zero_miss, tolerance_m=0.005)
    np.testing.assert_allclose(res.r_req_nominal_m, r_star, atol=0.02)
    assert res.excluded.tolist() == [0, 0, 0]


def test_latency_and_the_sensor_period_add_closing_speed_times_their_sum():
    a = required_ranges(PUSH, [90.0], config=CFG, sensor=PERFECT)
    b = required_ranges(PUSH, [90.0], config=CFG, sensor=replace(PERFECT, latency_s=0.2, sensor_period_s=0.01))
    closing = 16.67 * np.sqrt(2.0)
    assert b.r_req_nominal_m[0] - a.r_req_nominal_m[0] == pytest.approx(0.21 * closing, rel=1e-9)
    assert b.r_req_m(90.0, 20.0) == pytest.approx(b.time_to_go_s[0] * 20.0)


def test_true_separation_of_identical_views_matches_the_head_on_formula():
    """Head-on, perfect views: both push through t3 = r / closing speed (A = a_c + a_d, the band
    does not cut the push at this range), then brake at A / kappa: the minimum over a dense grid
    of sqrt((closing (t3 - t))^2 + dz(t)^2), from the profile's definition."""
    r = 10.0
    enc = general_encounter(np.array([180.0]), r, speed_a_m_s=16.67, speed_b_m_s=16.67)
    d, coherent, _ = true_min_separation(enc, np.zeros((1, 8)), PUSH, CFG, PERFECT, samples=20_001)
    closing, t_r, k = 2 * 16.67, CFG.reaction_time_s, CFG.brake_ratio
    t3 = r / closing
    tau = t3 - t_r
    acc = (5.0 + 0.9) * 9.81
    t = np.linspace(t_r, t3 + k * tau, 400_001)
    s = np.maximum(t - t3, 0.0)
    push = np.minimum(t, t3) - t_r
    dz = 0.5 * acc * push**2 + acc * tau * s - 0.5 * acc / k * s**2
    expected = np.sqrt((closing * (t3 - t)) ** 2 + dz**2).min()
    assert step_push(5.0, tau, CFG)[2] == 1.0
    assert coherent[0]
    assert d[0] == pytest.approx(expected, abs=2e-3)


@pytest.mark.slow  # about 2 s
def test_noise_and_speeds_raise_r_req_above_r_star():
    res = required_ranges(PUSH, [90.0, 180.0], config=CFG, sensor=SensorModel(draws=40))
    r_star = detection_ranges(PUSH, [90.0, 180.0], config=CFG, flyability=VerticalFlyability(CFG)).r_star_m[0]
    assert np.all(res.r_req_nominal_m > r_star)
    assert np.all(res.r_req_nominal_m < 1.6 * np.array([7.19, 10.14]))  # the target at these angles


def test_r_req_never_detects_inside_its_floor():
    """Near parallel the closing speed goes to 0 and time to go x closing speed with it; below
    the table's first angle that would detect inside d_col. The floor is d_col + 2 x margin."""
    res = required_ranges(PUSH, [1.0, 90.0], config=CFG, sensor=PERFECT)
    assert res.floor_m == pytest.approx(1.42 + 0.1 + 0.1)
    closing_half_deg = 2 * 16.67 * np.sin(np.radians(0.25))
    assert res.r_req_m(0.5, closing_half_deg) == pytest.approx(res.floor_m)
    assert res.r_req_m(90.0, 16.67 * np.sqrt(2)) == pytest.approx(res.r_req_nominal_m[1])
    assert type(res).from_dict(res.as_dict()).floor_m == res.floor_m


def test_bad_settings_are_one_line_errors():
    for kwargs, message in [({"draws": 0}, "draws=0 is outside the allowed range [1, 100000]"),
                            ({"latency_s": -0.1}, "latency_s=-0.1 is outside the allowed range [0, 5]"),
                            ({"sensor_period_s": 0.02}, "sensor_period_s=0.02 is outside the allowed range (0, 0.01]"),
                            ({"speed_max_m_s": 5.0}, "speed_max_m_s=5 is outside the allowed range [10, 100]")]:
        with pytest.raises(ValueError) as err:
            SensorModel(**kwargs)
        assert message in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(ValueError, match="R_req is defined for the vertical family"):
        required_ranges(PUSH, [90.0], config=EncounterConfig())
    with pytest.raises(ValueError, match=r"conflict_margin_m=-1 is outside the allowed range \[0, 10\]"):
        legacy_vc(conflict_margin_m=-1.0)
