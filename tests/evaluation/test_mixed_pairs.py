"""Different UAVs in one encounter (issue 25, item 4; docs/vehicles.md, "Different UAVs in one
encounter (measured)").

Expected values are worked by hand: closing speeds by the law of cosines, ranges from the times
to go the model files record (docs/vehicles.md's R_req tables, typed in), the vertical split of
two step plans at the straight-line closest approach from the step profile's segments
(docs/vertical.md), and a twin flight against :func:`simulate`'s own flight of that preset.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from drake_ca.core.encounter import standard_encounter
from drake_ca.core.vehicles import preset
from drake_ca.evaluation.mixed_pairs import (
    PAIR_PRESETS,
    closing_speed_m_s,
    detection_ranges_m,
    fly_mixed,
    model_path,
    pair_model,
    pair_required_range_m,
    pairings,
)
from drake_ca.sim.simulation import simulate
from drake_ca.systems.world import MakeEncounterDiagram, UavSpec

# time to go (s) of each model's twin table at 90 and 180 deg (the files' required_range)
TIME_TO_GO_90 = {"paper": 0.427851, "crazyflie": 0.823536, "crazyflie_brushless": 0.837871,
                 "x500": 0.546021, "px4_sih_quadx": 0.648716, "racing": 0.27807}
TIME_TO_GO_180 = {"paper": 0.41004, "crazyflie": 0.659088}


def test_there_are_21_pairings_of_the_six_presets_twins_included():
    pairs = pairings()
    assert len(PAIR_PRESETS) == 6 and len(pairs) == 6 * 7 // 2
    assert sum(a == b for a, b in pairs) == 6
    assert model_path("paper").name == "agent_best.json" and model_path("x500").parent.name == "x500"


def test_each_model_file_is_its_presets_vehicle():
    for name in PAIR_PRESETS:
        m = pair_model(name)
        assert m.config.vehicle == preset(name).vehicle_config()
        assert m.speed_m_s == preset(name).cruise_speed_m_s


@pytest.mark.parametrize(("angle", "va", "vb", "by_hand"), [
    (180.0, 16.67, 0.5, 17.17),                       # head-on: the sum
    (90.0, 16.67, 0.5, math.sqrt(16.67**2 + 0.25)),   # square: Pythagoras
    (60.0, 5.0, 5.0, 5.0),                            # an equilateral triangle
])
def test_closing_speed(angle, va, vb, by_hand):
    assert closing_speed_m_s(angle, va, vb) == pytest.approx(by_hand, rel=1e-12)


def test_an_encounter_of_two_speeds_meets_at_the_origin():
    r, va, vb = 10.0, 16.67, 0.5
    enc = standard_encounter(90.0, r, speed_m_s=va, speed_b_m_s=vb)
    t_go = r / math.sqrt(va**2 + vb**2)
    np.testing.assert_allclose(enc.p_a, [-va * t_go, 0.0], atol=1e-12)
    np.testing.assert_allclose(enc.p_b, [0.0, -vb * t_go], atol=1e-12)
    np.testing.assert_allclose(enc.v_b, [0.0, vb], atol=1e-12)
    assert float(np.linalg.norm(enc.p_a - enc.p_b)) == pytest.approx(r, rel=1e-12)
    twin = standard_encounter(90.0, r, speed_m_s=va)
    same = standard_encounter(90.0, r, speed_m_s=va, speed_b_m_s=va)
    np.testing.assert_allclose(same.p_b, twin.p_b, atol=1e-12)


def test_the_pair_takes_the_longer_time_to_go_at_its_closing_speed():
    # paper + crazyflie head-on: the crazyflie needs longer (0.659 s against 0.410 s)
    assert pair_required_range_m(180.0, "paper", "crazyflie") == pytest.approx(0.659088 * 17.17, rel=1e-9)
    v_c = math.sqrt(16.67**2 + 0.25)
    assert pair_required_range_m(90.0, "crazyflie", "paper") == pytest.approx(0.823536 * v_c, rel=1e-9)
    # the class unknown: the least capable at 90 deg is the Crazyflie Brushless (0.838 s)
    slowest = max(TIME_TO_GO_90.values())
    assert slowest == TIME_TO_GO_90["crazyflie_brushless"]
    paper_twin = 2 * 16.67 * math.sin(math.radians(45.0))
    assert pair_required_range_m(90.0, "paper", "paper", known_class=False) == pytest.approx(
        slowest * paper_twin, rel=1e-9)
    # each UAV its own table: the paper detects on its own time to go
    own = detection_ranges_m(180.0, "paper", "crazyflie", "own")
    assert own["a"] == pytest.approx(0.41004 * 17.17, rel=1e-9)
    assert own["b"] == pytest.approx(0.659088 * 17.17, rel=1e-9)
    with pytest.raises(ValueError, match="rule='twin' is not allowed"):
        detection_ranges_m(90.0, "paper", "x500", "twin")


def test_a_uav_override_builds_its_own_plant_and_pipeline():
    small, large = pair_model("crazyflie"), pair_model("x500")
    _, h = MakeEncounterDiagram(policy=large.policy, vehicle=large.config.vehicle, encounter_config=large.config,
                                overrides=({}, {"encounter_config": small.config, "policy": small.policy}))
    assert h.uav["a"].plant.m() == 2.0 and h.uav["b"].plant.m() == 0.027
    assert h.configs["b"] is small.config and h.configs["a"] is large.config
    assert h.driver["b"].decision.config is small.config
    with pytest.raises(ValueError, match="vehicle differs from encounter_config.vehicle"):
        UavSpec("a", vehicle=large.config.vehicle, encounter_config=small.config).resolved(
            large.config.vehicle, large.config)


def _split_at_t3(record, t3_s: float) -> float:
    """A UAV's step-plan offset at t3 (docs/vertical.md, "The step profile"): push a from t2 for
    f tau, brake at a / kappa; f keeps the climber's (1 + kappa) f^2 tau^2 a_c / 2 in the band."""
    g, kappa = 9.81, 6.0
    tau = t3_s - record.time_s - 0.1
    a_c = record.magnitude * g
    a = a_c if record.role > 0 else min(record.magnitude, 0.9) * g
    f = min(1.0, math.sqrt(2 * 8.0 / ((1 + kappa) * a_c * tau**2)))
    brake = min(1 - f, kappa * f) * tau
    push = f * tau
    return record.role * (0.5 * a * push**2 + a * push * brake - 0.5 * a / kappa * brake**2)


