"""The hedge in traffic with the threats after the first (``hedge_traffic``; docs/traffic.md,
"A second threat"): the random-traffic draws the pair hedge lost to a second threat separate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drake_ca.core.paths import REPO_ROOT
from drake_ca.core.traffic import Scenario, random_traffic
from drake_ca.evaluation.campaign.traffic import case_pipeline, detection_range_of
from drake_ca.evaluation.campaign.traffic_config import load_traffic_config
from drake_ca.evaluation.generalisation import load_policy
from drake_ca.evaluation.traffic import fly_traffic

CONFIG = REPO_ROOT / "training/campaign_traffic_hedge/config.toml"


def _fly(index: int, protocol: str, straight: bool):
    config = load_traffic_config(CONFIG)
    batch, _, _, enc, _ = load_policy(config.model_path)
    scenario = random_traffic(config.uavs, density_per_km2=300.0, flight_time_s=config.flight_time_s,
                              seed=config.scenario_seed(300.0, index), speed_m_s=enc.speed_m_s,
                              collision_distance_m=enc.collision_distance_m)
    pipeline, monitor = case_pipeline(protocol)
    return fly_traffic(scenario, policy=batch, config=enc, detection_range_m=detection_range_of(config, protocol),
                       protocol=pipeline, monitor=monitor, equipage={"u00": "straight"} if straight else {})


@pytest.mark.slow  # five 10-UAV flights of 10 s: about a minute
def test_the_second_threats_that_the_pair_hedge_lost_separate():
    # The committed hedge campaign's failures (training/campaign_traffic_hedge/report.md): 300:34
    # (u02-u05) and 300:39 (u00-u05) without the straight UAV, 300:55 (u00-u06) with it. In each, the
    # UAV that collides had decided earlier against another peer. The pair hedge collides in 34 here
    # (the test's power); with the threats after the first, no pair of the three flights comes
    # within d_col. 300:87 (u06-u08, 0.77 m) is the one the threats campaign lost before each monitor
    # kept the mode a newcomer was first seen in (docs/traffic.md).
    lost = _fly(34, "hedge", straight=False)
    assert lost.protocol == "hedge" and lost.pair_separation_m[("u02", "u05")] < lost.collision_distance_m
    for index, straight in ((34, False), (39, False), (55, True), (87, True)):
        res = _fly(index, "hedge_traffic", straight)
        assert res.protocol == "hedge_traffic"
        closest = min(res.pair_separation_m.values())
        assert closest > res.collision_distance_m, (index, closest)
        assert res.max_climb_m <= 20.01 and res.max_descent_m <= 8.01  # inside the band (to 1 cm of tracking)


@pytest.mark.slow  # seven 3-UAV flights of 6 s: about 30 s
def test_a_third_uav_after_the_decision_is_escaped_from_but_one_lone_descent_is_left():
    # docs/traffic.md "A third UAV after the decision": A and B head-on meet at 3 s, C crosses A's line
    # 20 m on at 4.2 s and comes within the hedge's 17.85 m of A at 3.45 s, after A and B decided
    # (2.47 s). With the pair hedge a straight C meets A at 0.17 m (the world turned by 30 deg). With
    # the threats after the first, A's monitor escapes from C, or C (cooperating) escapes from A, in
    # five of the six; the sixth is the failure left (docs/traffic.md): at 30 deg A, back level at its
    # cruise altitude, first sees C level too, takes the pair's role rule (C the upper by course) and
    # descends alone at 0.9 g from a straight C that never climbs
    batch, config = _model()
    pipeline, monitor = case_pipeline("hedge_traffic")
    for heading in (0.0, 30.0, 200.0):
        for equipage in ({}, {"u02": "straight"}):
            res = fly_traffic(_third(heading, config.speed_m_s), policy=batch, config=config,
                              detection_range_m=17.8529, protocol=pipeline, monitor=monitor, equipage=equipage)
            closest = min(res.pair_separation_m.values())
            if (heading, bool(equipage)) == (30.0, True):
                assert closest < 1.42, closest  # the lone descent
            else:
                assert closest > 1.42 + 1.0, (heading, equipage)  # 2.42 m and more
            assert res.max_climb_m <= 20.01 and res.max_descent_m <= 8.01
    pair, monitor = case_pipeline("hedge")
    lost = fly_traffic(_third(30.0, config.speed_m_s), policy=batch, config=config, detection_range_m=17.8529,
                       protocol=pair, monitor=monitor, equipage={"u02": "straight"})
    assert lost.pair_separation_m[("u00", "u02")] < 1.42


def _model():
    batch, _, _, enc, _ = load_policy(None)
    return batch, enc


def _third(heading_deg: float, v: float) -> Scenario:
    h = math.radians(heading_deg)
    rot = np.array([[math.cos(h), -math.sin(h)], [math.sin(h), math.cos(h)]])
    p = np.array([[-50.0, 0.0], [50.0, 0.0], [20.0, -70.0]]) @ rot.T
    w = np.array([[v, 0.0], [-v, 0.0], [0.0, v]]) @ rot.T
    return Scenario("late", p, w, 6.0, {})
