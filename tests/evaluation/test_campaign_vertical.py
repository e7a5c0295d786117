"""The vertical family at R_req in the campaign (issue 17, items 5-6): the model file's family,
``detection = "r_req"``, the world heading, the monitor factors and their columns."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from drake_ca.cli.main import main
from drake_ca.core.config import EncounterConfig
from drake_ca.core.network_io import load_network, save_network
from drake_ca.core.paths import MODELS_DIR, REPO_ROOT
from drake_ca.core.required_range import SensorModel
from drake_ca.evaluation.campaign.config import (
    FACTOR_NAMES,
    config_from_dict,
    load_campaign_config,
    model_encounter_config,
    required_range_of,
)
from drake_ca.evaluation.campaign.sampler import case_key, draw_geometry, encounter_spec
from drake_ca.sim.campaign_rows import RESULT_COLUMNS, RUN_DEPENDENT, CampaignSettings
from tests.legacy_vc import legacy_vc

TABLE = {"angles_deg": [5.0, 60.0, 120.0, 180.0], "time_to_go_s": [2.0, 1.1, 0.9, 0.8],
         "r_req_nominal_m": [1.0, 2.0, 3.0, 4.0], "excluded": [0, 0, 1, 0],
         "sensor": dataclasses.asdict(SensorModel(latency_s=0.05, sensor_period_s=0.01)), "floor_m": 0.0}
"""A made-up R_req table (the plumbing is tested, not the table's values; no floor)."""
NEW_COLUMNS = ["world_heading_deg", "monitor", "monitor_margin_m", "monitor_actions_a", "monitor_actions_b",
               "altitude_band_m", "max_altitude_excursion_m", "monitor_hold_clear_m", "monitor_early_vz_m_s",
               "monitor_confirm_role", "world_mirror",
               # the protocol's factors (issue 24), at their defaults in these rows
               "coordination", "hedge_push_g", "sensor_range_m", "middle_push_g", "climb_band_m", "peer_controller",
               # the vehicles (issue 25): none named in these rows, the campaign model's d_col
               "vehicle_a", "vehicle_b", "collision_distance_m", "peer_diameter_a_m", "peer_diameter_b_m",
               "vehicle_range", "vehicle_sensor", "speed_order_ratio",
               # the alert confirmation (issue 24), one report: the decision as before
               "alert_reports"]


def _lateral_model():
    """The committed lateral (sc/dc) network: moved to models/lateral/ when the vertical model
    became the default."""
    for path in (MODELS_DIR / "lateral" / "agent_best.json", MODELS_DIR / "agent_best.json"):
        if path.is_file() and "maneuver" not in json.loads(path.read_text()):
            return path
    raise AssertionError("no committed lateral model")


def _vc_model(path, *, band_m: float = 8.0, table: dict | None = TABLE):
    genome, _ = load_network(_lateral_model())
    save_network(path, genome, encounter=legacy_vc(vertical_profile="step", altitude_band_m=band_m))
    if table is not None:
        doc = json.loads(path.read_text())
        doc["required_range"] = table
        path.write_text(json.dumps(doc))
    return path


@pytest.fixture(scope="module")
def vc_model(tmp_path_factory):
    """The committed genome saved as a vc step model (8 m band) with an R_req table."""
    return _vc_model(tmp_path_factory.mktemp("vc") / "vc.json")


def _config(model, nominal=None, campaign=None, **sweep):
    return config_from_dict({"campaign": {"model": str(model), "seed": 7, **(campaign or {})},
                             "nominal": {"detection": "r_req", **(nominal or {})},
                             "sweep": [{"name": "s", "samples": 4, **sweep}]})


def test_the_campaign_flies_the_model_files_family(vc_model):
    config = _config(vc_model)
    enc = model_encounter_config(config)
    assert enc.maneuver_family == "vc" and enc.altitude_band_m == 8.0 and enc.vertical_profile == "step"
    assert enc.position_bound_m == EncounterConfig().position_bound_m  # the file's scaling is load_policy's
    lateral = config_from_dict({"campaign": {"model": str(_lateral_model())}, "sweep": [{"name": "s", "samples": 1}]})
    assert model_encounter_config(lateral) == EncounterConfig()  # sc/dc: the same config as before


def test_r_req_range_is_time_to_go_times_the_sampled_closing_speed(vc_model):
    config = _config(vc_model, {"speed_mismatch": True}, vary={"latency_s": [0.05, 0.2]})
    table = required_range_of(config)
    enc = model_encounter_config(config)
    for case in config.cases():
        for i in range(40):
            spec = encounter_spec(config, case, i, enc, None, None, policy="model", required_range=table)
            va, vb, th = spec.speed_a_m_s, spec.speed_b_m_s, math.radians(spec.angle_deg)
            closing = math.sqrt(va * va + vb * vb - 2.0 * va * vb * math.cos(th))  # law of cosines
            # the table's time to go, linear between its angles (5 deg and below: the first entry)
            a, t = TABLE["angles_deg"], TABLE["time_to_go_s"]
            j = max(0, min(len(a) - 2, int(np.searchsorted(a, spec.angle_deg)) - 1))
            t_go = t[0] if spec.angle_deg <= a[0] else t[j] + (t[j + 1] - t[j]) * (spec.angle_deg - a[j]) / (a[j + 1] - a[j])
            assert spec.detection_range_m == pytest.approx(t_go * closing, rel=1e-12)
            assert spec.detection == "r_req" and math.isnan(spec.range_multiple) and math.isnan(spec.r_star_m)
            assert spec.observation_a.sensor.latency_s == case.factors.sensor.latency_s


def test_r_req_latency_override_adds_latency_times_closing_speed(vc_model):
    config = _config(vc_model, vary={"r_req_latency_s": [0.0, 0.2]})
    table = required_range_of(config)
    enc = model_encounter_config(config)
    zero, late = config.cases()
    for i in range(10):
        s0 = encounter_spec(config, zero, i, enc, None, None, policy="model", required_range=table)
        s2 = encounter_spec(config, late, i, enc, None, None, policy="model", required_range=table)
        base = encounter_spec(_config(vc_model), _config(vc_model).cases()[0], i, enc, None, None,
                              policy="model", required_range=table)
        for s in (s0, s2, base):
            closing = 2.0 * enc.speed_m_s * math.sin(math.radians(s.angle_deg) / 2.0)  # equal speeds
            t_go = float(np.interp(s.angle_deg, TABLE["angles_deg"], TABLE["time_to_go_s"]))
            want = {id(s0): t_go - 0.05, id(s2): t_go - 0.05 + 0.2, id(base): t_go}[id(s)]
            assert s.detection_range_m == pytest.approx(want * closing, rel=1e-12)


@pytest.mark.slow  # about 1.6 s
def test_world_heading_is_a_fourth_child_and_leaves_every_other_draw(vc_model):
    plain = _config(vc_model)
    turned = _config(vc_model, {"world_heading": True})
    enc = EncounterConfig()
    headings = []
    for i in range(400):
        a = draw_geometry(plain, plain.cases()[0], i, enc)
        b = draw_geometry(turned, turned.cases()[0], i, enc)
        assert a["world_heading_deg"] == 0.0
        headings.append(b.pop("world_heading_deg"))
        a.pop("world_heading_deg")
        assert a == b  # the same geometry, biases and observation seeds
        ss = np.random.SeedSequence(7, spawn_key=(case_key("s"), i))
        assert headings[-1] == 360.0 * np.random.default_rng(ss.spawn(4)[3]).random()
    h = np.array(headings)
    assert h.min() >= 0.0 and h.max() < 360.0
    assert np.histogram(h, bins=4, range=(0, 360))[0].min() > 70  # about uniform (100 each)


def test_a_version_1_file_keeps_the_digest_rule_of_version_1():
    """Version 1 (no schema_version) left the factors added after the first campaigns out of
    the digest at their defaults, and max_time_to_closest_s while unset."""
    raw = {"sweep": [{"name": "s", "samples": 2}]}
    plain = config_from_dict(raw)
    assert plain.schema_version == 1
    explicit = config_from_dict({**raw, "nominal": {"world_heading": False, "monitor": False,
                                                     "monitor_margin_m": 0.3, "monitor_hold_clear_m": 0.0,
                                                     "monitor_early_vz_m_s": 0.0, "monitor_confirm_role": False}})
    assert explicit.digest() == plain.digest()
    assert "world_heading" not in plain.to_dict()["nominal"] and "schema_version" not in plain.to_dict()
    assert config_from_dict({**raw, "campaign": {"max_time_to_closest_s": None}}).digest() == plain.digest()
    monitored = config_from_dict({**raw, "nominal": {"monitor": True}}).digest()
    for nominal in ({"world_heading": True}, {"r_req_latency_s": 0.1}, {"monitor": True}):
        assert config_from_dict({**raw, "nominal": nominal}).digest() != plain.digest()
    for nominal in ({"monitor": True, "monitor_margin_m": 0.5}, {"monitor": True, "monitor_hold_clear_m": 1.0},
                    {"monitor": True, "monitor_early_vz_m_s": 0.5}):
        assert config_from_dict({**raw, "nominal": nominal}).digest() not in (plain.digest(), monitored)
    assert config_from_dict({**raw, "campaign": {"max_time_to_closest_s": 600.0}}).digest() != plain.digest()
    with pytest.raises(ValueError, match=r"unknown key nominal\.monitor_period_s"):  # a version-2 factor
        config_from_dict({**raw, "nominal": {"monitor": True, "monitor_period_s": 0.05}})


def test_version_2_digests_every_setting():
    raw = {"campaign": {"schema_version": 2}, "sweep": [{"name": "s", "samples": 2}]}
    plain = config_from_dict(raw)
    doc = plain.to_dict()
    assert plain.schema_version == 2 and doc["schema_version"] == 2
    assert doc["max_time_to_closest_s"] is None and set(doc["nominal"]) == set(FACTOR_NAMES)
    # a setting written at its default is the same settings as one left out
    explicit = config_from_dict({**raw, "nominal": {"world_heading": False, "monitor_margin_m": 0.3}})
    assert explicit.digest() == plain.digest()
    # the version is part of the settings: the same settings read as version 1 digest otherwise
    assert config_from_dict({"sweep": raw["sweep"]}).digest() != plain.digest()
    for nominal in ({"world_heading": True}, {"monitor": True}, {"monitor": True, "monitor_period_s": 0.05},
                    {"monitor": True, "monitor_until_clear_m": 1.0}):
        assert config_from_dict({**raw, "nominal": nominal}).digest() != plain.digest()
    with pytest.raises(ValueError, match=r"^campaign config: campaign\.schema_version=3 is not supported"):
        config_from_dict({**raw, "campaign": {"schema_version": 3}})


BAD = [
    ('detection = "r_req"', "detection"),  # the model file has no required_range section
    ('detection = "rreq"', "nominal.detection"),
    ("world_heading = 1", "nominal.world_heading"),
    ("world_mirror = 1", "nominal.world_mirror=1 is not allowed; use true or false"),
    ('monitor = "yes"', "nominal.monitor"),
    ("monitor_margin_m = -0.1", "nominal.monitor_margin_m"),
    ("r_req_latency_s = 9.0", "nominal.r_req_latency_s"),
    ("monitor = true\nmonitor_hold_clear_m = -1", "nominal.monitor_hold_clear_m=-1 is outside the allowed range [0, 100]"),
    ("monitor = true\nmonitor_early_vz_m_s = 20", "nominal.monitor_early_vz_m_s=20 is outside the allowed range [0, 10]"),
    ("monitor_margin_m = 0.5", "nominal.monitor_margin_m=0.5 is not allowed; the monitor's options need monitor"),
    ("position_noise_std_m = true", "nominal.position_noise_std_m=True is not a number"),
    ('latency_s = "0.05"', "nominal.latency_s='0.05' is not a number"),
    ("monitor_hold_clear_m = 1.0", "nominal.monitor_hold_clear_m=1.0 is not allowed; the monitor's options need monitor"),
    ("monitor_confirm_role = true", "nominal.monitor_confirm_role=True is not allowed; the monitor's options need monitor"),
    ('monitor = true\nmonitor_confirm_role = "yes"', "nominal.monitor_confirm_role='yes' is not allowed; use true or false"),
]
BAD_V2 = [  # factors of schema version 2
    ("alert_reports = 0", "nominal.alert_reports=0 is outside the allowed range [1, 20]"),
    ("alert_reports = 2.5", "nominal.alert_reports=2.5 is not allowed; use an integer in [1, 20]"),
    ("position_noise_std_m = 0\nvelocity_noise_std_m_s = 0\nlatency_s = 0\nalert_reports = 3",
     "nominal.alert_reports=3 is not allowed with a perfect sensor and no monitor"),
]


@pytest.mark.parametrize(("line", "name"), BAD + BAD_V2)
def test_bad_factor_values_are_one_line_errors_exit_2(tmp_path, capsys, line, name):
    bare = _vc_model(tmp_path / "bare.json", table=None)
    cfg = tmp_path / "bad.toml"
    version = "schema_version = 2\n" if (line, name) in BAD_V2 else ""
    cfg.write_text(f'[campaign]\n{version}model = "{bare}"\n[nominal]\n{line}\n\n[[sweep]]\nname = "s"\nsamples = 3\n')
    out = tmp_path / "out"
    assert main(["campaign", "--config", str(cfg), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and name in err, err
    assert not out.exists()


def test_a_band_reaching_the_ground_and_a_model_without_a_table_are_refused(tmp_path, capsys):
    ground = _vc_model(tmp_path / "ground.json", band_m=10.0)  # the cruise altitude
    bare = _vc_model(tmp_path / "bare.json", table=None)
    for model, needle in ((ground, "altitude_band_m"), (bare, "required_range")):
        cfg = tmp_path / "c.toml"
        cfg.write_text(f'[campaign]\nmodel = "{model}"\n[nominal]\ndetection = "r_req"\n'
                       '[[sweep]]\nname = "s"\nsamples = 3\n')
        assert main(["campaign", "--config", str(cfg), "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and needle in err, err
    _config(bare, {"detection": "fixed"})  # without r_req the table is not needed


def _fly(config, case, index, *, heading=None, policy="model", **obs):
    from drake_ca.sim.campaign import fly_encounter
    from drake_ca.sim.campaign_rows import result_row

    enc = model_encounter_config(config)
    spec = encounter_spec(config, case, index, enc, None, None, policy=policy,
                          required_range=required_range_of(config))
    if heading is not None:
        spec = dataclasses.replace(spec, world_heading_deg=heading)
    if obs:
        spec = dataclasses.replace(spec, observation_a=dataclasses.replace(spec.observation_a, **obs),
                                   observation_b=dataclasses.replace(spec.observation_b, **obs))
    settings = CampaignSettings(policy=policy, config=enc, controller=config.controller,
                                model_path=str(config.model_path), lead_time_s=config.lead_time_s)
    return result_row(spec, fly_encounter(spec, settings))


QUIET = {"position_noise_std_m": 0.0, "velocity_noise_std_m_s": 0.0, "latency_s": 0.0}


def test_a_vc_campaign_row_flies_the_vertical_plan(vc_model):
    config = _config(vc_model, {**QUIET, "detection": "fixed", "range_m": 30.0})
    case = config.cases()[0]
    index = next(i for i in range(50) if (lambda g: g["conflict"] and 60 < g["angle_deg"] < 170)(
        draw_geometry(config, case, i, EncounterConfig())))
    row = _fly(config, case, index)
    assert list(row) == list(RESULT_COLUMNS)
    assert row["strategy_a"] == row["strategy_b"] == "vc" and {row["role_a"], row["role_b"]} == {1, -1}
    assert row["coherent"] is True and row["maneuvered"] is True
    assert row["altitude_band_m"] == 8.0 and 0.0 < row["max_altitude_excursion_m"] <= 8.0 + 0.5
    assert row["monitor_actions_a"] == row["monitor_actions_b"] == 0 and row["monitor"] is False
    assert math.isnan(row["monitor_margin_m"]) and row["world_heading_deg"] == 0.0
    none = _fly(config, case, index, policy="none")
    assert none["altitude_band_m"] == 8.0 and none["max_altitude_excursion_m"] == 0.0


@pytest.mark.parametrize("heading", [37.0, 221.5])
def test_world_heading_leaves_a_noise_free_cooperative_vc_encounter_unchanged(vc_model, heading):
    # A lead time off the 10 ms tick grid: at 1.0 s the range crossing falls on a tick, and
    # whether the sensor counts the report there (separation <= r, no slack) is decided by
    # rounding, which the turn changes (the decision 10 ms later: 0.07 m here).
    config = _config(vc_model, QUIET, campaign={"lead_time_s": 1.005})
    case = config.cases()[0]
    index = next(i for i in range(50) if (lambda g: g["conflict"] and 30 < g["angle_deg"] < 170)(
        draw_geometry(config, case, i, EncounterConfig())))
    flat, turned = _fly(config, case, index), _fly(config, case, index, heading=heading)
    assert flat["decided_a"] and flat["strategy_a"] == "vc"
    assert turned["world_heading_deg"] == heading
    assert abs(turned["min_separation_m"] - flat["min_separation_m"]) <= 1e-6
    for key in ("time_s_a", "time_s_b", "role_a", "role_b", "magnitude_a", "collided"):
        assert turned[key] == pytest.approx(flat[key], abs=1e-9), key


def _rows_of_committed_slice() -> list[dict]:
    from drake_ca.core.orca_rule import OrcaConfig
    from drake_ca.evaluation.campaign.sampler import RStar
    from drake_ca.flyability.spec import FlyabilitySpec
    from drake_ca.sim.campaign import load_policy, run_task
    from drake_ca.sim.campaign_rows import CampaignTask

    config = load_campaign_config(REPO_ROOT / "training/campaign/campaign.toml")
    # the committed campaign's rows are the lateral model's (its default until the vertical
    # model took the default path)
    config = dataclasses.replace(config, model=str(_lateral_model()))
    enc = model_encounter_config(config)
    assert enc == EncounterConfig()
    batch, cfg = load_policy(str(config.model_path), enc)
    r_star = RStar(batch, cfg, FlyabilitySpec.parse(config.flyability).load())
    settings = CampaignSettings(policy="model", config=enc, controller=config.controller,
                                model_path=str(config.model_path), orca=OrcaConfig(),
                                lead_time_s=config.lead_time_s, sensor_period_s=config.sensor_period_s,
                                accuracy=config.accuracy)
    counts = {"nominal": 4, "latency,latency_s=0.2": 3, "peer,peer=straight": 3, "all_on": 3}
    rows = []
    for case in config.cases():
        if case.name in counts:
            specs = [encounter_spec(config, case, i, enc, r_star, None, policy="model")
                     for i in range(counts[case.name])]
            rows += run_task(CampaignTask(settings=settings, specs=tuple(specs)))
    return rows


@pytest.mark.slow
def test_the_committed_campaigns_rows_are_unchanged_bit_for_bit():
    """13 rows of the committed campaign (4 cases), flown by the code before this change
    (tests/evaluation/data/campaign_rows_before_vertical.json, ``wall_time_s`` and
    ``worker_pid`` left out): every old column is equal, the new ones are at their defaults."""
    before = json.loads((REPO_ROOT / "tests/evaluation/data/campaign_rows_before_vertical.json").read_text())
    now = _rows_of_committed_slice()
    assert len(now) == len(before) == 13

    def same(x, y):
        return x == y or (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y))

    for old, new in zip(before, now, strict=True):
        assert list(new)[:len(RESULT_COLUMNS) - len(NEW_COLUMNS)] == [
            k for k in RESULT_COLUMNS if k not in NEW_COLUMNS]
        for key, value in old.items():
            assert same(new[key], value), (old["case"], old["sample"], key)
        assert set(new) - set(old) == set(NEW_COLUMNS) | set(RUN_DEPENDENT)
        assert new["world_heading_deg"] == 0.0 and new["monitor"] is False
        assert new["monitor_actions_a"] == new["monitor_actions_b"] == 0
        assert math.isnan(new["altitude_band_m"])
        assert new["coordination"] == "observed"  # no hedge, no own sensor range: the decide-once rows
        assert new["hedge_push_g"] == new["middle_push_g"] == new["climb_band_m"] == new["sensor_range_m"] == 0.0
        assert new["vehicle_a"] == new["vehicle_b"] == new["vehicle_range"] == "" and new["vehicle_sensor"] is False
        assert new["peer_diameter_a_m"] == new["peer_diameter_b_m"] == new["speed_order_ratio"] == 0.0
        assert new["alert_reports"] == 1


def test_vc_coherence_is_different_vertical_roles():
    from drake_ca.sim.campaign_rows import UavDecision

    def d(role, ref, active=True, strategy="vc"):
        return UavDecision(decided=True, active=active, strategy=strategy, role=role, is_reference=ref)

    assert d(1, True).coherent_with(d(-1, False))
    assert d(1, True).coherent_with(d(-1, True))  # the course rule: is_reference is the SC rule's
    assert d(1, False).coherent_with(d(0, True))  # climb/level
    assert not d(1, True).coherent_with(d(1, False))  # both climb
    assert not d(1, True).coherent_with(d(-1, False, active=False))
    assert not d(1, True).coherent_with(UavDecision())
    # the lateral rules are unchanged
    assert d(0, True, strategy="dc").coherent_with(d(0, False, strategy="dc"))
    assert not d(1, True, strategy="sc").coherent_with(d(-1, True, strategy="sc"))


def test_the_committed_vertical_campaign_file_with_a_vc_model(vc_model, tmp_path):
    text = (REPO_ROOT / "training/campaign_vertical/config.toml").read_text()
    assert 'model = "training/models/agent_best.json"' in text
    cfg = tmp_path / "c.toml"
    cfg.write_text(text.replace('model = "training/models/agent_best.json"', f'model = "{vc_model}"'))
    config = load_campaign_config(cfg)
    cases = {c.name: c for c in config.cases()}
    nominal = cases["nominal"].factors
    assert (nominal.detection, nominal.estimator, nominal.world_heading) == ("r_req", "predict", True)
    assert (nominal.monitor.hold_clear_m, nominal.monitor.early_vz_m_s) == (1.0, 0.5)
    assert cases["nominal"].samples == 10_000 and cases["nominal"].policies == ("model", "none")
    assert cases["decide_once"].factors.monitor is None
    for ms in (0, 50, 100, 200):
        f = cases[f"latency_{ms}ms"].factors
        assert f.sensor.latency_s == f.r_req_latency_s == ms / 1000
    assert {cases[f"orca_baseline,controller={c}"].factors.controller for c in ("flatness", "pd")} == {"flatness", "pd"}


def test_the_committed_vertical_campaign_is_version_2_and_its_version_1_text_has_the_reports_digest():
    """The file states schema_version = 2 since the migration (its digest changed with it); the
    report records the digest of the file as it ran, version 1, which the same text without that
    line still has, with the same cases."""
    import tomllib

    path = REPO_ROOT / "training/campaign_vertical/config.toml"
    report = json.loads((REPO_ROOT / "training/campaign_vertical/report.json").read_text())
    config = load_campaign_config(path)
    raw = tomllib.loads(path.read_text())
    assert raw["campaign"].pop("schema_version") == 2 == config.schema_version
    old = config_from_dict(raw, source=str(path))
    assert old.digest() == report["campaign"]["provenance"]["config_sha256"] != config.digest()
    assert old.cases() == config.cases()
    # what the run's campaign.json recorded (tuples as JSON lists)
    assert json.loads(json.dumps(old.to_dict())) == report["campaign"]["config"]


def test_the_committed_vertical_campaigns_record_is_still_read_by_campaign_report(tmp_path, capsys):
    """A folder holding what the committed vertical campaign's run recorded (its campaign.json,
    as its report.json keeps it: the version-1 config and the provenance) and rows in the
    committed columns (no-avoidance rows of two of its cases, closed form) is reported by
    ``drake-ca campaign report``, with the recorded digest."""
    from drake_ca.evaluation.campaign.runner import part_dir, write_part
    from drake_ca.sim.campaign import fly_encounter
    from drake_ca.sim.campaign_rows import result_row

    recorded = json.loads((REPO_ROOT / "training/campaign_vertical/report.json").read_text())["campaign"]
    config = load_campaign_config(REPO_ROOT / "training/campaign_vertical/config.toml")
    enc = model_encounter_config(config)
    settings = CampaignSettings(policy="none", config=enc, controller=config.controller)
    out = tmp_path / "run"
    for case in [c for c in config.cases() if c.name in ("nominal", "speed_mismatch")]:
        specs = [encounter_spec(config, case, i, enc, None, None, policy="none",
                                required_range=required_range_of(config)) for i in range(4)]
        rows = [result_row(spec, fly_encounter(spec, settings)) for spec in specs]
        assert list(rows[0]) == list(RESULT_COLUMNS)
        write_part(part_dir(out, "none", case), rows, dict(recorded["provenance"], case=case.name, policy="none"))
    (out / "campaign.json").write_text(json.dumps(recorded))
    assert main(["campaign", "report", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    report = json.loads((out / "report.json").read_text())
    assert summary["groups"] == 2 and report["encounter_rows"] == 8
    assert report["campaign"]["provenance"]["config_sha256"] == recorded["provenance"]["config_sha256"]
    assert recorded["provenance"]["config_sha256"][:16] in (out / "report.md").read_text()


def test_a_case_controller_is_validated_and_left_out_of_the_digest_by_default():
    raw = {"sweep": [{"name": "s", "samples": 2}]}
    assert config_from_dict({**raw, "nominal": {"controller": ""}}).digest() == config_from_dict(raw).digest()
    with pytest.raises(ValueError, match=r"^campaign config: sweep 's'\.controller='lqr' is not allowed"):
        config_from_dict({"sweep": [{"name": "s", "samples": 2, "vary": {"controller": ["pd", "lqr"]}}]})


def test_the_report_names_r_req_and_its_rates(vc_model, tmp_path):
    from drake_ca.evaluation.campaign.report import write_report
    from drake_ca.evaluation.campaign.runner import read_results, run_campaign

    config = _config(vc_model, {"world_heading": True, "controller": "pd"}, policies=["model", "none"])
    run_campaign(config, tmp_path / "run", samples=3, in_process=True, progress=False)
    rows = read_results(tmp_path / "run").to_pylist()
    assert {r["controller"] for r in rows if r["policy"] == "model"} == {"pd"}
    assert all(0.0 <= r["world_heading_deg"] < 360.0 for r in rows) and len({r["world_heading_deg"] for r in rows}) == 3
    write_report(tmp_path / "run", report_dir=tmp_path)
    text = (tmp_path / "report.md").read_text()
    assert "## Detection at R_req" in text and "Cases s detect at the model file's R_req" in text
    doc = json.loads((tmp_path / "report.json").read_text())
    model = next(g for g in doc["groups"] if g["policy"] == "model")
    assert model["factors"]["detection"] == "r_req" and model["factors"]["world_heading"] is True
    assert model["monitor_actions"] == 0 and model["monitor_action_rate"]["n"] == 3
    ranges = [r["detection_range_m"] for r in rows if r["policy"] == "model"]
    assert model["detection_range_mean_m"] == pytest.approx(sum(ranges) / 3)


def test_the_monitor_factors_reach_both_observation_models(vc_model):
    config = _config(vc_model, {"monitor": True, "monitor_margin_m": 0.45})
    enc = model_encounter_config(config)
    spec = encounter_spec(config, config.cases()[0], 0, enc, None, None, policy="model",
                          required_range=required_range_of(config))
    assert spec.observation_a.monitor and spec.observation_b.monitor
    assert spec.observation_a.monitor.margin_m == spec.observation_b.monitor.margin_m == 0.45
    assert spec.monitor is True and spec.columns()["monitor_margin_m"] == 0.45
    off = encounter_spec(_config(vc_model), _config(vc_model).cases()[0], 0, enc, None, None, policy="model",
                         required_range=required_range_of(config))
    assert not off.observation_a.monitor and not off.monitor and math.isnan(off.columns()["monitor_margin_m"])


def test_incoherence_splits_into_one_decided_and_roles_that_disagree():
    """By hand: of four cooperative encounters with a decision, one has complementary roles, one
    a UAV that did not decide, two both climbing (roles disagree): 3/4 incoherent, 1/4 one
    decided, 2/3 of the both-maneuvering ones disagree."""
    import numpy as np

    from drake_ca.evaluation.campaign.report import group_metrics

    n = 4
    cols = {
        "collided": np.array([False] * n), "weight": np.ones(n), "conflict": np.array([True] * n),
        "min_separation_m": np.full(n, 3.0), "policy": np.array(["model"] * n), "peer": np.array(["cooperative"] * n),
        "decided_a": np.array([True, True, True, True]), "decided_b": np.array([True, False, True, True]),
        "active_a": np.array([True, True, True, True]), "active_b": np.array([True, None, True, True]),
        "coherent": np.array([True, False, False, False], dtype=object),
        "maneuvered": np.array([True] * n), "wall_time_s": np.ones(n),
    }
    out = group_metrics(cols, np.ones(n, dtype=bool), None)
    assert out["incoherent_rate"]["k"] == 3 and out["incoherent_rate"]["n"] == 4
    assert (out["one_decided_rate"]["k"], out["one_decided_rate"]["n"]) == (1, 4)
    assert (out["role_disagreement_rate"]["k"], out["role_disagreement_rate"]["n"]) == (2, 3)


def test_incoherence_splits_into_conflicts_and_near_misses():
    """By hand, rows 0-10 (C conflict, N near miss; decided a/b; coherent; weight):

    0 C T/T coherent w1, 1 C T/F not w1, 2 C T/T not w1, 3 C F/F (no decision) w1,
    4 N T/F not w1, 5 N F/T not w1, 6 N T/T coherent w1, 7 N F/F (no decision) w1,
    8 N T/T coherent w3, 9 C T/T not, peer straight (not cooperative) w1,
    10 N T/T not, peer straight w1.
    Cooperative with a decision: 0, 1, 2, 4, 5, 6, 8 (3 and 7 did not decide; 9 and 10 are not
    cooperative). Incoherent among them: 1, 2, 4, 5 -> k 4 of n 7, weighted p 4 / (6 + 3) = 4/9.
    Conflicts 0, 1, 2: k 2 of n 3, p 2/3. Near misses 4, 5, 6, 8: k 2 of n 4, weighted
    p 2 / (1 + 1 + 1 + 3) = 1/3. The two splits add up: 2 + 2 = 4, 3 + 4 = 7."""
    import numpy as np

    from drake_ca.evaluation.campaign.report import group_metrics

    n = 11
    t, f = True, False
    cols = {
        "collided": np.array([f] * n), "min_separation_m": np.full(n, 3.0), "wall_time_s": np.ones(n),
        "weight": np.array([1.0] * 8 + [3.0, 1.0, 1.0]), "policy": np.array(["model"] * n),
        "conflict": np.array([t, t, t, t, f, f, f, f, f, t, f]),
        "peer": np.array(["cooperative"] * 9 + ["straight"] * 2),
        "decided_a": np.array([t, t, t, f, t, f, t, f, t, t, t]),
        "decided_b": np.array([t, f, t, f, f, t, t, f, t, t, t]),
        "active_a": np.array([t, t, t, f, t, f, t, f, t, t, t]),
        "active_b": np.array([t, f, t, f, f, t, t, f, t, t, t]),
        "coherent": np.array([t, f, f, None, f, f, t, None, t, f, f], dtype=object),
        "maneuvered": np.array([t, t, t, f, t, t, t, f, t, t, t]),
    }
    out = group_metrics(cols, np.ones(n, dtype=bool), None)
    whole, conf, near = out["incoherent_rate"], out["incoherent_conflict_rate"], out["incoherent_near_miss_rate"]
    assert (whole["k"], whole["n"]) == (4, 7) and whole["p"] == pytest.approx(4 / 9)
    assert (conf["k"], conf["n"]) == (2, 3) and conf["p"] == pytest.approx(2 / 3)
    assert (near["k"], near["n"]) == (2, 4) and near["p"] == pytest.approx(1 / 3)


@pytest.mark.parametrize("value", [0.5, 1e5, "long"])
def test_a_bad_flight_window_is_a_one_line_error_exit_2(tmp_path, capsys, value):
    bare = _vc_model(tmp_path / "bare.json", table=None)
    cfg = tmp_path / "bad.toml"
    v = f'"{value}"' if isinstance(value, str) else value
    cfg.write_text(f'[campaign]\nmodel = "{bare}"\nmax_time_to_closest_s = {v}\n\n[[sweep]]\nname = "s"\nsamples = 3\n')
    assert main(["campaign", "--config", str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "campaign.max_time_to_closest_s" in err and "[1, 3600]" in err, err
    assert not (tmp_path / "out").exists()


def test_the_tail_after_a_flight_is_the_straight_lines_closest_approach():
    """By hand: B 3 m ahead of A in x and 0.5 m to the side, closing at 1 m/s: the lines' closest
    approach is 0.5 m, 3 s after the end of the flight."""
    from types import SimpleNamespace

    from drake_ca.sim.campaign import straight_tail

    a = np.zeros((2, 12))
    b = np.zeros((2, 12))
    a[-1, 0:3], a[-1, 6:9] = (0.0, 0.0, 10.0), (10.0, 0.0, 0.0)
    b[-1, 0:3], b[-1, 6:9] = (3.0, 0.5, 10.0), (9.0, 0.0, 0.0)
    flight = SimpleNamespace(states={"a": a, "b": b}, times_s=np.array([0.0, 20.0]))
    d, t = straight_tail(flight)
    assert d == pytest.approx(0.5) and t == pytest.approx(23.0)
    b[-1, 6:9] = (11.0, 0.0, 0.0)  # separating: the end itself
    assert straight_tail(flight) == (pytest.approx(np.hypot(3.0, 0.5)), pytest.approx(20.0))
