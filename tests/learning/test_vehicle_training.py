"""``--vehicle`` on train and evaluate (issue 25, item 1): the network file records the vehicle
(``vehicle``) only when it is not the paper's, so the committed files are unchanged; training and
evaluation fly that vehicle's encounter and flyability; bad input is one line and exit 2."""

from __future__ import annotations

import io
import json
from dataclasses import replace

import numpy as np
import pytest

import drake_ca as dc
from drake_ca.cli.main import main
from drake_ca.core.config import EncounterConfig, VehicleConfig
from drake_ca.core.network_io import (
    VEHICLE_KEYS,
    encounter_config_from_document,
    load_network,
    network_document,
)
from drake_ca.core.vehicle_choice import vehicle_choice
from drake_ca.evaluation.generalisation import evaluate
from drake_ca.flyability.spec import load_flyability
from drake_ca.learning.training import train

CRAZYFLIE = vehicle_choice("crazyflie")
COMMITTED = ("training/models/agent_best.json", "training/models/lateral/agent_best.json")
POLICY = "training/models/agent_best.json"


def _run(capsys, argv):
    status = main(argv)
    out, err = capsys.readouterr()
    return status, out, err


@pytest.mark.parametrize("name", COMMITTED)
def test_a_paper_network_document_has_no_vehicle_and_is_unchanged(repo_root, name):
    path = repo_root / name
    if not path.is_file():
        pytest.skip(f"{name} is not committed")
    genome, doc = load_network(path)
    config = encounter_config_from_document(doc)
    assert config.vehicle == VehicleConfig() and "vehicle" not in doc
    rebuilt = network_document(genome, doc["metadata"], config)
    assert "vehicle" not in rebuilt
    assert rebuilt == {k: v for k, v in doc.items() if not k.startswith("required_range")}


def test_a_crazyflie_document_records_its_vehicle_and_reads_it_back(repo_root):
    genome = load_network(repo_root / POLICY)[0]
    config = CRAZYFLIE.encounter_config(EncounterConfig())
    doc = json.loads(json.dumps(network_document(genome, {}, config)))  # as written to a file
    assert set(doc["vehicle"]) == set(VEHICLE_KEYS)
    assert doc["vehicle"]["motor_time_constant_s"] == 0.072
    assert doc["vehicle"]["max_speed_change_m_s"] == pytest.approx(0.5)
    assert encounter_config_from_document(doc) == config


@pytest.mark.parametrize(("change", "message"), [
    (lambda v: "fast", "vehicle must be a JSON object"),
    (lambda v: {**v, "wings": 2}, "vehicle.'wings' is not a vehicle setting"),
    (lambda v: {k: x for k, x in v.items() if k != "mass_kg"}, "vehicle.mass_kg is missing"),
    (lambda v: {**v, "mass_kg": "1"}, "vehicle.mass_kg='1' is not a number"),
    (lambda v: {**v, "thrust_to_weight": 1.0}, "cannot hover"),
    (lambda v: {**v, "motor_time_constant_s": 2.0}, "motor_time_constant_s=2 is outside the allowed range [0, 1]"),
])
def test_bad_vehicle_sections_are_one_line_errors(repo_root, change, message):
    genome = load_network(repo_root / POLICY)[0]
    doc = json.loads(json.dumps(network_document(genome, {}, CRAZYFLIE.encounter_config(EncounterConfig()))))
    doc["vehicle"] = change(doc["vehicle"])
    with pytest.raises(ValueError, match="vehicle") as info:
        encounter_config_from_document(doc)
    assert message in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize(("argv", "needle"), [
    (["train", "--vehicle", "nope"], "vehicle='nope' is not allowed; use one of paper, crazyflie"),
    (["train", "--vehicle", "crazyflie", "--config", "training/agent_vertical.toml"],
     "max_push_g=5 g is more than vehicle crazyflie can climb (thrust_to_weight - 1 = 0.966"),
    (["train", "--vehicle", "crazyflie", "--baseline", "neat-python"],
     "--vehicle is not supported with --baseline neat-python"),
    (["train", "--vehicle", "x500", "--flyability", "classifier"], "fitted on the paper's vehicle"),
    (["evaluate", "--vehicle", "nope"], "vehicle='nope' is not allowed"),
    (["evaluate", "--vehicle", "crazyflie"], "max_push_g=5 g is more than vehicle crazyflie can climb"),
    (["evaluate", "--vehicle", "racing", "--orca"], "--orca flies the paper's vehicle only"),
])
def test_bad_input_is_one_line_exit_2(capsys, tmp_path, monkeypatch, repo_root, argv, needle):
    monkeypatch.chdir(repo_root)
    status, out, err = _run(capsys, [*argv, "--out", str(tmp_path / "o")])
    assert status == 2 and out == "", err
    assert err.count("\n") == 1 and needle in err
    assert not (tmp_path / "o").exists()


@pytest.fixture(scope="module")
def crazyflie_run(tmp_path_factory, repo_root):
    """A short vertical run for the Crazyflie (its push capped at what it can climb)."""
    folder = tmp_path_factory.mktemp("cf")
    toml = folder / "agent_cf.toml"
    toml.write_text((repo_root / "training/agent_vertical.toml").read_text() + "max_push_g = 0.96\n")
    summary = train(config_path=toml, out_dir=folder / "run", seed=1, population=8, generations=1,
                    progress=False, log_stream=io.StringIO(), vehicle=CRAZYFLIE)
    return folder, summary


def test_training_flies_the_vehicle_and_the_model_file_records_it(crazyflie_run):
    folder, summary = crazyflie_run
    policy, config = dc.load_policy(folder / "run" / "best.json")
    assert config.vehicle == CRAZYFLIE.vehicle and config.max_speed_change_m_s == pytest.approx(0.5)
    assert config.maneuver_family == "vc" and config.max_push_g == 0.96
    recorded = summary["provenance"]["objective"]["encounter"]["vehicle"]
    assert recorded["motor_time_constant_s"] == 0.072 and recorded["mass_kg"] == 0.027
    # the run's R_min is the Crazyflie's: its cruise speed and d_col, far below the paper's metres
    angles = np.arange(5.0, 181.0, 5.0)
    r = dc.detection_ranges(policy, angles, config=config, flyability=load_flyability("flat", encounter=config))
    assert float(r.r_min()[0]) == pytest.approx(summary["r_min_m"], abs=1e-8)
    assert summary["r_min_m"] < 2.0


@pytest.mark.slow  # 2-5 s: keeps the fast lane under 90 s
def test_evaluate_reads_the_vehicle_from_the_file(crazyflie_run, tmp_path):
    folder, _ = crazyflie_run
    payload = evaluate(policy=folder / "run" / "best.json", angles=[90.0, 180.0], fidelity="geometric",
                       out_dir=tmp_path / "report", grid_points=21, progress=False)
    assert payload["config"]["vehicle"]["mass_kg"] == 0.027
    assert payload["config"]["collision_distance_m"] == pytest.approx(2 * 0.0792, rel=1e-3)
    paper = evaluate(policy=folder / "run" / "best.json", angles=[180.0], fidelity="geometric",
                     out_dir=tmp_path / "p", grid_points=21, progress=False,
                     vehicle=replace(vehicle_choice("x500")))
    assert paper["config"]["vehicle"]["mass_kg"] == 2.0  # --vehicle names another: it flies that one