def test_paper_against_a_crazyflie_head_on_splits_as_both_plans_say():
    # turned by 45 deg: the courses 45 and 225 deg are far from the course rule's 0/360 wrap
    m = fly_mixed("paper", "crazyflie", 180.0, world_heading_deg=45.0)
    assert m.range_m == pytest.approx(0.659088 * 17.17, rel=1e-9)
    assert m.collision_distance_m == pytest.approx(0.71 + 2 * 0.028 * math.sqrt(2), rel=1e-12)
    d = m.flight.decisions
    assert d["b"].role == 1 and d["a"].role == -1  # the larger course (225 deg) climbs
    # the Crazyflie's push: 95 % of its thrust (T/W 1.96625) less its weight
    assert d["b"].magnitude == pytest.approx(1.9662475931589083 * 0.95 - 1.0, abs=1e-6)
    t3 = 1.0 + 0.659088  # lead time + time to go: both at the crossing
    by_hand = _split_at_t3(d["b"], t3) - _split_at_t3(d["a"], t3)
    assert m.vertical_separation_m(t3) == pytest.approx(by_hand, abs=0.1)
    assert not m.collided and m.min_separation_m > m.collision_distance_m + 1.0


def test_a_twin_is_simulates_flight_bit_for_bit():
    m = pair_model("paper")
    mixed = fly_mixed("paper", "paper", 180.0)
    alone = simulate(angle_deg=180.0, range_m=mixed.range_m, policy=m.policy, encounter_config=m.config)
    assert mixed.min_separation_m == alone.min_separation_m
    assert mixed.collision_distance_m == alone.collision_distance_m == 1.42
    assert round(mixed.min_separation_m, 3) == 2.321  # the README's demo


@pytest.mark.slow
@pytest.mark.parametrize("name", PAIR_PRESETS)
def test_every_twin_reproduces_its_preset(name):
    m = pair_model(name)
    for angle in (30.0, 90.0, 180.0):
        mixed = fly_mixed(name, name, angle)
        alone = simulate(angle_deg=angle, range_m=mixed.range_m, policy=m.policy, encounter_config=m.config)
        assert mixed.min_separation_m == alone.min_separation_m
        assert mixed.flight.sim_time_s == alone.sim_time_s


@pytest.mark.slow
@pytest.mark.parametrize(("a", "b"), [p for p in pairings() if p[0] != p[1]])
def test_no_pairing_collides_at_its_required_range(a, b):
    for angle in (30.0, 90.0, 180.0):
        for x, y in ((a, b), (b, a)):
            m = fly_mixed(x, y, angle)
            assert not m.collided, (x, y, angle, m.min_separation_m, m.collision_distance_m)


