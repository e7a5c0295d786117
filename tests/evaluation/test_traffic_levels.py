"""The levels protocol flown in Drake (systems/level_decision via evaluation/traffic; docs/traffic.md)."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from drake_ca.core.config import EncounterConfig
from drake_ca.core.errors import InputError
from drake_ca.core.sensing import MonitorConfig, ObservationModel, ProtocolConfig
from drake_ca.core.traffic import Scenario, circle
from drake_ca.evaluation.generalisation import load_policy
from drake_ca.evaluation.traffic import fly_traffic
from drake_ca.systems.decision import DecisionSystem
from drake_ca.systems.trajectory import straight_plan

R_REQ = 13.6707  # the committed model's head-on R_req (its largest)
LEVELS = ProtocolConfig(levels=True)
DESIGN_M = {3: 12.5355, 4: 12.1121, 16: 9.9935}
"""The design's detection range (docs/traffic.md's design table, :mod:`drake_ca.evaluation.level_design`)."""


@pytest.fixture(scope="module")
def model():
    batch, _, _, config, _ = load_policy(None)
    return batch, config


def _fly(model, scenario, r, protocol=LEVELS):
    batch, config = model
    return fly_traffic(scenario, policy=batch, config=config, detection_range_m=r, protocol=protocol)


def _check_circle(res, n):
    # one level each (every pair meets at the centre at once: which UAV takes which level is the
    # order of conflicts equal to rounding); the bottom level descends and, with the climb six
    # times the descent's push, every other climbs (n = 3, 4)
    records = {k: r[0] for k, r in res.flight.decision_records.items()}
    assert sorted(int(records[k].inputs[0]) for k in records) == list(range(n))
    assert {int(r.inputs[1]) for r in records.values()} == {n}
    by_rank = sorted(records, key=lambda k: records[k].inputs[0])
    assert [res.roles[k] for k in by_rank] == [-1] + [1] * (n - 1)
    assert len(set(res.decision_times_s.values())) == 1  # the circle decides together
    assert res.collisions == [] and not res.diverged
    assert res.max_climb_m <= 20.0 + 0.01 and res.max_descent_m <= 8.0 + 0.01  # the band (1 cm of tracking)


@pytest.mark.slow  # two circles in Drake: about 2 s
@pytest.mark.parametrize("n", [3, 4])
def test_three_and_four_uav_circles_take_one_level_each_and_separate(model, n):
    _, config = model
    s = circle(n, 60.0, speed_m_s=config.speed_m_s, collision_distance_m=config.collision_distance_m)
    at_model = _fly(model, s, R_REQ)
    _check_circle(at_model, n)
    at_design = _fly(model, s, DESIGN_M[n])
    _check_circle(at_design, n)
    # at the design range the closed form keeps exactly 1.52 m; Drake flies it to a few mm
    assert at_design.min_separation_m == pytest.approx(1.52, abs=0.01)
    assert at_model.min_separation_m > at_design.min_separation_m
    # without the levels two of them share a role and meet (docs/traffic.md)
    assert _fly(model, s, R_REQ, protocol=None).collisions


def test_two_uavs_fly_bit_for_bit_as_without_the_levels(model):
    _, config = model
    s = circle(2, 60.0, speed_m_s=config.speed_m_s, collision_distance_m=config.collision_distance_m)
    a, b = _fly(model, s, R_REQ, protocol=None), _fly(model, s, R_REQ)
    assert np.array_equal(a.flight.times_s, b.flight.times_s)
    for k in s.names:
        assert np.array_equal(a.flight.states[k], b.flight.states[k])
        assert a.flight.decision_records[k] == b.flight.decision_records[k]
    assert b.protocol == "levels" and a.protocol == "decide-once" and sum(b.redecisions.values()) == 0


@pytest.mark.slow  # about 2 s
def test_a_circle_moved_by_a_millimetre_decides_again_as_its_triggers_arrive(model):
    # the triggers now come a few ms apart: the first pair decides as a pair, then each UAV takes
    # its level again while it has not moved, at the last trigger
    _, config = model
    base = circle(8, 60.0, speed_m_s=config.speed_m_s, collision_distance_m=config.collision_distance_m)
    p = base.positions + np.random.default_rng(0).normal(0.0, 1e-3, base.positions.shape)
    res = _fly(model, Scenario("circle", p, base.velocities, base.flight_time_s, {}), R_REQ)
    assert res.collisions == [] and sum(res.redecisions.values()) > 0
    last = {k: r[-1] for k, r in res.flight.decision_records.items()}
    assert {r.strategy for r in last.values()} == {"level"}
    assert sorted(int(r.inputs[0]) for r in last.values()) == list(range(8))
    assert len({r.time_s for r in last.values()}) == 1


def test_a_third_uav_after_a_pair_decision_is_escaped_from(model):
    # docs/traffic.md's late third UAV in the world at 0 deg, where decide-once collides (0.80 m):
    # A and B decide as a pair at 2.59 s (C is out of range); at 3.62 s C comes within range of
    # A, which holds 1.4 m below the cruise altitude: A (the lower) escapes down, C (the higher) up
    _, config = model
    v = config.speed_m_s
    p = np.array([[-50.0, 0.0], [50.0, 0.0], [20.0, -70.0]])
    w = np.array([[v, 0.0], [-v, 0.0], [0.0, v]])
    res = _fly(model, Scenario("late", p, w, 6.0, {}), R_REQ)
    recs = res.flight.decision_records
    a, b, c = "u00", "u01", "u02"
    assert [r.strategy for r in recs[a]] == ["vc", "escape"] and [r.strategy for r in recs[c]] == ["escape"]
    assert recs[a][1].role == -1 and recs[c][0].role == 1
    assert recs[a][1].time_s == recs[c][0].time_s == pytest.approx((70.0 - R_REQ / math.sqrt(2)) / v, abs=1e-3)
    assert [r.strategy for r in recs[b]] == ["vc"]
    assert res.collisions == [] and res.pair_separation_m[(a, c)] > 3.0


@pytest.mark.slow
def test_the_sixteen_uav_circle_separates_at_the_model_and_the_design_range(model):
    _, config = model
    s = circle(16, 60.0, speed_m_s=config.speed_m_s, collision_distance_m=config.collision_distance_m)
    for r in (R_REQ, DESIGN_M[16]):
        res = _fly(model, s, r)
        records = {k: x[0] for k, x in res.flight.decision_records.items()}
        assert sorted(int(records[k].inputs[0]) for k in records) == list(range(16))
        assert res.collisions == [] and res.min_separation_m >= 1.51
        assert res.max_climb_m <= 20.01 and res.max_descent_m <= 8.01


@pytest.mark.slow
@pytest.mark.parametrize("n", [6, 8, 12])
def test_the_readme_circles_separate_with_the_levels(model, n):
    """README, "Traffic": 0 colliding pairs at 13.67 m, every UAV inside the 20 m / 8 m band, and
    every pair apart by more than d_col (1.42 m) at its closest."""
    _, config = model
    s = circle(n, 60.0, speed_m_s=config.speed_m_s, collision_distance_m=config.collision_distance_m)
    res = _fly(model, s, R_REQ)
    assert res.collisions == [] and res.min_separation_m > config.collision_distance_m
    assert res.max_climb_m <= 20.01 and res.max_descent_m <= 8.01


def test_bad_protocol_settings_are_one_line():
    with pytest.raises(InputError, match="levels=True is flown without the monitor"):
        ObservationModel(monitor=MonitorConfig(), protocol=LEVELS)
    with pytest.raises(InputError, match="levels=1 is not allowed; use true or false"):
        ProtocolConfig(levels=1)
    with pytest.raises(InputError, match="levels=True with hedge_push_g=2.5"):
        ProtocolConfig(levels=True, hedge_push_g=2.5)
    with pytest.raises(ValueError, match=r"level_climb_band_m=0 is outside the allowed range \(0, 1000\]"):
        ProtocolConfig(levels=True, level_climb_band_m=0.0)
    lateral = EncounterConfig()
    system = DecisionSystem(nominal_plan=straight_plan(np.zeros(2), np.array([lateral.speed_m_s, 0.0])),
                            detection_range_m=10.0, policy=lambda x: x, config=lateral, trigger="periodic")
    with pytest.raises(ValueError, match="levels=True needs the vertical family"):
        system.SetEncounter(system.CreateDefaultContext(), nominal_plan=straight_plan(np.zeros(2), np.ones(2)),
                            detection_range_m=10.0, protocol=LEVELS)


@pytest.mark.slow  # a process: about 2 s
def test_the_cli_flies_the_levels():
    proc = subprocess.run([sys.executable, "-m", "drake_ca.cli.main", "traffic", "--scenario", "circle", "--uavs", "4",
                           "--levels", "--json", "--no-progress"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["protocol"] == "levels" and out["collision_count"] == 0 and out["uavs"] == 4
    assert out["roles"] == {"climb": 3, "descend": 1, "level": 0} and out["max_climb_m"] <= 20.01


NOMINAL = "training/campaign_traffic_nominal/config.toml"  # seed 20261224, campaign_traffic_escape's too
PLANS = "training/campaign_traffic_plans/config.toml"  # seed 20261226


def _random_flight(model, index, config_path: str = NOMINAL):
    """Flight ``index`` at 300 per km^2 of training/campaign_traffic_nominal's draws (and
    campaign_traffic_escape's: the same seed; or of ``config_path``'s), with the levels at the
    model's R_req."""
    from drake_ca.core.paths import REPO_ROOT
    from drake_ca.core.traffic import random_traffic
    from drake_ca.evaluation.campaign.traffic import detection_range_of
    from drake_ca.evaluation.campaign.traffic_config import load_traffic_config

    config = load_traffic_config(REPO_ROOT / config_path)
    batch, enc = model
    scenario = random_traffic(config.uavs, density_per_km2=300.0, flight_time_s=config.flight_time_s,
                              seed=config.scenario_seed(300.0, index), speed_m_s=enc.speed_m_s,
                              collision_distance_m=enc.collision_distance_m)
    return fly_traffic(scenario, policy=batch, config=enc, detection_range_m=detection_range_of(config),
                       protocol=LEVELS)


