"""The hedge protocol's any-peer R_req tables (evaluation/required_range.py): what the model file
records, what it claims, and the one-line errors of bad tables."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from drake_ca.cli.main import main
from drake_ca.core.paths import MODELS_DIR
from drake_ca.evaluation.hedge_design import RARE, Protocol, case_times
from drake_ca.evaluation.required_range import (
    ANY_PEER,
    PROTOCOL_FIELDS,
    PROTOCOLS,
    SECTION_ANY_PEER,
    any_peer_table,
    load_required_range,
    protocol_required_range,
)


def test_the_committed_model_records_both_sources_and_the_peers_it_claims():
    doc = json.loads((MODELS_DIR / "agent_best.json").read_text())
    section = doc[SECTION_ANY_PEER]
    assert section["protocol"] == "hedge" and section["peers"] == list(ANY_PEER)
    for source in ("observed", "broadcast_id"):
        table = load_required_range(MODELS_DIR / "agent_best.json", peers="any", coordination=source)
        split = load_required_range(MODELS_DIR / "agent_best.json")
        # the hedge pays for safety against any peer: it needs more than the split's cooperative range
        assert np.all(table.r_req_nominal_m[3:] > split.r_req_nominal_m[3:])


def test_the_table_is_the_worst_case_of_the_timelines(tmp_path):
    path = shutil.copy(MODELS_DIR / "agent_best.json", tmp_path / "m.json")
    res = protocol_required_range(path, angles_deg=[90.0, 180.0])
    from drake_ca.evaluation.generalisation import load_policy

    _, _, _, config, _ = load_policy(path)
    kinds = {"observed": Protocol(kind="three_level", source="observed", lower_g=1.8, middle_g=3.4),
             "broadcast_id": Protocol(kind="two_level", source="broadcast_id", lower_g=2.5)}
    for source, table in res["tables"].items():
        assert res["settings"][source] == {k: float(getattr(PROTOCOLS[source], k)) for k in PROTOCOL_FIELDS}
        times = case_times(kinds[source], [90.0, 180.0], config=config, band_m=(8.0, 20.0))
        worst = np.max([t for name, t in times.items() if name not in RARE], axis=0)
        assert table.time_to_go_s == pytest.approx(worst + 0.05 + 0.01, abs=1e-12)
        # R_req = time to go x the nominal closing speed 2 V sin(theta / 2), by hand
        assert table.r_req_nominal_m == pytest.approx(table.time_to_go_s * 2 * 16.67 * np.sin(np.radians([45.0, 90.0])))


def test_a_table_without_the_peers_it_claims_is_refused():
    doc = json.loads((MODELS_DIR / "agent_best.json").read_text())
    section = dict(doc[SECTION_ANY_PEER])
    section["peers"] = ["cooperative", "straight"]
    with pytest.raises(ValueError, match=r"^required_range_any_peer.peers does not claim orca"):
        any_peer_table(section, "observed")
    with pytest.raises(ValueError, match=r"^coordination='radio' is not allowed; use one of observed, broadcast_id$"):
        any_peer_table(doc[SECTION_ANY_PEER], "radio")


def test_a_case_whose_protocol_is_not_the_tables_is_refused_with_one_line(capsys):
    from drake_ca.core.paths import REPO_ROOT

    text = (REPO_ROOT / "training/campaign_protocol/config.toml").read_text()
    bad = tmp_text = text.replace('{ coordination = "broadcast_id", hedge_push_g = 2.5 }',
                                  '{ coordination = "broadcast_id", hedge_push_g = 2.0 }', 1)
    assert bad != text
    import pathlib
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        cfg = pathlib.Path(tmp) / "c.toml"
        cfg.write_text(tmp_text)
        assert main(["campaign", "--config", str(cfg), "--out", str(pathlib.Path(tmp) / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "hedge_push_g=2.0 is not allowed; the model file's broadcast_id table holds on" in err[0]


def test_protocol_settings_are_one_line_errors():
    from drake_ca.core.sensing import ObservationModel, ProtocolConfig

    with pytest.raises(ValueError, match=r"^coordination='radio' is not allowed; use one of observed, broadcast_id$"):
        ProtocolConfig(coordination="radio")
    with pytest.raises(ValueError, match=r"^hedge_push_g=2.5 needs the monitor"):
        ObservationModel(protocol=ProtocolConfig(hedge_push_g=2.5))
