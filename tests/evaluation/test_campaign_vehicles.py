"""The campaign factors ``vehicle_a`` / ``vehicle_b`` (issue 25, item 4): validated in one line,
drawn per encounter for ``"mixed"``, recorded in every row with the pair's d_col, and flown with
each preset on its own model.

Expected values are independent of the sampler: the pair's d_col is the mean of the two presets'
own d_col (each UAV keeps a sphere of one diameter, docs/vehicles.md), each UAV flies its
preset's cruise speed (``drake-ca vehicles``), and with six presets drawn uniformly 600 draws
name every preset as each UAV (the chance that one is missing is below 6 x (5/6)^600)."""

from __future__ import annotations

import math

import pytest
import tomllib

from drake_ca.cli.main import main
from drake_ca.core.paths import REPO_ROOT
from drake_ca.core.vehicles import PRESETS, preset
from drake_ca.evaluation.campaign.config import config_from_dict, model_encounter_config
from drake_ca.evaluation.campaign.sampler import closing_speed_m_s, encounter_spec
from drake_ca.evaluation.mixed_pairs import rule_range_at_m

CONFIG = REPO_ROOT / "training/campaign_vehicles/config.toml"


def _raw(**nominal) -> dict:
    raw = tomllib.loads(CONFIG.read_text())
    raw["nominal"].update(nominal)
    return raw


def _specs(raw: dict, n: int, case: int = 0) -> list:
    config = config_from_dict(raw, source=str(CONFIG))
    c = config.cases()[case]
    enc = model_encounter_config(config)
    return [encounter_spec(config, c, i, enc, None, None, policy="model") for i in range(n)]


@pytest.mark.slow  # 2-5 s: keeps the fast lane under 90 s
def test_mixed_draws_every_preset_as_either_uav_at_its_cruise_speed_and_the_pairs_d_col():
    specs = _specs(_raw(), 600)
    assert {s.vehicle_a for s in specs} == {s.vehicle_b for s in specs} == set(PRESETS)
    for s in specs:
        a, b = preset(s.vehicle_a), preset(s.vehicle_b)
        assert (s.speed_a_m_s, s.speed_b_m_s) == (a.cruise_speed_m_s, b.cruise_speed_m_s)
        d_col = 0.5 * (a.vehicle_config().collision_distance_m + b.vehicle_config().collision_distance_m)
        assert s.collision_distance_m == pytest.approx(d_col, rel=1e-15)
        # the class known (pair_any_peer): each UAV plans against the other's own airframe
        assert (s.peer_diameter_a_m, s.peer_diameter_b_m) == (b.diameter_m, a.diameter_m)
        if s.conflict:
            assert 0.0 <= s.miss_distance_m < s.collision_distance_m
        closing = closing_speed_m_s(s.angle_deg, s.speed_a_m_s, s.speed_b_m_s)
        assert s.detection_range_m == rule_range_at_m("pair_any_peer", s.angle_deg, s.vehicle_a, s.vehicle_b, closing)


def test_a_named_pairing_is_every_draws_and_the_draws_do_not_move_the_geometry():
    mixed = _specs(_raw(), 40)
    named = _specs(_raw(vehicle_a="x500", vehicle_b="crazyflie"), 40)
    assert {(s.vehicle_a, s.vehicle_b) for s in named} == {("x500", "crazyflie")}
    # the vehicles come from a child of their own: the angle, heading and mirror are the same draws
    assert [(s.angle_deg, s.world_heading_deg, s.world_mirror) for s in named] == \
        [(s.angle_deg, s.world_heading_deg, s.world_mirror) for s in mixed]


def test_a_uav_whose_peers_class_is_unknown_plans_against_the_largest_airframe():
    largest = max(preset(n).diameter_m for n in PRESETS)
    assert largest == preset("paper").diameter_m == 0.71
    for s in _specs(_raw(vehicle_range="any_any_peer"), 20):
        assert s.peer_diameter_a_m == s.peer_diameter_b_m == largest


def test_with_vehicle_sensor_each_uav_senses_with_its_own_presets_noise():
    """The Crazyflies' tables hold for 0.0112 / 0.0121 m and 0.003 m/s (0.1 m and 0.1 m/s scaled
    to their size), the others' for 0.1 m and 0.1 m/s (docs/vehicles.md)."""
    own = {"crazyflie": (0.0112, 0.003), "crazyflie_brushless": (0.0121, 0.003)}
    for s in _specs(_raw(vehicle_sensor=True, position_noise_std_m=0.5, latency_s=0.07), 60):
        assert s.vehicle_sensor
        for name, obs in ((s.vehicle_a, s.observation_a), (s.vehicle_b, s.observation_b)):
            sigma = own.get(name, (0.1, 0.1))
            assert (obs.sensor.position_noise_std_m, obs.sensor.velocity_noise_std_m_s) == pytest.approx(sigma)
            assert obs.sensor.latency_s == 0.07


