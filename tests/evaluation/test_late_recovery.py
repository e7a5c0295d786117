"""The information-timing bounds behind the two targets of issue 17 that R_req does not meet
(docs/safety.md, "What the unmet targets need"). Expected values are hand arithmetic from the
committed model's constants: reaction 0.1 s, latency 0.05 s, pushes 5 g up and 0.9 g down with
g = 9.81 m/s^2, d_col = 1.42 m, the 0.5 m/s climb-rate threshold."""

import json
import math

import numpy as np
import pytest
from scipy.stats import poisson

from drake_ca.core.paths import REPO_ROOT
from drake_ca.evaluation.campaign.config import load_campaign_config, model_encounter_config
from drake_ca.evaluation.coherence import course_rule_disagreement_floor, role_disagreement
from drake_ca.evaluation.late_recovery import collision_floors, late_recoveries
from drake_ca.evaluation.required_range import load_required_range

CFG = model_encounter_config(load_campaign_config(REPO_ROOT / "training/campaign_vertical/config.toml"))
RR = load_required_range(REPO_ROOT / "training/models/agent_best.json")
G, UP, DOWN, D_COL, REACT, LAT = 9.81, 5.0 * 9.81, 0.9 * 9.81, 1.42, 0.1, 0.05


def test_the_committed_constants_are_the_ones_the_hand_numbers_use():
    assert (CFG.max_push_g, CFG.descent_push_g, CFG.reaction_time_s, CFG.collision_distance_m) == (5.0, 0.9, 0.1, 1.42)
    assert CFG.vehicle.gravity_m_s2 == G and RR.sensor.latency_s == LAT


def test_the_timelines_by_hand():
    rec = late_recoveries(CFG, latency_s=LAT)
    together = math.sqrt(2 * D_COL / (UP + DOWN))  # 0.2215 s of relative push from rest
    assert rec["coherent"].separated_s == pytest.approx(REACT + together, abs=1e-9)
    # both climb: the peer's 5 g push shows 0.5 m/s after 0.5 / 49.05 s, seen 50 ms late
    assert rec["roles_both_climb"].learn_s == pytest.approx(0.1 + 0.5 / 49.05 + 0.05, abs=1e-9)
    assert rec["roles_both_climb"].separated_s == pytest.approx(0.1 + 0.5 / 49.05 + 0.05 + 0.1 + together, abs=1e-9)
    assert rec["roles_both_descend"].learn_s == pytest.approx(0.1 + 0.5 / 8.829 + 0.05, abs=1e-9)
    assert rec["straight_peer_climber"].separated_s == pytest.approx(0.1 + math.sqrt(2 * 1.42 / 49.05), abs=1e-9)
    # the descender descended 0.160 s at 0.9 g before it climbs alone at 5 g
    t = 0.5 / 49.05 + 0.05 + 0.1
    z0, v0 = -0.5 * 8.829 * t * t, -8.829 * t
    tau = (-v0 + math.sqrt(v0 * v0 + 2 * 49.05 * (1.42 - z0))) / 49.05
    assert rec["straight_peer_descender"].separated_s == pytest.approx(0.1 + t + tau, abs=1e-9)
    assert 0.54 < rec["straight_peer_descender"].separated_s < 0.545


def test_a_miss_needs_less_separation_and_a_zero_threshold_still_waits_for_the_reaction():
    wide = late_recoveries(CFG, latency_s=LAT, miss_m=1.0)["roles_both_climb"]
    assert wide.separated_s == pytest.approx(0.1 + 0.5 / 49.05 + 0.05 + 0.1
                                             + math.sqrt(2 * math.sqrt(1.42**2 - 1.0) / (UP + DOWN)), abs=1e-9)
    instant = late_recoveries(CFG, latency_s=LAT, threshold_m_s=0.0)["roles_both_climb"]
    assert instant.separated_s == pytest.approx(0.1 + 0.05 + 0.1 + math.sqrt(2 * 1.42 / (UP + DOWN)), abs=1e-9)


def test_the_coherent_maneuver_fits_every_time_to_go_of_the_table_and_the_late_ones_do_not_head_on():
    left = RR.time_to_go_s - RR.sensor.latency_s - RR.sensor.sensor_period_s
    rec = late_recoveries(CFG, latency_s=LAT)
    assert np.all(rec["coherent"].separated_s < left)
    head_on = left[-1]  # 0.350 s at 180 deg
    assert head_on < rec["roles_both_climb"].separated_s and head_on < rec["straight_peer_descender"].separated_s


