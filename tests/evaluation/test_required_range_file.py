"""R_req recorded in a network file: the CLI writes it atomically, the API reads it back,
a malformed section fails at load, and bad options are one-line errors with exit status 2."""

import json

import numpy as np
import pytest

import drake_ca as dc
from drake_ca.cli.main import main
from drake_ca.core.network import load_network, save_network
from drake_ca.core.paths import MODELS_DIR
from drake_ca.core.required_range import SensorModel, required_ranges
from tests.legacy_vc import legacy_vc

VC = legacy_vc(vertical_profile="step", altitude_band_m=8.0, role_rule="course", conflict_margin_m=0.5)


@pytest.fixture()
def vc_file(tmp_path):
    lateral = MODELS_DIR / "lateral" / "agent_best.json"
    genome, _ = load_network(lateral if lateral.is_file() else MODELS_DIR / "agent_best.json")
    return save_network(tmp_path / "vc.json", genome, {}, encounter=VC)


def test_cli_writes_the_table_and_the_api_reads_it(vc_file, capsys):
    before = json.loads(vc_file.read_text())
    assert main(["required-range", "--policy", str(vc_file), "--angles", "90,180", "--draws", "3", "--write",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    after = json.loads(vc_file.read_text())
    assert {k: v for k, v in after.items() if k != "required_range"} == before  # the network is untouched
    rr = dc.load_required_range(vc_file)
    np.testing.assert_array_equal(rr.angles_deg, [90.0, 180.0])
    assert rr.r_req_nominal_m.tolist() == out["r_req_nominal_m"]
    policy, config = dc.load_policy(vc_file)
    direct = required_ranges(policy, [90.0, 180.0], config=config, sensor=SensorModel(draws=3))
    np.testing.assert_allclose(rr.time_to_go_s, direct.time_to_go_s, atol=1e-6)
    assert rr.r_req_m(180.0, 2 * 16.67) == pytest.approx(rr.r_req_nominal_m[1], abs=1e-3)


@pytest.mark.parametrize("section,message", [
    ({"angles_deg": [90.0]}, "required_range.time_to_go_s is missing"),
    ({"angles_deg": [90.0, 80.0], "time_to_go_s": [0.4, 0.4], "r_req_nominal_m": [9.0, 9.0], "excluded": [0, 0],
      "sensor": {}}, "required_range.angles_deg must increase"),
    ({"angles_deg": [90.0], "time_to_go_s": [-1.0], "r_req_nominal_m": [9.0], "excluded": [0], "sensor": {}},
     "required_range.time_to_go_s=-1 is outside the allowed range (0, 1000]"),
    ({"angles_deg": [90.0], "time_to_go_s": [0.4], "r_req_nominal_m": [9.0], "excluded": [0],
      "sensor": {"draws": 0}}, "draws=0 is outside the allowed range"),
])
def test_malformed_sections_fail_at_load(vc_file, section, message):
    doc = json.loads(vc_file.read_text())
    doc["required_range"] = section
    vc_file.write_text(json.dumps(doc))
    with pytest.raises(ValueError) as err:
        load_network(vc_file)
    assert message in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("argv,needle", [
    (["--draws", "0"], "--draws=0 is outside the allowed range [1, 100000]"),
    (["--latency", "6"], "--latency=6 is outside the allowed range [0, 5]"),
    (["--angles", "0"], "angle"),
])
def test_bad_options_exit_2_before_work(vc_file, capsys, argv, needle):
    before = vc_file.read_bytes()
    assert main(["required-range", "--policy", str(vc_file), "--write", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and "\n" not in err
    assert vc_file.read_bytes() == before


def test_a_lateral_network_has_no_r_req(tmp_path, capsys):
    genome, _ = load_network(MODELS_DIR / "agent_best.json")
    path = save_network(tmp_path / "lat.json", genome, {})
    assert main(["required-range", "--policy", str(path), "--angles", "90"]) == 2
    assert "R_req is defined for the vertical family (vc) only" in capsys.readouterr().err
    assert dc.load_required_range(path) is None