def test_a_case_without_vehicles_records_none_and_the_models_d_col():
    raw = _raw(vehicle_a="", vehicle_b="", detection="fixed", speed_order_ratio=0.0)
    spec = _specs(raw, 1)[0]
    assert (spec.vehicle_a, spec.vehicle_b) == ("", "")
    assert spec.collision_distance_m == 1.42 and spec.peer_diameter_a_m == spec.peer_diameter_b_m == 0.0


BAD = [
    ({"vehicle_a": "phantom"}, "vehicle_a='phantom' is not allowed; use mixed or a preset: paper, crazyflie"),
    ({"vehicle_b": ""}, "name both vehicles or neither"),
    ({"peer": "orca"}, "peer='orca' is not allowed with vehicle_a/vehicle_b"),
    ({"detection": "multiple"}, "detection='multiple' is not allowed with vehicle_a/vehicle_b"),
    ({"vehicle_range": "own"}, "vehicle_range='own' is not allowed"),
    ({"hedge_push_g": 1.8}, "hedge_push_g=1.8 is not allowed with vehicle_a/vehicle_b"),
    ({"sensor_range_m": 80.0}, "sensor_range_m=80.0 is not allowed with vehicle_a/vehicle_b"),
    ({"vehicle_a": "", "vehicle_b": "", "vehicle_sensor": True, "speed_order_ratio": 0.0},
     "vehicle_sensor=True is not allowed without"),
    ({"vehicle_a": "", "vehicle_b": "", "speed_order_ratio": 2.5}, "speed_order_ratio=2.5 is not allowed without"),
    ({"speed_order_ratio": 0.5}, "speed_order_ratio=0.5 is outside the allowed range (1, 100]"),
]


