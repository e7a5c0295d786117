"""The ``world_mirror`` campaign factor: each encounter reflected about the world x-axis with
probability 1/2 (a fifth SeedSequence child), validated, recorded, digest-neutral, and flown."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import tomllib

from drake_ca.core.config import EncounterConfig
from drake_ca.core.encounter import Encounter, general_encounter
from drake_ca.core.network_io import load_network, save_network
from drake_ca.core.paths import REPO_ROOT
from drake_ca.core.vertical.plan import course_order
from drake_ca.evaluation.campaign.config import (
    config_from_dict,
    load_campaign_config,
    model_encounter_config,
    required_range_of,
)
from drake_ca.evaluation.campaign.sampler import case_key, draw_geometry, encounter_spec
from drake_ca.sim.campaign_rows import RESULT_COLUMNS, CampaignSettings
from tests.evaluation.test_campaign_vertical import QUIET, TABLE, _config, _lateral_model, _vc_model
from tests.legacy_vc import legacy_vc


@pytest.fixture(scope="module")
def vc_model(tmp_path_factory):
    """test_campaign_vertical's vc model: the committed genome as a vc step model (8 m band,
    reference role rule) with its made-up R_req table."""
    return _vc_model(tmp_path_factory.mktemp("vc") / "vc.json")


def test_mirrored_negates_y_where_the_mask_is_true():
    enc = Encounter(p_a=np.array([[1.0, 2.0], [3.0, 4.0]]), v_a=np.array([[5.0, 6.0], [7.0, 8.0]]),
                    p_b=np.array([[-1.0, -2.0], [-3.0, 0.5]]), v_b=np.array([[0.0, 9.0], [2.0, -1.0]]))
    m = enc.mirrored(np.array([True, False]))
    np.testing.assert_array_equal(m.p_a, [[1.0, -2.0], [3.0, 4.0]])
    np.testing.assert_array_equal(m.v_a, [[5.0, -6.0], [7.0, 8.0]])
    np.testing.assert_array_equal(m.p_b, [[-1.0, 2.0], [-3.0, 0.5]])
    np.testing.assert_array_equal(m.v_b, [[0.0, -9.0], [2.0, -1.0]])
    every = enc.mirrored()  # the default: every row
    np.testing.assert_array_equal(every.v_b, [[0.0, -9.0], [2.0, 1.0]])
    np.testing.assert_array_equal(enc.mirrored(False).p_a, enc.p_a)
    np.testing.assert_array_equal(every.mirrored().p_b, enc.p_b)  # an involution


def test_the_mirror_evens_the_course_rules_climber_share():
    # the course rule's climber has the larger world course in [0, 360). Unmirrored and turned
    # by h, A flies course h and B h + theta: A is the larger iff h + theta wraps past 360,
    # a share theta / 360 of the headings. A mirror maps a course c to 360 - c (A: 0 -> 0,
    # B: theta -> 360 - theta) before the turn, so B flies h - theta: A is the larger iff
    # h >= theta, a share 1 - theta / 360. Half mirrored: 1/2 whatever theta.
    theta = 60.0
    h = np.arange(0.5, 360.0, 1.0)  # 360 headings, none on a boundary
    enc = general_encounter(np.full(h.shape, theta), 30.0, speed_a_m_s=10.0, speed_b_m_s=10.0)
    heading = np.radians(h)
    plain = course_order(enc.turned(heading).v_a, enc.turned(heading).v_b, min_deg=10.0, fallback=False)
    flip = enc.mirrored()
    mirror = course_order(flip.turned(heading).v_a, flip.turned(heading).v_b, min_deg=10.0, fallback=False)
    np.testing.assert_array_equal(plain, h + theta >= 360.0)
    np.testing.assert_array_equal(mirror, h >= theta)
    assert plain.mean() == 60 / 360 and mirror.mean() == 300 / 360


@pytest.mark.slow  # about 5 s
def test_world_mirror_is_a_fifth_child_and_leaves_every_other_draw(vc_model):
    n = 400
    flips = []
    for heading in (False, True):
        plain = _config(vc_model, {"world_heading": heading})
        mirror = _config(vc_model, {"world_heading": heading, "world_mirror": True})
        for i in range(n):
            a = draw_geometry(plain, plain.cases()[0], i, EncounterConfig())
            b = draw_geometry(mirror, mirror.cases()[0], i, EncounterConfig())
            assert a.pop("world_mirror") is False
            flip = b.pop("world_mirror")
            assert a == b  # angle, miss, side, speeds, biases, heading and observation seeds
            # (a fresh SeedSequence: spawn() counts on from the children already spawned)
            child = np.random.SeedSequence(7, spawn_key=(case_key("s"), i)).spawn(5)
            assert flip == (np.random.default_rng(child[4]).random() < 0.5)
            if heading:  # the heading is still the fourth child's
                assert a["world_heading_deg"] == 360.0 * np.random.default_rng(child[3]).random()
                assert flip == flips[i]  # and the mirror the same with or without it
            else:
                flips.append(flip)
    # binomial(400, 1/2): mean 200, sd 10; 4 sd either side
    assert 160 <= sum(flips) <= 240


def test_the_spec_and_row_carry_the_mirror_in_the_last_column_of_its_generation(vc_model):
    config = _config(vc_model, {"world_mirror": True})
    case = config.cases()[0]
    enc = model_encounter_config(config)
    specs = [encounter_spec(config, case, i, enc, None, None, policy="model",
                            required_range=required_range_of(config)) for i in range(20)]
    assert {s.world_mirror for s in specs} == {True, False}
    # the mirror is the last column of its generation (3); the protocol's and the peer's
    # controller come after it (4), then the vehicles and the pair's d_col (5)
    assert list(RESULT_COLUMNS)[-16:-2] == ["world_mirror", "coordination", "hedge_push_g", "sensor_range_m",
                                          "middle_push_g", "climb_band_m", "peer_controller", "vehicle_a",
                                          "vehicle_b", "collision_distance_m", "peer_diameter_a_m",
                                          "peer_diameter_b_m", "vehicle_range", "vehicle_sensor"]
    assert RESULT_COLUMNS["world_mirror"] == "bool"


def _fly(config, index, **change):
    from drake_ca.sim.campaign import fly_encounter
    from drake_ca.sim.campaign_rows import result_row

    enc = model_encounter_config(config)
    spec = encounter_spec(config, config.cases()[0], index, enc, None, None, policy="model",
                          required_range=required_range_of(config))
    spec = dataclasses.replace(spec, **change)
    settings = CampaignSettings(policy="model", config=enc, controller=config.controller,
                                model_path=str(config.model_path), lead_time_s=config.lead_time_s)
    return result_row(spec, fly_encounter(spec, settings))


def _conflict(config) -> int:
    return next(i for i in range(50) if (lambda g: g["conflict"] and 30 < g["angle_deg"] < 170)(
        draw_geometry(config, config.cases()[0], i, EncounterConfig())))


@pytest.fixture(scope="module")
def course_model(tmp_path_factory):
    """vc_model's genome and table with the course role rule."""
    path = tmp_path_factory.mktemp("course") / "vc_course.json"
    genome, _ = load_network(_lateral_model())
    save_network(path, genome, encounter=legacy_vc(vertical_profile="step", altitude_band_m=8.0,
                                                                 role_rule="course"))
    doc = json.loads(path.read_text())
    doc["required_range"] = TABLE
    path.write_text(json.dumps(doc))
    return path


