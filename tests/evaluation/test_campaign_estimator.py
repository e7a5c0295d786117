"""The ``estimator`` campaign factor (issue 17, item 1): validated, recorded, digest-neutral."""

from __future__ import annotations

import dataclasses

import pytest
import tomllib

from drake_ca.core.config import EncounterConfig
from drake_ca.core.paths import REPO_ROOT
from drake_ca.evaluation.campaign.config import config_from_dict, load_campaign_config
from drake_ca.evaluation.campaign.sampler import encounter_spec
from drake_ca.sim.campaign_rows import RESULT_COLUMNS

COMMITTED_DIGEST = "e3673ce2f238917a9bb4d88938fcaf1676ac887f83c3139d7791a0ea264fd0bd"
"""training/campaign/campaign.toml's digest since it states ``schema_version = 2`` (every setting
digested: the protocol's factors (coordination, its levels, climb band, sensor range), the peer's
controller, the vehicles (vehicle_a, vehicle_b, vehicle_range, vehicle_sensor), the speed order and the
alert confirmation's report count, at their defaults, are in it
too; version 1 below leaves them out)."""
V1_DIGEST = "4a8f633291917b2be2e12607c41294a9d64cf27418f389d4402272d96d6bd2d3"
"""The same file without that line, read as version 1: its digest before the migration."""
RUN_DIGEST = "511bc04fa5263c6feaa8b1368c4ba493c6f2afdd6bc1852f604d613fcf255691"
"""The version-1 file as it ran (before the line naming the model it measured,
``training/models/lateral/agent_best.json``, the committed default then): what its report.json
records."""


def _committed_text() -> str:
    return (REPO_ROOT / "training/campaign/campaign.toml").read_text()


def _version_1(text: str) -> str:
    assert "schema_version = 2" in text
    return "\n".join(line for line in text.splitlines() if not line.startswith("schema_version = 2"))


def test_the_committed_campaign_is_version_2_and_its_version_1_text_keeps_the_run_digest():
    config = load_campaign_config(REPO_ROOT / "training/campaign/campaign.toml")
    assert config.schema_version == 2 and config.nominal.estimator == "none"
    assert config.digest() == COMMITTED_DIGEST
    old = config_from_dict(tomllib.loads(_version_1(_committed_text())))
    assert old.schema_version == 1 and old.digest() == V1_DIGEST
    assert old.cases() == config.cases() and old.nominal == config.nominal  # the same settings
    unnamed = _version_1(_committed_text()).replace('model = "training/models/lateral/agent_best.json"', '# model = ""')
    assert config_from_dict(tomllib.loads(unnamed)).digest() == RUN_DIGEST


def test_a_non_default_estimator_changes_the_digest():
    raw = {"sweep": [{"name": "s", "samples": 2}]}
    plain = config_from_dict(raw)
    predicted = config_from_dict({**raw, "nominal": {"estimator": "predict"}})
    explicit = config_from_dict({**raw, "nominal": {"estimator": "none"}})
    assert explicit.digest() == plain.digest() != predicted.digest()


@pytest.mark.parametrize("where", ["nominal", "vary"])
def test_an_unknown_estimator_is_a_one_line_error(where):
    raw = {"sweep": [{"name": "s", "samples": 2}]}
    if where == "nominal":
        raw["nominal"] = {"estimator": "ekf"}
        match = r"^campaign config: nominal\.estimator='ekf' is not allowed; use one of none, "
    else:
        raw["sweep"][0]["vary"] = {"estimator": ["none", "ekf"]}
        match = r"^campaign config: sweep 's'\.estimator='ekf' is not allowed; use one of none, "
    with pytest.raises(ValueError, match=match) as info:
        config_from_dict(raw)
    assert "\n" not in str(info.value)


def test_the_estimator_reaches_both_observation_models_and_the_row():
    assert RESULT_COLUMNS["estimator"] == "string"
    config = config_from_dict({"nominal": {"latency_s": 0.2, "detection": "fixed"},
                               "sweep": [{"name": "s", "samples": 2,
                                          "vary": {"estimator": ["none", "kalman"]}}]})
    for case in config.cases():
        spec = encounter_spec(config, case, 0, EncounterConfig(), None, None, policy="model")
        want = case.factors.estimator
        assert spec.estimator == want
        assert spec.observation_a.estimator == spec.observation_b.estimator == want
        assert spec.columns()["estimator"] == want
    # the two cases differ in nothing but the estimator (and the case name and seeds)
    a, b = (encounter_spec(config, c, 0, EncounterConfig(), None, None, policy="model")
            for c in config.cases())
    unseeded = lambda o: dataclasses.replace(  # noqa: E731 (the seeds, identities and phases are the case's)
        o, sensor=dataclasses.replace(o.sensor, seed=0), protocol=dataclasses.replace(o.protocol, identity=0, id_phase_s=0.0))
    assert dataclasses.replace(unseeded(a.observation_a), estimator="kalman") == unseeded(b.observation_a)
