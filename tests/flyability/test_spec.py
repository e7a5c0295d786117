"""The flyability spec: one vocabulary, one meaning of "default", hashes as committed provenance.

Expected values come from the committed files, not from the spec code: the hashes that
``training/models/agent_run.json`` and ``training/campaign/report.json`` recorded when they
were written, and the model-file SHA-256 that each classifier sidecar records.
"""

from __future__ import annotations

import hashlib
import json
import re
import shutil
from pathlib import Path

import pytest
import tomllib

import drake_ca as dc
from drake_ca.cli.util import check_flyability_spec
from drake_ca.core.config import EncounterConfig
from drake_ca.core.lateral.flyability import FlatFlyability
from drake_ca.evaluation.campaign.config import config_from_dict
from drake_ca.flyability.spec import FlyabilitySpec
from drake_ca.flyability.store import DEFAULT_MODELS_DIR, ModelFileError
from drake_ca.learning.training import RminFitness, fitness_provenance

ROOT = Path(__file__).resolve().parents[2]
MODELS = Path(DEFAULT_MODELS_DIR).resolve()
PD = ROOT / "training" / "models" / "pd"

FLAT = FlyabilitySpec(kind="flat")
CLASSIFIER = FlyabilitySpec(kind="models", models_dir=MODELS)
SPELLINGS = {  # every accepted spelling -> the spec it must mean
    "default": FLAT,
    "flat": FLAT,
    "classifier": CLASSIFIER,
    "model": CLASSIFIER,
    str(MODELS): CLASSIFIER,
    "none": FlyabilitySpec(kind="none"),
    str(PD): FlyabilitySpec(kind="models", models_dir=PD.resolve()),
}


def _committed(path: str) -> dict:
    return json.loads((ROOT / path).read_text())


def _campaign_toml(text: str) -> str:
    """The committed campaign file with its ``flyability = ...`` line set to ``text``."""
    toml = (ROOT / "training" / "campaign" / "campaign.toml").read_text()
    toml, count = re.subn(r"(?m)^flyability\s*=.*$", f"flyability = {json.dumps(text)}", toml)
    assert count == 1
    return toml


@pytest.mark.parametrize("text", sorted(SPELLINGS))
def test_every_name_is_one_spec_from_cli_api_and_toml(text):
    expected = SPELLINGS[text]
    assert check_flyability_spec("--flyability", text) == expected  # the CLI's options
    assert dc.FlyabilitySpec.parse(text) == expected  # the API
    toml = config_from_dict(tomllib.loads(_campaign_toml(text)))  # a campaign file
    assert FlyabilitySpec.parse(toml.flyability, setting="campaign.flyability") == expected
    if expected.kind != "models":  # loading classifiers: test_every_classifier_name_loads_one_veto
        assert dc.load_flyability(text) is expected.load()


@pytest.mark.slow  # loads scikit-learn and both folders' models (about 9 s)
def test_every_classifier_name_loads_one_veto():
    for text, expected in SPELLINGS.items():
        if expected.kind == "models":
            assert dc.load_flyability(text) is expected.load()
    assert dc.load_flyability("model") is not dc.load_flyability(str(PD))


def test_relative_folder_and_spec_are_accepted(monkeypatch):
    monkeypatch.chdir(ROOT)
    assert FlyabilitySpec.parse("training/models/pd") == SPELLINGS[str(PD)]
    assert FlyabilitySpec.parse(CLASSIFIER) is CLASSIFIER
    assert FlyabilitySpec.parse(MODELS) == CLASSIFIER  # a path object is a folder


def test_canonical_names():
    assert [SPELLINGS[t].name for t in ("default", "model", "none")] == ["flat", "classifier", "none"]
    assert SPELLINGS[str(PD)].name == str(PD.resolve())


def test_default_is_the_rotor_predicate_everywhere():
    veto = dc.load_flyability()
    assert isinstance(veto, FlatFlyability)
    assert veto == FlatFlyability(EncounterConfig(), margin_fraction=0.0)
    assert dc.load_flyability("default") is veto is dc.load_flyability("flat")
    assert RminFitness().flyability == FLAT  # "default", parsed once when the fitness is made
    assert dc.load_flyability("none") is None


@pytest.mark.parametrize("path", ["training/models/agent_run.json",
                                  "training/runs/agent-flatness-seed0/run.json"])
def test_training_hash_is_what_committed_runs_recorded(path):
    run = _committed(path)
    spec = FlyabilitySpec.parse(run["flyability"])
    assert spec.sha256() == run["provenance"]["flyability_sha256"]
    assert fitness_provenance(RminFitness(flyability=run["flyability"]))["flyability_sha256"] \
        == run["provenance"]["flyability_sha256"]


def test_campaign_hashes_are_what_the_committed_report_recorded():
    report = _committed("training/campaign/report.json")
    spec = FlyabilitySpec.parse(report["campaign"]["config"]["flyability"])
    assert spec.strategy_sha256() == report["campaign"]["provenance"]["flyability_sha256"]


@pytest.mark.parametrize("folder", [MODELS, PD])
def test_classifier_hashes_are_of_the_files_read(folder):
    spec = FlyabilitySpec.parse(str(folder))
    sidecars = {s: json.loads((folder / f"flyability_{s}.json").read_text()) for s in ("dc", "sc")}
    assert spec.strategy_sha256() == {s: m["model_sha256"] for s, m in sidecars.items()}
    assert {p.name for p in spec.files()} == {f"flyability_{s}.json" for s in ("dc", "sc")} | {
        m["model_file"] for m in sidecars.values()}
    assert FlyabilitySpec.parse("none").strategy_sha256() == {"dc": None, "sc": None}
    assert FLAT.files() == ()
    # the training hash: one SHA-256 over "name:sha256" lines of sidecar then model, dc then sc
    lines = "".join(f"{p.name}:{hashlib.sha256(p.read_bytes()).hexdigest()}\n" for p in spec.files())
    assert spec.sha256() == hashlib.sha256(lines.encode()).hexdigest()


def test_a_copied_folder_hashes_alike_and_an_edit_changes_it(tmp_path):
    copy = tmp_path / "models"
    shutil.copytree(MODELS, copy)
    spec = FlyabilitySpec.parse(str(copy))
    assert spec != CLASSIFIER and spec.name == str(copy.resolve())
    assert spec.sha256() == CLASSIFIER.sha256()
    (copy / "flyability_dc.json").write_text((copy / "flyability_dc.json").read_text() + " ")
    assert spec.sha256() != CLASSIFIER.sha256()


@pytest.mark.parametrize("text,needle", [
    ("bogus", "does not exist"), ("", "is not allowed"), (None, "is not allowed"),
    ("Default", "does not exist"), ("FILE", "is a file"), ("EMPTY", "has no flyability_dc.json"),
])
def test_bad_specs_are_one_line_naming_the_allowed_values(tmp_path, text, needle):
    (tmp_path / "afile").write_text("x")
    (tmp_path / "empty").mkdir()
    text = {"FILE": str(tmp_path / "afile"), "EMPTY": str(tmp_path / "empty")}.get(text, text)
    with pytest.raises(ModelFileError) as info:
        FlyabilitySpec.parse(text, setting="campaign.flyability")
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith("campaign.flyability=") and needle in msg, msg
    for name in ("default", "flat", "classifier", "model", "none", "models folder"):
        assert name in msg, msg


def test_a_spec_is_checked_when_built():
    with pytest.raises(ValueError, match="kind='svm'"):
        FlyabilitySpec(kind="svm")
    with pytest.raises(ValueError, match="models_dir"):
        FlyabilitySpec(kind="models")