# Why zero miss: the mirror hands the reference role to the other UAV (it negates the
# tie-break's cross product), whose reflected view is, for equal speeds, the unmirrored view
# with the miss side flipped; the network is not symmetric in the side, so at a miss m > 0 the
# mirrored flight differs (up to 1e-3 m measured). At m = 0 the mirrored encounter is the
# unmirrored one turned by -theta with the labels exchanged, which flies the same.
@pytest.mark.parametrize(("rule", "heading"), [("reference", 0.0), ("course", 180.0)])
def test_a_mirrored_noise_free_vc_encounter_flies_the_same_with_the_other_climber(
        vc_model, course_model, rule, heading):
    # A lead time off the 10 ms tick grid (test_campaign_vertical: the range crossing's tick)
    model = vc_model if rule == "reference" else course_model
    config = _config(model, QUIET, campaign={"lead_time_s": 1.005})
    index = _conflict(config)
    change = {"miss_distance_m": 0.0, "world_heading_deg": heading}
    flat, mirror = _fly(config, index, **change), _fly(config, index, **change, world_mirror=True)
    assert mirror["world_mirror"] is True and flat["world_mirror"] is False
    assert flat["decided_a"] and flat["strategy_a"] == "vc" and flat["coherent"] and mirror["coherent"]
    assert abs(mirror["min_separation_m"] - flat["min_separation_m"]) <= 1e-6
    # the climber is the other UAV. Course rule at h = 180 (30 < theta < 170): unmirrored A
    # flies 180 and B 180 + theta, so B climbs; mirrored B flies 180 - theta, so A climbs.
    # (Not at h = 0: A flies course 0, which a mirror keeps, and B theta -> 360 - theta is the
    # larger either way; and course 0 is the rule's wrap, where rounding picks the side.)
    assert mirror["role_a"] == -flat["role_a"] != 0 and mirror["role_b"] == flat["role_a"]
    if rule == "course":
        assert (flat["role_a"], mirror["role_a"]) == (-1, 1)
    assert mirror["magnitude_a"] == pytest.approx(flat["magnitude_a"], abs=1e-9)
    assert mirror["collided"] == flat["collided"]


def test_a_campaign_written_before_the_factor_keeps_its_digest():
    # the lateral campaign's file predates the factor (test_campaign_estimator pins its digests)
    path = REPO_ROOT / "training/campaign/campaign.toml"
    config = load_campaign_config(path)
    assert config.nominal.world_mirror is False
    doc = tomllib.loads(path.read_text())
    for version in (2, None):  # as committed, and read as version 1 (the file before the migration)
        if version is None:
            doc["campaign"].pop("schema_version")
            doc["nominal"].pop("world_mirror")
            config = config_from_dict(doc, source=str(path))
        doc["nominal"]["world_mirror"] = False  # explicit at its default: the same digest
        assert config_from_dict(doc, source=str(path)).digest() == config.digest()
        doc["nominal"]["world_mirror"] = True
        assert config_from_dict(doc, source=str(path)).digest() != config.digest()


def test_the_committed_vertical_campaign_mirrors():
    config = load_campaign_config(REPO_ROOT / "training/campaign_vertical/config.toml")
    assert config.nominal.world_mirror is True and config.nominal.world_heading is True


def test_the_report_names_the_factor_when_a_row_is_mirrored(vc_model, tmp_path):
    from drake_ca.evaluation.campaign.report import campaign_metrics
    from drake_ca.evaluation.campaign.runner import read_results, run_campaign

    for on in (True, False):  # policy "none" is not flown: only the rows and the report
        config = _config(vc_model, {"world_mirror": on}, policies=["none"])
        run_campaign(config, tmp_path / f"run{on}", samples=8, in_process=True, progress=False)
        rows = read_results(tmp_path / f"run{on}").to_pylist()
        assert {r["world_mirror"] for r in rows} == ({True, False} if on else {False})
        (group,) = campaign_metrics(tmp_path / f"run{on}")["groups"]
        assert group["factors"].get("world_mirror") is (True if on else None)