@pytest.mark.slow  # nine 10-UAV flights of 10 s: about 15 s
def test_an_escape_among_several_threats_keeps_clear_of_all_of_them(model):
    # The levels' failures in the random-traffic campaigns (seed 20261224:300:<flight>;
    # docs/traffic.md, "Several threats"), each a UAV escaping from one member of its cluster
    # into another. Each is clear now, and each fails again when the piece of the escape that
    # closes it is taken out (the test's power):
    # - 828, 1263: an escape that stops between two threats (bounded; both collide without it;
    #   820, its third flight, collides again with a returning peer's cruise altitude in the
    #   envelope, docs/traffic.md "Whom to escape from, and a return in the envelope");
    # - 744: two UAVs climbing together, one escaping below the other's predicted escape (the
    #   levels' own plans clear it now without the escape as planned too, and the hold between
    #   two threats 656, its next flight; 1543, u03-u06, is the flight that still needs it);
    # - 1168: a UAV 0.14 s into a descent, which an escape's tie at equal altitudes must not turn
    #   up (`leaving`; clear without it since the hold between two threats: 20261226:300:2337,
    #   u04-u05, is the flight that still needs it);
    # - 1399: two pairs' descenders meeting at the same level, which the re-decision's check
    #   sees by a newcomer levelling off;
    # - 218: a UAV braking back to cruise meets one deciding as a pair; it is not `leaving`, and
    #   the two break their tie by the levels' order (a tie broken by the climb rate collided
    #   there before the levels' own plans, test_traffic_plans.py; with them it is clear either
    #   way, and no flight known needs the order over the climb rate).
    from drake_ca.systems import level_escape

    d_col = model[1].collision_distance_m
    for index in (744, 828, 1168, 1263, 1399, 218, 1543):
        res = _random_flight(model, index)
        assert min(res.pair_separation_m.values()) > d_col, index
        assert res.max_climb_m <= 20.01 and res.max_descent_m <= 8.01
    assert min(_random_flight(model, 2337, PLANS).pair_separation_m.values()) > d_col
    straight = level_escape.line_3d
    broken = {
        "bounded": (lambda mp: mp.setattr(level_escape, "BOUNDED_FRACTIONS", ()), (1263, NOMINAL), ("u05", "u07")),
        "escape_of": (lambda mp: mp.setattr(level_escape.LevelEscape, "escape_of", lambda self, view, i, t, band, sense=None:
                                            straight(t, t + 1.0, view.positions[i], view.velocities[i])),
                      (1543, NOMINAL), ("u03", "u06")),
        "leaving": (lambda mp: mp.setattr(level_escape, "leaving", lambda z, vz, altitude_m, tol=None: False), (2337, PLANS),
                    ("u04", "u05")),
    }
    for name, (patch, (index, path), pair) in broken.items():
        with pytest.MonkeyPatch.context() as mp:
            patch(mp)
            assert _random_flight(model, index, path).pair_separation_m[pair] < d_col, name
