"""The traffic campaign (issue 26): settings checked before any flight, rows that count the conflict
pairs an independent recomputation finds, the same draws in every case, resume, and the report's
intervals and closed-form conflict rate."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.stats import chi2

from drake_ca.cli.main import main
from drake_ca.core.errors import InputError
from drake_ca.core.traffic import closest_approaches, conflict_rate_per_uav_hz, random_traffic
from drake_ca.evaluation.campaign.runner import read_results
from drake_ca.evaluation.campaign.stats import poisson_rate
from drake_ca.evaluation.campaign.traffic import TRAFFIC_COLUMNS, run_traffic_campaign
from drake_ca.evaluation.campaign.traffic_config import traffic_config_from_dict
from drake_ca.evaluation.campaign.traffic_report import write_traffic_report

SMALL = {"name": "small", "seed": 12,  # a seed whose flights hold a counted conflict pair at each density
         "uavs": 5, "flight_time_s": 5.0, "densities_per_km2": [200.0, 400.0],
         "chunk_size": 1,
         "case": [{"name": "model", "driver": "model", "samples": 1},
                  {"name": "mixed", "driver": "model", "samples": 1, "straight_share": 0.2}]}


def _config(**over):
    raw = json.loads(json.dumps(SMALL))
    raw.update(over)
    return traffic_config_from_dict(raw)


@pytest.mark.parametrize(("change", "needle"), [
    ({"densities_per_km2": [5000.0]}, "traffic_campaign.densities_per_km2=5000"),
    ({"densities_per_km2": []}, "traffic_campaign.densities_per_km2=[]"),
    ({"densities_per_km2": [-1.0]}, "traffic_campaign.densities_per_km2"),
    ({"uavs": 1}, "traffic_campaign.uavs=1"),
    ({"uavs": 65}, "traffic_campaign.uavs=65"),
    ({"flight_time_s": 0.0}, "traffic_campaign.flight_time_s=0"),
    ({"bogus": 1}, "traffic_campaign.bogus is not a setting"),
    ({"case": [{"name": "a", "driver": "ufo"}]}, "traffic_campaign.case[0].driver='ufo'"),
    ({"case": [{"name": "a", "straight_share": 1.0}]}, "straight_share=1 leaves no equipped UAV"),
    ({"case": [{"name": "a", "samples": [1, 2, 3]}]}, "samples has 3 entries"),
    ({"case": [{"name": "a"}, {"name": "a"}]}, "case names repeat"),
    ({"model": "no/such/file.json"}, "traffic_campaign.model='no/such/file.json' is not a file"),
    ({"case": [{"name": "a", "protocol": "tcas"}]}, "traffic_campaign.case[0].protocol='tcas'"),
    ({"case": [{"name": "a", "driver": "orca", "protocol": "hedge"}]}, "allowed with driver = \"model\" only"),
    ({"case": [{"name": "a", "latency_s": 6.0}]}, "traffic_campaign.case[0].latency_s=6"),
    ({"case": [{"name": "a", "position_noise_std_m": -0.1}]}, "traffic_campaign.case[0].position_noise_std_m=-0.1"),
    ({"case": [{"name": "a", "velocity_noise_std_m_s": "0.1"}]}, "traffic_campaign.case[0].velocity_noise_std_m_s"),
    ({"case": [{"name": "a", "estimator": "ukf"}]}, "traffic_campaign.case[0].estimator='ukf'"),
    ({"case": [{"name": "a", "driver": "orca", "latency_s": 0.05}]}, "latency_s is allowed with driver = \"model\" only"),
])
def test_bad_settings_name_the_setting(change, needle):
    with pytest.raises(InputError, match=None) as err:
        _config(**change)
    assert needle in str(err.value)
    assert "\n" not in str(err.value)


def test_bad_config_exits_2_with_one_line_before_any_flight(tmp_path, capsys):
    bad = tmp_path / "t.toml"
    bad.write_text('[traffic_campaign]\nuavs = 8\nflight_time_s = 12.0\ndensities_per_km2 = [900.0]\n'
                   '[[traffic_campaign.case]]\nname = "m"\n')
    assert main(["campaign", "--config", str(bad), "--out", str(tmp_path / "out"), "--json"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "densities_per_km2=900" in err
    assert not (tmp_path / "out").exists()


def test_conflict_rate_closed_form_matches_a_monte_carlo_of_straight_lines():
    # independent: one ownship at the origin among peers uniform in a disc, every course uniform;
    # a peer is a conflict when its straight relative track comes within d in [0, T]
    rng = np.random.default_rng(0)
    d, v, t, radius, m = 1.42, 16.67, 2.0, 80.0, 2_000_000
    r = radius * np.sqrt(rng.uniform(size=m))
    a = rng.uniform(0, 2 * math.pi, m)
    p = np.stack([r * np.cos(a), r * np.sin(a)], axis=1)
    c = rng.uniform(0, 2 * math.pi, m)
    w = v * np.stack([np.cos(c), np.sin(c)], axis=1) - np.array([v, 0.0])
    tc = np.clip(-np.einsum("ij,ij->i", p, w) / np.einsum("ij,ij->i", w, w), 0.0, t)
    miss = np.linalg.norm(p + w * tc[:, None], axis=1)
    hits = int(np.sum((miss < d) & (r > d)))  # about 12,000: a 0.9 % standard error
    density_per_m2 = m / (math.pi * radius**2)
    measured = hits / (density_per_m2 * t)  # conflicts per second at 1 UAV per m^2
    expected = conflict_rate_per_uav_hz(1e6, collision_distance_m=d, speed_m_s=v)
    assert measured == pytest.approx(expected, rel=0.03)


def test_poisson_interval_is_garwoods():
    # independent: Garwood's interval from the chi-square quantiles, and 0 events -> -ln(0.025)
    r = poisson_rate(0, 2.0)
    assert r["ci95"][0] == 0.0 and r["ci95"][1] == pytest.approx(-math.log(0.025) / 2.0, rel=1e-12)
    r = poisson_rate(4, 10.0)
    assert r["ci95"] == pytest.approx([chi2.ppf(0.025, 8) / 20.0, chi2.ppf(0.975, 10) / 20.0])


@pytest.mark.slow  # four Drake flights: about 2 s
def test_rows_count_the_conflict_pairs_of_the_draw_in_every_case_and_resume_adds_nothing(tmp_path):
    config = _config()
    out = tmp_path / "run"
    summary = run_traffic_campaign(config, out, in_process=True, progress=False)
    assert summary["flights"] == 4
    rows = read_results(out, columns=TRAFFIC_COLUMNS).to_pylist()
    by = {(r["family"], r["density_per_km2"]): r for r in rows}
    for density in config.densities_per_km2:
        model, mixed = by[("model", density)], by[("mixed", density)]
        assert model["scenario_seed"] == mixed["scenario_seed"]  # the same draw in both cases
        assert (model["straight_uavs"], mixed["straight_uavs"]) == (0, 1)
        # the conflict pairs, recomputed from the draw's straight lines
        sc = random_traffic(5, density_per_km2=density, flight_time_s=5.0, seed=model["scenario_seed"],
                            speed_m_s=16.67, collision_distance_m=1.42)
        pairs, _, miss = closest_approaches(sc)
        start = np.linalg.norm(sc.positions[pairs[:, 0]] - sc.positions[pairs[:, 1]], axis=1)
        conflict = miss < 1.42
        counted = int(np.sum(conflict & (start > model["detection_range_m"])))
        assert model["conflict_pairs"] == counted >= 1
        assert model["conflict_pairs"] + model["inside_range_conflict_pairs"] == int(np.sum(conflict))
        assert len(json.loads(model["conflict_separations_m"])) == model["conflict_pairs"]
    again = run_traffic_campaign(config, out, resume=True, in_process=True, progress=False)
    assert again["flights"] == 0
    assert json.dumps(read_results(out, columns=TRAFFIC_COLUMNS).to_pylist()) == json.dumps(rows)
    report = write_traffic_report(out)
    doc = json.loads(open(report["report"]).read())
    assert [c["case"] for c in doc["cases"]] == ["model@200", "model@400", "mixed@200", "mixed@400"]
    with pytest.raises(ValueError, match="already holds a campaign"):
        run_traffic_campaign(config, out, in_process=True, progress=False)


def test_a_case_protocol_sets_its_range_and_leaves_other_digests_alone():
    from drake_ca.evaluation.campaign.traffic import detection_range_of
    from drake_ca.evaluation.required_range import load_required_range

    config = _config(case=[{"name": "h", "protocol": "hedge"}, {"name": "l"}, {"name": "o", "driver": "orca"}])
    assert [c.protocol for c in config.cases()][::2] == ["hedge", "levels", "none"]
    any_peer = load_required_range(config.model_path, peers="any")
    assert detection_range_of(config, "hedge") == max(any_peer.r_req_nominal_m) > detection_range_of(config, "levels")
    # a file without the key keeps its digest (a running campaign of it resumes)
    assert "protocol" not in _config().to_dict()["cases_in_file"][0]


def test_the_readme_random_traffic_line_is_the_committed_reports():
    """The README's random-traffic figures at 300 UAVs per km^2 (with every UAV cooperating the
    levels at scale, the levels detecting at 18 m, ORCA on the same draws and the hedge with the
    threats after the first; with a straight UAV the levels and the hedge with the threats after
    the first; with the nominal sensor the levels at 18 m) are the committed reports' counts, and each printed interval is scipy's exact
    Clopper-Pearson of them (an independent recomputation)."""
    from pathlib import Path

    from scipy.stats import binomtest

    root = Path(__file__).resolve().parents[2]
    readme = " ".join((root / "README.md").read_text().split())
    cases = {}
    for folder in ("campaign_traffic", "campaign_traffic_hedge", "campaign_traffic_threats",
                   "campaign_traffic_nominal", "campaign_traffic_validation",
                   "campaign_traffic_plans", "campaign_traffic_targets",
                   "campaign_traffic_returns", "campaign_traffic_between"):  # the last: the levels as committed
        report = json.loads((root / "training" / folder / "report.json").read_text())
        cases.update({c["case"]: c["p_collision_per_conflict_pair"] for c in report["cases"]})
    for case in ("levels@300", "model_10pct_straight@300", "hedge_traffic@300",
                 "hedge_traffic_10pct_straight@300"):
        p = cases[case]
        ci = binomtest(p["k"], p["n"]).proportion_ci(confidence_level=0.95, method="exact")
        assert f"{p['k']} in {p['n']} [{ci.low:.3f}, {ci.high:.3f}]" in readme, case
    assert f"ORCA on the same draws {cases['orca@300']['k']} in {cases['orca@300']['n']}" in readme
    wider = json.loads((root / "training" / "campaign_traffic_range18" / "report.json").read_text())
    p = next(c for c in wider["cases"] if c["case"] == "levels@300")
    assert p["detection_range_m"] == 18.0
    p = p["p_collision_per_conflict_pair"]
    ci = binomtest(p["k"], p["n"]).proportion_ci(confidence_level=0.95, method="exact")
    assert f"at 18 m {p['k']} in {p['n']} [{ci.low:.3f}, {ci.high:.3f}]" in readme
    highs_wider = ci.high
    sensed = json.loads((root / "training" / "campaign_traffic_sensor" / "report.json").read_text())
    p = next(c for c in sensed["cases"] if c["case"] == "levels_sensor@300")
    assert p["detection_range_m"] == 18.0 and p["protocol"] == "levels"
    assert p["sensor"] == {"position_noise_std_m": 0.1, "velocity_noise_std_m_s": 0.1, "latency_s": 0.05,
                           "estimator": "predict"}
    p = p["p_collision_per_conflict_pair"]
    ci = binomtest(p["k"], p["n"]).proportion_ci(confidence_level=0.95, method="exact")
    assert f"With a sensor of 0.1 m, 0.1 m/s and 50 ms (every UAV cooperating, the levels at 18 m): " \
           f"{p['k']} in {p['n']} [{ci.low:.3f}, {ci.high:.3f}]" in readme
    # the README says the cooperating traffic's <= 1e-3 is not met: true while both upper bounds exceed it
    highs = [binomtest(cases[c]["k"], cases[c]["n"]).proportion_ci(confidence_level=0.95, method="exact").high
             for c in ("levels@300", "hedge_traffic@300")]
    assert "the <= 1e-3 target is not met" in readme and min(highs + [highs_wider]) > 1e-3


@pytest.mark.slow  # two 5-UAV flights with a sampled sensor: about 10 s
def test_a_case_sensor_is_flown_recorded_in_every_row_and_reported(tmp_path):
    sensor = {"position_noise_std_m": 0.1, "velocity_noise_std_m_s": 0.1, "latency_s": 0.05, "estimator": "predict"}
    config = _config(densities_per_km2=[400.0], case=[{"name": "s", "samples": 1, **sensor}, {"name": "p", "samples": 1}])
    assert "latency_s" not in config.to_dict()["cases_in_file"][1]  # a file without the keys keeps its digest
    out = tmp_path / "run"
    run_traffic_campaign(config, out, in_process=True, progress=False)
    rows = {r["family"]: r for r in read_results(out, columns=TRAFFIC_COLUMNS).to_pylist()}
    assert {k: rows["s"][k] for k in sensor} == sensor
    assert (rows["p"]["latency_s"], rows["p"]["estimator"]) == (0.0, "none")
    assert rows["s"]["scenario_seed"] == rows["p"]["scenario_seed"]  # the same draw, sensed two ways
    doc = json.loads(open(write_traffic_report(out)["report"]).read())
    assert doc["cases"][0]["sensor"] == sensor
    assert "σp 0.1 m, σv 0.1 m/s, 50 ms, predict" in (out / "report.md").read_text()
