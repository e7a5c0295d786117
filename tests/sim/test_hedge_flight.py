"""The hedge protocol flown in Drake (issue 24; docs/protocol.md): safe against a straight peer
whatever role the own UAV takes, and against a cooperating twin under both coordination sources.

The ranges are the closed-form design's (evaluation/hedge_design.py, R_req's convention): 16.8 m
head-on, 12.3 m at 90 deg. The split (today's lower role descends at 0.9 g) collides there with a
straight peer whenever the own UAV is the lower: the comparison that makes these tests able to fail.
"""

from __future__ import annotations

import math

import pytest
from pydrake.systems.analysis import Simulator

from drake_ca.core.encounter import standard_encounter
from drake_ca.core.sensing import MonitorConfig, ObservationModel, ProtocolConfig, SensorConfig
from drake_ca.evaluation.generalisation import load_policy
from drake_ca.sim.flight import Sensing, fly
from drake_ca.systems.world import MakeEncounterDiagram

V = 16.67
D_COL = 1.42
HEDGE = 2.5


@pytest.fixture(scope="module")
def model():
    batch, _, _, config, _ = load_policy(None)
    return batch, config


def _fly(model, angle, r, drivers, protocols, heading_rad):
    batch, config = model
    diagram, h = MakeEncounterDiagram(drivers=drivers, policy=batch, encounter_config=config,
                                      decision_trigger="external", monitors=True)
    simulator = Simulator(diagram)
    enc = standard_encounter(angle, r, speed_m_s=V).turned(heading_rad).at(-1.0)
    t_cpa = 1.0 + r / (2 * V * math.sin(math.radians(angle) / 2))
    obs = {k: ObservationModel(
        sensor=SensorConfig(position_noise_std_m=0.1, velocity_noise_std_m_s=0.1, latency_s=0.05, seed=seed),
        estimator="predict", monitor=MonitorConfig(hold_clear_m=1.0, early_vz_m_s=0.5), protocol=p)
        for k, seed, p in zip("ab", (1, 2), protocols, strict=True)}
    headings = h.SetEncounter(simulator.get_mutable_context(), encounter=enc, detection_range_m=r, observations=obs)
    return fly(simulator, h, headings_rad=headings, t_end_s=t_cpa + 3.0,
               sensing=Sensing(start_s=0.9, stop_s=t_cpa + 1.0))


# the two world headings put UAV A in the lower role (0.3 rad) and in the upper one (3.5 rad)
CASES = [(180.0, 16.8, 0.3), (180.0, 16.8, 3.5), (90.0, 12.3, 0.3), (90.0, 12.3, 3.5)]


@pytest.mark.parametrize(("angle", "r", "heading"), CASES)
def test_a_straight_peer_is_avoided_in_either_role_with_the_hedge(model, angle, r, heading):
    hedge = _fly(model, angle, r, ("decision", "straight"), (ProtocolConfig(hedge_push_g=HEDGE), ProtocolConfig()),
                 heading)
    assert not hedge.collided, hedge.min_separation_m
    first = hedge.decision_records["a"][0]
    if first.role == -1:  # the lower: its monitor saw a level peer and climbed at the upper's push
        resolved = [x for x in hedge.decision_records["a"] if x.strategy == "resolve"]
        assert resolved and resolved[0].role == 1 and resolved[0].magnitude == pytest.approx(5.0)
        split = _fly(model, angle, r, ("decision", "straight"), (ProtocolConfig(), ProtocolConfig()), heading)
        assert split.decision_records["a"][0].role == -1 and split.collided


@pytest.mark.parametrize("coordination", ["observed", "broadcast_id"])
@pytest.mark.parametrize(("angle", "r", "heading"), CASES[::2])
def test_a_cooperating_twin_separates_and_the_lower_descends(model, angle, r, heading, coordination):
    protocols = tuple(ProtocolConfig(hedge_push_g=HEDGE, coordination=coordination, identity=i, id_phase_s=phase)
                      for i, phase in ((5, 0.0), (9, 0.5)))
    f = _fly(model, angle, r, ("decision", "decision"), protocols, heading)
    assert not f.collided, f.min_separation_m
    roles = {k: v[0].role for k, v in f.decision_records.items()}
    assert sorted(roles.values()) == [-1, 1]
    lower = next(k for k, v in roles.items() if v == -1)
    upper = next(k for k, v in roles.items() if v == 1)
    if coordination == "broadcast_id":  # the larger identity (b, 9) is the upper
        assert upper == "b"
    resolved = [x for x in f.decision_records[lower] if x.strategy == "resolve"]
    assert resolved and resolved[0].role == -1  # it saw the upper climb, and descends
    assert resolved[0].time_s - f.decision_records[lower][0].time_s < 0.25
    assert f.monitor_actions[upper] == 0  # the upper keeps its climb: the hedge is not incoherence


THREE = ProtocolConfig(hedge_push_g=1.8, middle_push_g=3.4, climb_band_m=20.0)
"""The observed source's protocol (drake_ca.evaluation.required_range.PROTOCOLS)."""


@pytest.mark.parametrize("bias", [(0.0, 0.0), (0.0, -0.3)])
def test_three_levels_keep_the_roles_apart_at_the_course_wrap(model, bias):
    # A's course is 0.5 deg, at the course rule's wrap: A takes the middle level whatever B reads,
    # and B (course 180.5 deg) the top, or with B's velocity bias of 0.3 m/s (A's course read as
    # 359.5 deg, the split's both-descend case) the bottom: never A's level.
    batch, config = model
    r = 17.85  # the observed table's R_req head-on (1.77 x the limit)
    diagram, h = MakeEncounterDiagram(policy=batch, encounter_config=config, decision_trigger="external",
                                      monitors=True)
    simulator = Simulator(diagram)
    enc = standard_encounter(180.0, r, speed_m_s=V).turned(math.radians(0.5)).at(-1.0)
    obs = {k: ObservationModel(
        sensor=SensorConfig(position_noise_std_m=0.1, velocity_noise_std_m_s=0.1, latency_s=0.05, seed=seed,
                            velocity_bias_m_s=b), estimator="predict",
        monitor=MonitorConfig(hold_clear_m=1.0, early_vz_m_s=0.5), protocol=THREE)
        for k, seed, b in (("a", 1, (0.0, 0.0)), ("b", 2, bias))}
    headings = h.SetEncounter(simulator.get_mutable_context(), encounter=enc, detection_range_m=r, observations=obs)
    t_cpa = 1.0 + r / (2 * V)
    f = fly(simulator, h, headings_rad=headings, t_end_s=t_cpa + 3.0, sensing=Sensing(start_s=0.9, stop_s=t_cpa + 1.0))
    roles = {k: v[0].role for k, v in f.decision_records.items()}
    assert roles["a"] == 2 and roles["b"] in (1, -1)  # the middle level is A's alone
    assert not f.collided, f.min_separation_m
    assert f.max_altitude_excursion_m["a"] <= 20.0 + 0.1 and min(f.states["a"][:, 2]) >= 10.0 - 8.0 - 0.1
