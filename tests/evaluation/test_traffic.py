"""Traffic of n UAVs in Drake (evaluation/traffic, cli/traffic; docs/traffic.md)."""

from __future__ import annotations

import hashlib
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_ca.core.paths import MODELS_DIR
from drake_ca.core.sensing import ProtocolConfig
from drake_ca.core.traffic import Scenario, circle, random_traffic
from drake_ca.evaluation import traffic as traffic_module
from drake_ca.evaluation.generalisation import load_policy
from drake_ca.evaluation.required_range import load_required_range
from drake_ca.evaluation.traffic import fly_traffic, make_scenario, measure
from drake_ca.sim.flight import fly
from drake_ca.sim.simulation import simulate
from drake_ca.systems.world import MakeWorldDiagram, UavSpec

R_REQ = 13.6707  # the committed model's head-on R_req (its largest)


@pytest.fixture(scope="module")
def model():
    batch, _, _, config, _ = load_policy(None)
    return batch, config


def test_a_two_uav_circle_flies_as_the_head_on_encounter(model):
    batch, config = model
    v = config.speed_m_s
    res = fly_traffic(circle(2, 60.0, speed_m_s=v, collision_distance_m=1.42), policy=batch, config=config,
                      detection_range_m=R_REQ)
    # simulate() places the head-on pair at range r one lead time (1 s) after the start
    enc = simulate(angle_deg=180.0, range_m=2 * (60.0 - v), policy=batch, encounter_config=config,
                   detection_range_m=R_REQ)
    assert res.threats == {"u00": "u01", "u01": "u00"}
    assert res.decision_times_s["u00"] == pytest.approx(enc.decisions["a"].time_s, abs=1e-9)
    assert res.min_separation_m == pytest.approx(enc.min_separation_m, abs=1e-6)
    assert res.min_separation_m > 1.42 and res.collisions == []
    assert {res.roles["u00"], res.roles["u01"]} == {1, -1}
    assert res.conflict_pairs == (("u00", "u01"),) and res.pair_kind("u00", "u01") == "mutual"


def test_a_third_uav_after_the_decision_is_not_decided_against(model):
    # A and B head-on meet at 3 s; C crosses A's line 20 m on, at 4.2 s, and comes within range of
    # A at 3.62 s, after A and B decided (2.59 s). The world is turned by 30 deg (off the course
    # rule's 0/360 wrap). A keeps its one decision against B; C decides against A.
    batch, config = model
    v, h = config.speed_m_s, math.radians(30.0)
    rot = np.array([[math.cos(h), -math.sin(h)], [math.sin(h), math.cos(h)]])
    p = np.array([[-50.0, 0.0], [50.0, 0.0], [20.0, -70.0]]) @ rot.T
    w = np.array([[v, 0.0], [-v, 0.0], [0.0, v]]) @ rot.T
    res = fly_traffic(Scenario("late", p, w, 6.0, {}), policy=batch, config=config, detection_range_m=R_REQ)
    a, b, c = "u00", "u01", "u02"
    assert res.threats == {a: b, b: a, c: a}
    assert res.decision_times_s[a] == res.decision_times_s[b] < res.decision_times_s[c]
    assert res.decision_times_s[c] == pytest.approx((70.0 - R_REQ / math.sqrt(2)) / v, abs=1e-3)
    assert {k: len(r) for k, r in res.flight.decision_records.items()} == {a: 1, b: 1, c: 1}
    assert res.conflict_pairs == ((a, b), (a, c))
    assert res.pair_kind(a, c) == "one-sided" and res.pair_kind(b, c) == "unaddressed"


@pytest.mark.slow  # n-body ORCA at 1e-3: about 3 s
def test_orca_avoids_every_neighbour_of_a_three_circle(model):
    # n-body ORCA (a half-plane per neighbour) separates the 3-circle at a 40 m neighbour
    # distance; ORCA against only the next UAV on the circle does not
    _, config = model
    s = circle(3, 60.0, speed_m_s=config.speed_m_s, collision_distance_m=1.42)
    res = fly_traffic(s, driver="orca", config=config, detection_range_m=40.0)
    assert res.controller == "pd" and res.collisions == [] and len(res.maneuvered) == 3
    names = s.names
    diagram, handles = MakeWorldDiagram([UavSpec(k, "orca", (names[(i + 1) % 3],)) for i, k in enumerate(names)],
                                        vehicle=config.vehicle, encounter_config=config, controller="pd",
                                        world_frame=True)
    simulator = Simulator(diagram)
    headings = handles.SetWorld(simulator.get_mutable_context(), placements=s.placements(), detection_range_m=40.0)
    flight = fly(simulator, handles, headings_rad=headings, t_end_s=s.t_end_s, accuracy=1e-3,
                 detection_range_m=40.0)
    first_only = measure(s, flight, handles, simulator.get_context(), driver="orca")
    assert first_only.collisions and first_only.min_separation_m < res.min_separation_m


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "drake_ca.cli.main", "traffic", *args], capture_output=True,
                          text=True, timeout=600)