def test_staggered_decisions_at_the_course_wrap_disagree_on_roles():
    # Each UAV on its own table: the Crazyflie Brushless decides first and descends; the PX4 SIH
    # decides 54 ms later, when the Brushless's course along +x reads 360 deg (its v_y is -3e-20
    # m/s, and 2 pi - 6e-20 rounds to 2 pi), so it takes itself for the lower course and descends too. Turned by 45 deg no
    # course is near the wrap and the roles complement each other.
    wrap = fly_mixed("crazyflie_brushless", "px4_sih_quadx", 180.0, rule="own")
    assert wrap.ranges_m["a"] > wrap.ranges_m["b"]
    assert wrap.flight.decisions["a"].role == wrap.flight.decisions["b"].role == -1
    assert wrap.collided
    turned = fly_mixed("crazyflie_brushless", "px4_sih_quadx", 180.0, rule="own", world_heading_deg=45.0)
    assert turned.flight.decisions["a"].role == -turned.flight.decisions["b"].role
    assert not turned.collided


@pytest.mark.slow
def test_the_monitor_holds_a_near_parallel_twin_apart_that_the_split_alone_does_not():
    """Draw 867 of ``benchmarks/mixed_pairs.py --draws`` (seed 20261224): the paper's twin 0.91 deg
    apart on a collision course, decided at the 1.62 m floor. The split alone passes at 1.401 m, inside
    d_col (1.42 m); with the protocol campaign's nominal monitor on both UAVs (0.3 m margin, held
    until 1 m clear) the pair passes clear of it."""
    from drake_ca.evaluation.campaign.traffic import HEDGE_MONITOR

    angle, heading = 0.9062092729676863, 345.0607018968796
    alone = fly_mixed("paper", "paper", angle, world_heading_deg=heading)
    watched = fly_mixed("paper", "paper", angle, world_heading_deg=heading, monitor=HEDGE_MONITOR)
    assert alone.collided and alone.min_separation_m < 1.42
    assert not watched.collided and watched.min_separation_m > 1.42 + 0.1


def test_each_any_peer_table_is_its_twin_table_plus_a_lone_uavs_surcharge():
    """The any-peer table (``split_any_peer_table``) never asks less than the twin table, and for the
    paper's vehicle head-on at least what a lone descender needs at an infinite closing speed: 0.9 g
    from the 0.1 s reaction to 1.52 m, plus the 50 ms latency and the 10 ms sensor period (a finite
    closing speed only adds the horizontal approach)."""
    for name in PAIR_PRESETS:
        m = pair_model(name)
        assert np.all(m.any_peer.time_to_go_s >= m.table.time_to_go_s), name
        assert np.all(m.any_peer.angles_deg == m.table.angles_deg), name
    paper = pair_model("paper").any_peer
    lone = 0.1 + math.sqrt(2.0 * 1.52 / (0.9 * 9.81)) + 0.05 + 0.01
    assert float(np.interp(180.0, paper.angles_deg, paper.time_to_go_s)) >= lone
    assert float(np.interp(180.0, paper.angles_deg, paper.time_to_go_s)) > 1.5 * TIME_TO_GO_180["paper"]
    assert detection_ranges_m(90.0, "paper", "x500", "pair_any_peer")["a"] >= pair_required_range_m(90.0, "paper", "x500")


@pytest.mark.parametrize(("a", "b", "angle"), [("paper", "paper", 180.0), ("x500", "paper", 90.0)])
def test_a_straight_peer_collides_at_the_twin_range_and_not_at_the_any_peer_range(a, b, angle):
    """UAV a alone, with the protocol campaign's nominal monitor, against a straight UAV b: at the
    pair's twin range the lower role's descent is too short (its monitor's escape comes after its
    grace); at the any-peer range it separates."""
    from drake_ca.evaluation.campaign.traffic import HEDGE_MONITOR

    kw = dict(world_heading_deg=45.0, monitor=HEDGE_MONITOR, peer="straight")
    twin = fly_mixed(a, b, angle, rule="pair", **kw)
    anyp = fly_mixed(a, b, angle, rule="pair_any_peer", **kw)
    assert "b" not in twin.flight.decisions and twin.flight.decisions["a"].role == -1
    assert twin.collided
    assert not anyp.collided and anyp.min_separation_m > anyp.collision_distance_m + 0.2


def test_an_unknown_peer_is_one_line():
    with pytest.raises(ValueError, match="peer='orca' is not allowed; use one of cooperative, straight"):
        fly_mixed("paper", "paper", 90.0, peer="orca")


def test_the_airframe_a_uav_plans_against_follows_the_rule():
    from drake_ca.evaluation.mixed_pairs import assumed_peer_diameter_m

    assert assumed_peer_diameter_m("pair", "crazyflie") == preset("crazyflie").diameter_m
    assert assumed_peer_diameter_m("pair_any_peer", "x500") == preset("x500").diameter_m
    assert assumed_peer_diameter_m("any", "crazyflie") == assumed_peer_diameter_m("any_any_peer", "racing") == 0.71
    assert assumed_peer_diameter_m("own", "paper") == 0.0
    with pytest.raises(ValueError, match="rule='twin' is not allowed"):
        assumed_peer_diameter_m("twin", "paper")