def test_the_closed_form_role_disagreement_matches_the_draws():
    """The closed form against :func:`role_disagreement`'s Monte Carlo of the course rule at one
    speed (16.67 m/s): 2 sigma_c / (pi sqrt(2 pi)) with sigma_c = 0.1 / 16.67 rad is 0.152 %."""
    assert course_rule_disagreement_floor(velocity_noise_std_m_s=0.1, speed_min_m_s=16.67) == pytest.approx(
        2 * (0.1 / 16.67) / (math.pi * math.sqrt(2 * math.pi)), rel=1e-12)
    out = role_disagreement(role_rule="course", position_noise_std_m=0.0, velocity_noise_std_m_s=0.3,
                            n=40_000, seed=3)
    floor = course_rule_disagreement_floor(velocity_noise_std_m_s=0.3, speed_min_m_s=16.67)
    k, n = out["disagreements"], out["n"]
    assert abs(k - floor * n) < 4.0 * math.sqrt(floor * n)  # within 4 sigma of the binomial count


def test_averaged_reports_and_the_speed_range():
    one = course_rule_disagreement_floor(velocity_noise_std_m_s=0.1, speed_min_m_s=10.0, speed_max_m_s=16.67)
    assert one == pytest.approx(0.2540 * 0.1 * math.log(1.667) / 6.67, rel=1e-3)
    assert course_rule_disagreement_floor(velocity_noise_std_m_s=0.1, speed_min_m_s=10.0, speed_max_m_s=16.67,
                                          reports=9) == pytest.approx(one / 3.0, rel=1e-12)


def test_the_floors_are_consistent_with_the_committed_campaign_and_the_target_out_of_reach():
    """At the campaign's cruise speed (16.67 m/s) the roles disagree in 0.152 % of decided
    encounters (measured: 13 of 8457) and 80 % of those are unrecoverable: a floor of 0.097 %,
    9.7 expected collisions in 10,000, where the target (a CP upper bound <= 1e-3) needs at most
    3; with a mean of 9.7 that happens with probability 1.6 %."""
    floors = collision_floors(RR, CFG, grid=100)
    report = json.loads((REPO_ROOT / "training/campaign_vertical/report.json").read_text())
    nominal = next(g for g in report["groups"] if g["case"] == "nominal" and g["policy"] == "model")
    lo, hi = nominal["role_disagreement_rate"]["ci95"]
    assert floors["role_disagreement"] == pytest.approx(2 * (0.1 / 16.67) / (math.pi * math.sqrt(2 * math.pi)))
    assert lo < floors["role_disagreement"] < hi
    lo, hi = nominal["p_collision"]["ci95"]
    assert lo < floors["nominal_floor"] < hi
    assert 9.0e-4 < floors["nominal_floor"] < 1.0e-3
    assert poisson.cdf(3, 10_000 * floors["nominal_floor"]) < 0.02
    # over the R_req sensor's speed range (10-16.67 m/s) the floor is higher: 1 / V is larger
    assert collision_floors(RR, CFG, grid=100, speed_m_s=(10.0, 16.67))["nominal_floor"] > floors["nominal_floor"]
    # a straight peer (the campaign's draw is mirror-symmetric: world_mirror): a floor above the
    # measured interval would falsify it; 0.33 is 33 x the target's 1e-2
    straight = next(g for g in report["groups"] if g["case"] == "peer,peer=straight")
    assert 0.3 < floors["straight_peer_floor"] < straight["p_collision"]["ci95"][1]
    # what would recover even a zero miss head-on: about 0.6 s to go, 1.9-2.0 x the limit's 10.096 m
    needed = floors["time_to_go_needed_s"]
    assert 1.9 < needed["roles_both_descend"] * 33.34 / 10.096 < 2.0
    assert 1.9 < needed["straight_peer_descender"] * 33.34 / 10.096 < 2.0


def test_bad_inputs_are_one_line_errors():
    with pytest.raises(ValueError, match=r"miss_m=2 is outside the allowed range \[0, 1.42\)"):
        late_recoveries(CFG, latency_s=LAT, miss_m=2.0)
    with pytest.raises(ValueError, match=r"latency_s=-1 is outside the allowed range \[0, 5\]"):
        late_recoveries(CFG, latency_s=-1.0)
    with pytest.raises(ValueError, match=r"reports=0 is outside the allowed range \[1, 100000\]"):
        course_rule_disagreement_floor(velocity_noise_std_m_s=0.1, speed_min_m_s=10.0, reports=0)
    with pytest.raises(ValueError, match=r"speed_max_m_s=5 is outside the allowed range \[10, 1000\]"):
        course_rule_disagreement_floor(velocity_noise_std_m_s=0.1, speed_min_m_s=10.0, speed_max_m_s=5.0)