@pytest.mark.slow  # a process: about 1.5 s
def test_the_cli_flies_a_circle_and_prints_one_json_object():
    proc = _cli("--scenario", "circle", "--uavs", "3", "--json", "--no-progress")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    for key in ("collisions", "min_separation_m", "conflict_pairs", "maneuvers", "max_altitude_excursion_m",
                "extra_path_m", "realtime_factor", "threats", "roles"):
        assert key in out
    assert out["uavs"] == 3 and out["conflict_pairs"] == 3 and out["detection_range_m"] == R_REQ
    # two levels for three UAVs meeting at one point: two of them share one
    assert out["collision_count"] >= 1 and out["roles"]["climb"] + out["roles"]["descend"] == 3


@pytest.mark.slow  # a process: about 3 s
def test_the_cli_flies_the_hedge_with_the_threats_after_the_first_at_the_any_peer_range():
    # a head-on pair: the pair hedge, one climbing at 5 g and one at its hedge level, then resolving
    # (the exact circle of 3 or more is the levels' case: docs/traffic.md, "A second threat")
    proc = _cli("--scenario", "circle", "--uavs", "2", "--hedge", "--json", "--no-progress")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    any_peer = max(load_required_range(MODELS_DIR / "agent_best.json", peers="any").r_req_nominal_m)
    assert out["protocol"] == "hedge_traffic" and out["detection_range_m"] == any_peer
    assert out["collision_count"] == 0 and out["min_separation_m"] > 1.42


@pytest.mark.parametrize("args,message", [
    (("--scenario", "circle", "--uavs", "1"), "--uavs=1 is outside the allowed range [2, 64]"),
    (("--scenario", "circle", "--uavs", "12", "--radius", "2"), "closer than d_col = 1.42 m"),
    (("--scenario", "random", "--uavs", "4", "--density", "1000"), "shorter than one flight"),
    (("--scenario", "square", "--uavs", "4"), "--scenario='square' is not a scenario"),
    (("--scenario", "circle", "--uavs", "4", "--levels", "--driver", "orca"),
     "--levels is allowed with --driver model only, not --driver orca"),
    (("--scenario", "circle", "--uavs", "4", "--levels", "--range", "10", "--policy",
      str(MODELS_DIR / "lateral" / "agent_best.json")), "--levels needs a vertical model"),
    (("--scenario", "circle", "--uavs", "4", "--levels", "--hedge"), "--levels and --hedge are not allowed together"),
    (("--scenario", "circle", "--uavs", "4", "--hedge", "--driver", "orca"),
     "--hedge is allowed with --driver model only, not --driver orca"),
    (("--scenario", "circle", "--uavs", "4", "--hedge", "--policy", str(MODELS_DIR / "lateral" / "agent_best.json")),
     "--hedge needs a vertical model"),
])
def test_bad_input_is_one_line_and_exit_2(capsys, args, message):
    from drake_ca.cli.main import main

    assert main(["traffic", *args]) == 2  # in process: the same entry point as the console script
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and message in err


def test_make_scenario_dispatches_by_name(model):
    _, config = model
    assert make_scenario("streams", 5, config=config).parameters["stream_a"] == 3
    assert make_scenario("random", 3, config=config, seed=2).parameters["seed"] == 2
    assert make_scenario("circle", 4, config=config, radius_m=30.0).parameters["radius_m"] == 30.0


@pytest.mark.slow  # a recorded replay in a process: about 3 s
def test_the_replay_draws_every_uav(tmp_path):
    html = tmp_path / "traffic.html"
    proc = _cli("--scenario", "circle", "--uavs", "4", "--html", str(html), "--json", "--no-progress")
    assert proc.returncode == 0, proc.stderr
    assert html.stat().st_size > 1_000_000 and json.loads(proc.stdout)["html"] == str(html)


@pytest.mark.slow  # two processes and a 3-UAV flight: about 5 s
def test_the_picture_is_the_flight_it_reports(tmp_path):
    png = tmp_path / "circle.png"
    proc = _cli("--scenario", "circle", "--uavs", "3", "--levels", "--png", str(png), "--json", "--no-progress")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["png"] == str(png) and out["collision_count"] == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    bad = _cli("--scenario", "circle", "--uavs", "3", "--png", str(tmp_path), "--no-progress")
    assert bad.returncode == 2 and "--png=" in bad.stderr and "is a directory" in bad.stderr