@pytest.mark.parametrize(("nominal", "needle"), BAD)
def test_a_bad_vehicle_setting_is_one_line_exit_2_before_any_work(tmp_path, capsys, nominal, needle):
    lines = [line for line in CONFIG.read_text().splitlines()
             if line.split("=")[0].strip() not in nominal]  # the committed file with these settings replaced
    at = lines.index("[nominal]") + 1
    lines[at:at] = [f"{k} = {str(v).lower() if isinstance(v, bool) else repr(v)}".replace("'", '"')
                    for k, v in nominal.items()]
    cfg = tmp_path / "bad.toml"
    cfg.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    assert main(["campaign", "--config", str(cfg), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err.replace("'", "'"), err
    assert not out.exists()


def test_orca_is_not_a_policy_of_a_vehicle_case():
    raw = _raw()
    raw["sweep"][0]["policies"] = ["model", "orca"]
    with pytest.raises(ValueError, match=r"policies=\['model', 'orca'\] is not allowed with vehicle_a/vehicle_b"):
        config_from_dict(raw, source=str(CONFIG))


def test_a_small_vehicle_campaign_flies_each_preset_and_records_the_pair(tmp_path):
    from drake_ca.evaluation.campaign.runner import read_results, run_campaign

    config = config_from_dict(_raw(), source=str(CONFIG))
    run_campaign(config, tmp_path / "run", samples=2, in_process=True, progress=False)
    rows = read_results(tmp_path / "run").to_pylist()
    assert sorted((r["case"], r["policy"]) for r in rows) == sorted(
        [("cooperative", "model")] * 2 + [("cooperative", "none")] * 2 + [("straight", "model")] * 2)
    assert {r["vehicle_range"] for r in rows} == {"pair_any_peer"}
    for r in rows:
        a, b = preset(r["vehicle_a"]), preset(r["vehicle_b"])
        d_col = 0.5 * (a.vehicle_config().collision_distance_m + b.vehicle_config().collision_distance_m)
        assert r["collision_distance_m"] == pytest.approx(d_col, rel=1e-15)
        assert r["collided"] == (r["min_separation_m"] < r["collision_distance_m"])
        if r["policy"] == "none":
            assert r["min_separation_m"] == r["miss_distance_m"]
        else:
            assert r["decided_a"] and math.isfinite(r["sim_time_s"]) and not r["collided"]
            assert r["decided_b"] == (r["peer"] == "cooperative")
    from drake_ca.evaluation.campaign.report import write_report

    write_report(tmp_path / "run", report_dir=tmp_path / "report")
    text = (tmp_path / "report" / "report.md").read_text()
    assert "## Vehicles" in text and "ranges `pair_any_peer`" in text
    assert "Cases cooperative, straight detect at their pair's R_req" in text


@pytest.mark.slow
def test_a_small_uav_plans_against_a_large_peers_airframe():
    """Sample 190 of the committed straight-peer case: a Crazyflie Brushless (d_col 0.172 m against
    its twin) meets a straight paper UAV (0.71 m across) missing by 0.754 m, inside the pair's d_col
    of 0.796 m. Planning for a twin it reads no conflict and never decides, and they collide;
    planning against the peer's airframe (the class known) it decides and passes clear."""
    import dataclasses

    from drake_ca.evaluation.campaign.runner import campaign_settings
    from drake_ca.sim.campaign import fly_encounter

    config = config_from_dict(tomllib.loads(CONFIG.read_text()), source=str(CONFIG))
    case = next(c for c in config.cases() if c.name == "straight")
    spec = encounter_spec(config, case, 190, model_encounter_config(config), None, None, policy="model")
    assert (spec.vehicle_a, spec.vehicle_b) == ("crazyflie_brushless", "paper")
    assert spec.collision_distance_m == pytest.approx(0.796) and 0.75 < spec.miss_distance_m < 0.76
    assert spec.peer_diameter_a_m == 0.71
    settings = campaign_settings(config, "model", "flatness")
    twin = fly_encounter(dataclasses.replace(spec, peer_diameter_a_m=0.0), settings)
    assert not twin.a.decided and twin.collided
    planned = fly_encounter(spec, settings)
    assert planned.a.decided and planned.a.active and not planned.collided
    assert planned.min_separation_m > spec.collision_distance_m + 0.1


def test_the_readme_mixed_pairs_line_is_the_committed_reports():
    """The README's mixed-pair figures are the committed reports' collisions among conflicts, each
    printed interval scipy's exact Clopper-Pearson of them (an independent recomputation); the
    targets it says are met (straight <= 1e-2, cooperating <= 1e-3 with and without noise) and not
    met (broadcast-ID cooperating <= 1e-3) follow from the upper bounds."""
    import json

    from scipy.stats import binomtest

    readme = " ".join((REPO_ROOT / "README.md").read_text().split())
    highs = {}
    for folder, cases in (("campaign_vehicles", ("cooperative", "straight")),
                          ("campaign_vehicles_noisy", ("cooperative", "cooperative_broadcast_id", "straight"))):
        report = json.loads((REPO_ROOT / "training" / folder / "report.json").read_text())
        groups = {g["case"]: g for g in report["groups"] if g["policy"] == "model"}
        for case in cases:
            p = groups[case]["p_collision_conflicts"]
            ci = binomtest(p["k"], p["n"]).proportion_ci(confidence_level=0.95, method="exact")
            assert f"{p['k']} in {p['n']} [{ci.low:.4f}, {ci.high:.4f}]" in readme, (folder, case)
            highs[folder, case] = ci.high
    assert highs["campaign_vehicles", "cooperative"] <= 1e-3
    assert highs["campaign_vehicles", "straight"] <= 1e-2 and highs["campaign_vehicles_noisy", "straight"] <= 1e-2
    assert highs["campaign_vehicles_noisy", "cooperative"] <= 1e-3
    assert "with broadcast IDs (<= 1e-3 not met)" in readme
    assert highs["campaign_vehicles_noisy", "cooperative_broadcast_id"] > 1e-3


@pytest.mark.slow
@pytest.mark.parametrize("sample", [597, 613])
def test_broadcast_roles_are_not_confirmed_by_the_role_rule(sample):
    """The noisy campaign's broadcast-ID case with the role confirmation on: the identities order the
    roles, so the confirmation must not take them again from the course rule. When it did, 26 of the
    first 700 conflicts collided, each with one UAV's role turned against its identity's (sample
    597, X500 + PX4 SIH at 42.8 deg, both descending; 613, Crazyflie Brushless + racing)."""
    from drake_ca.evaluation.campaign.runner import campaign_settings
    from drake_ca.sim.campaign import fly_encounter

    path = REPO_ROOT / "training" / "campaign_vehicles_noisy" / "config.toml"
    config = config_from_dict(tomllib.loads(path.read_text()), source=str(path))
    assert config.nominal.monitor.confirm_role
    case = next(c for c in config.cases() if c.name == "cooperative_broadcast_id")
    spec = encounter_spec(config, case, sample, model_encounter_config(config), None, None, policy="model")
    out = fly_encounter(spec, campaign_settings(config, "model", "flatness"))
    assert out.a.role == -out.b.role != 0
    assert not out.collided and out.min_separation_m > spec.collision_distance_m
