"""Training on the vertical family: the TOML [encounter] table, the model file's maneuver
section (written by training, read back by load_policy), the veto that covers vc, and the
one-line errors of bad settings."""

import io

import numpy as np
import pytest

import drake_ca as dc
from drake_ca.cli.main import main
from drake_ca.core.config import EncounterConfig, VerticalEncounterConfig
from drake_ca.core.network import load_network, save_network
from drake_ca.core.network_io import encounter_config_from_document, network_document
from drake_ca.core.paths import MODELS_DIR
from drake_ca.core.vertical.flyability import VerticalFlyability
from drake_ca.flyability.spec import load_flyability
from drake_ca.learning.agent_config import load_agent_config, load_encounter_config
from drake_ca.learning.training import train
from tests.legacy_vc import legacy_vc

VERTICAL_TOML = "training/agent_vertical.toml"


def test_default_toml_has_the_paper_family(repo_root):
    assert load_encounter_config(repo_root / "training/agent.toml") == EncounterConfig()


def test_vertical_toml_gives_the_step_family_and_the_same_agent_settings(repo_root):
    enc = load_encounter_config(repo_root / VERTICAL_TOML)
    assert isinstance(enc, VerticalEncounterConfig)
    assert (enc.maneuver_family, enc.vertical_profile, enc.altitude_band_m) == ("vc", "step", 8.0)
    assert load_agent_config(repo_root / VERTICAL_TOML) == load_agent_config(repo_root / "training/agent.toml")


def test_model_file_records_the_family_and_load_policy_reads_it(tmp_path, committed_model):
    enc = legacy_vc(vertical_profile="step", altitude_band_m=7.5, brake_ratio=5.0)
    genome, lateral_doc = load_network(MODELS_DIR / "lateral" / "agent_best.json")
    path = save_network(tmp_path / "v.json", genome, {}, encounter=enc)
    _, config = dc.load_policy(path)
    assert config == enc
    # The paper's family writes no maneuver section: the committed file's keys are unchanged.
    assert "maneuver" not in network_document(genome, {}, EncounterConfig())
    assert "maneuver" not in lateral_doc
    assert dc.load_policy(MODELS_DIR / "lateral" / "agent_best.json")[1] == EncounterConfig()
    _, committed = load_network(MODELS_DIR / "agent_best.json")  # the committed model is the vertical one
    assert committed["maneuver"]["maneuver_family"] == "vc" and committed_model[1].vertical_profile == "step"


@pytest.mark.parametrize("section,message", [
    ({"maneuver_family": "vc", "altitude_band_m": -2.0}, "altitude_band_m=-2 is outside the allowed range (0, inf)"),
    ({"maneuver_family": "vc", "wings": 2}, "maneuver.wings is not a setting of the vc family"),
    ({"maneuver_family": "sc/dc", "altitude_band_m": 2.0}, "maneuver: family 'sc/dc' takes no other settings"),
    ({"maneuver_family": "xx"}, "maneuver_family='xx' is not allowed"),
    ("vc", "maneuver must be a JSON object"),
])
def test_bad_maneuver_sections_are_one_line_errors(section, message):
    doc = {"input_scaling": {"position_bound_m": 200.0, "velocity_bound_m_s": 40.0}, "maneuver": section}
    with pytest.raises(ValueError) as err:
        encounter_config_from_document(doc)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_the_flat_veto_of_the_vertical_family_is_its_rotor_predicate():
    enc = legacy_vc(vertical_profile="step")
    veto = load_flyability("flat", encounter=enc)
    assert isinstance(veto, VerticalFlyability) and veto.config == enc
    assert load_flyability("none", encounter=enc) is None
    assert load_flyability("flat", encounter=EncounterConfig()) is load_flyability("flat")
    with pytest.raises(ValueError, match="the classifiers cover sc and dc only"):
        load_flyability("classifier", encounter=enc)


@pytest.mark.parametrize("table,message", [
    ('maneuver_family = "vc"\nwingspan_m = 2.0', "'wingspan_m' is not a setting of VerticalEncounterConfig"),
    ('maneuver_family = "vc"\nvertical_profile = "zigzag"', "vertical_profile='zigzag' is not allowed"),
    ('maneuver_family = "vc"\nmax_push_g = 30.0', "max_push_g=30 is outside the allowed range (0, 20]"),
    ('altitude_band_m = 3.0', "'altitude_band_m' is not a setting of EncounterConfig"),
    ('maneuver_family = "vc"\naltitude_band_m = "high"', "altitude_band_m"),
])
def test_bad_encounter_tables_exit_2_with_one_line(tmp_path, repo_root, capsys, table, message):
    cfg = tmp_path / "bad.toml"
    cfg.write_text((repo_root / "training/agent.toml").read_text() + "\n[encounter]\n" + table + "\n")
    code = main(["train", "--config", str(cfg), "--out", str(tmp_path / "o"), "--json"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and message in err and "\n" not in err
    assert not (tmp_path / "o").exists()


def test_a_short_vertical_run_writes_a_vc_model_whose_r_star_matches(tmp_path, repo_root):
    summary = train(config_path=repo_root / VERTICAL_TOML, out_dir=tmp_path / "run", seed=1, population=12,
                    generations=2, progress=False, log_stream=io.StringIO())
    policy, config = dc.load_policy(tmp_path / "run" / "best.json")
    assert config == load_encounter_config(repo_root / VERTICAL_TOML)
    angles = np.arange(5.0, 181.0, 5.0)
    r = dc.detection_ranges(policy, angles, config=config, flyability=load_flyability("flat", encounter=config))
    assert float(r.r_min()[0]) == pytest.approx(summary["r_min_m"], abs=1e-8)