@pytest.mark.slow
def test_the_hedge_separates_from_a_straight_peer_in_the_world_where_the_levels_do_not(model):
    # independent: the levels give a pair the committed split, and the UAV whose role is to descend
    # cannot separate alone at 0.9 g (docs/protocol.md: 24.3 m needed head-on, 13.67 m given); the
    # hedge climbs first and separates either way at the any-peer R_req
    from drake_ca.core.sensing import MonitorConfig, ProtocolConfig
    from drake_ca.evaluation.required_range import PROTOCOLS

    batch, config = model
    pair = circle(2, 60.0, speed_m_s=config.speed_m_s, collision_distance_m=1.42)
    lone_descents = 0
    for straight, own in (("u00", "u01"), ("u01", "u00")):
        levels = fly_traffic(pair, policy=batch, config=config, detection_range_m=R_REQ,
                             protocol=ProtocolConfig(levels=True), equipage={straight: "straight"})
        hedge = fly_traffic(pair, policy=batch, config=config, detection_range_m=17.8529,
                            protocol=PROTOCOLS["observed"], equipage={straight: "straight"},
                            monitor=MonitorConfig(margin_m=0.3, hold_clear_m=1.0, early_vz_m_s=0.5))
        assert hedge.protocol == "hedge" and hedge.min_separation_m > 1.52
        descends = levels.roles[own] == -1
        assert descends == (levels.min_separation_m < 1.42)  # the lone descender collides, the climber not
        lone_descents += descends
    assert lone_descents == 1  # the split gives one of the two head-on UAVs the descent


def _states_hash(res) -> str:
    f = res.flight
    return hashlib.sha256(b"".join([f.times_s.tobytes()] + [f.states[k].tobytes() for k in sorted(f.states)])).hexdigest()


def test_one_world_flies_every_flight_of_its_kind_as_a_fresh_one(model, monkeypatch):
    # The per-process world is built once and reset per flight: the second flight of two
    # flown on one world is the one a world that never flew flies, bit for bit (levels, whose
    # decisions keep state; and ORCA). Without the reset (planted) it is not.
    batch, config = model
    kw = dict(density_per_km2=700.0, flight_time_s=5.0, speed_m_s=config.speed_m_s, collision_distance_m=1.42)
    first, second = (random_traffic(5, seed=s, **kw) for s in (1, 7))
    for driver, extra in (("decision", dict(policy=batch, protocol=ProtocolConfig(levels=True))), ("orca", {})):
        def flown(s, driver=driver, extra=extra):
            return fly_traffic(s, driver=driver, config=config, detection_range_m=R_REQ, **extra)
        monkeypatch.setattr(traffic_module, "_WORLDS", {})
        flown(first)
        again = flown(second)
        assert len(traffic_module._WORLDS) == 1
        monkeypatch.setattr(traffic_module, "_WORLDS", {})
        fresh = flown(second)
        assert _states_hash(again) == _states_hash(fresh), driver
        assert again.summary() | {"wall_time_s": 0, "realtime_factor": 0} == fresh.summary() | {
            "wall_time_s": 0, "realtime_factor": 0}


def test_a_world_that_kept_the_last_flight_s_noses_would_be_caught(model, monkeypatch):
    # The check above can fail: a reused world whose UAVs kept the noses of the flight before
    # (the yaw reference not set per placement, planted) flies the second flight otherwise.
    batch, config = model
    kw = dict(density_per_km2=700.0, flight_time_s=5.0, speed_m_s=config.speed_m_s, collision_distance_m=1.42)
    first, second = (random_traffic(5, seed=s, **kw) for s in (1, 7))
    extra = dict(policy=batch, protocol=ProtocolConfig(levels=True))
    monkeypatch.setattr(traffic_module, "_WORLDS", {})
    fresh = fly_traffic(second, config=config, detection_range_m=R_REQ, **extra)
    monkeypatch.setattr(traffic_module, "_WORLDS", {})
    fly_traffic(first, config=config, detection_range_m=R_REQ, **extra)
    from drake_ca.systems.uav import UavHandles
    monkeypatch.setattr(UavHandles, "SetYawReference", lambda self, root_context, yaw_reference_rad: None)
    stale = fly_traffic(second, config=config, detection_range_m=R_REQ, **extra)
    assert _states_hash(stale) != _states_hash(fresh)
