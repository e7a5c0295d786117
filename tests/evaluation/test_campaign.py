"""Monte Carlo campaigns: config validation, sampler, runner on a LocalCluster, resume, report."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import binomtest

from drake_ca.cli.main import main
from drake_ca.core.config import EncounterConfig
from drake_ca.core.encounter import general_encounter, predict_collision, standard_encounter
from drake_ca.evaluation.campaign.config import config_from_dict, load_campaign_config
from drake_ca.evaluation.campaign.report import clopper_pearson, proportion, write_report
from drake_ca.evaluation.campaign.runner import RUN_DEPENDENT, read_results, run_campaign
from drake_ca.evaluation.campaign.sampler import draw_geometry
from drake_ca.sim.campaign_rows import (
    RESULT_COLUMNS,
    CampaignSettings,
    CampaignTask,
    EncounterOutcome,
    EncounterSpec,
    UavDecision,
    check_row,
    result_row,
)


def _rows(out) -> list[dict]:
    table = read_results(out).drop(list(RUN_DEPENDENT))
    return sorted(table.to_pylist(), key=lambda r: (r["case"], r["policy"], r["sample"]))


def _same(a: list[dict], b: list[dict]) -> bool:
    def eq(x, y):
        return x == y or (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y))

    return len(a) == len(b) and all(all(eq(r[k], s[k]) for k in r) for r, s in zip(a, b, strict=True))


@pytest.fixture(scope="module")
def reference(tiny_campaign):
    """The tiny campaign on a one-worker LocalCluster (tests/conftest.py)."""
    return tiny_campaign


# -- config -------------------------------------------------------------------------------

BAD = [
    ("[campaign]\nseeed = 1\n", "campaign.seeed"),
    ("[nominal]\nposition_noise_std_m = -0.1\n", "nominal.position_noise_std_m"),
    ("[sampler]\nspeed_m_s = [5.0, 30.0]\n", "sampler.speed_m_s"),
    ("[nominal]\npeer = \"hostile\"\n", "nominal.peer"),
    ("[campaign]\ncontroller = \"lqr\"\n", "campaign.controller"),
    ("[nominal]\npeer_controller = \"pd\"\n", "peer_controller"),  # a cooperating peer flies the case's
    ("[nominal]\npeer = \"orca\"\npeer_controller = \"lqr\"\n", "peer_controller"),
]


@pytest.mark.parametrize(("text", "name"), BAD)
def test_bad_config_is_one_line_exit_2_before_any_work(tmp_path, capsys, text, name):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text + '\n[[sweep]]\nname = "s"\nsamples = 3\n')
    out = tmp_path / "out"
    assert main(["campaign", "--config", str(cfg), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and name in err
    assert not out.exists()  # nothing was started


def test_a_peer_of_another_design_flies_its_own_controller():
    """``peer_controller``: the ORCA peer (UAV b) on pd while the model's UAV flies flatness; a
    cooperating peer ignores it (the same diagram as without)."""
    from drake_ca.core.orca_rule import OrcaConfig
    from drake_ca.sim.campaign import campaign_diagram

    kw = dict(policy="orca", model_path=None, controller="flatness", config=EncounterConfig(),
              orca=OrcaConfig(), sensor_period_s=0.01)
    _, h, *_ = campaign_diagram(peer="orca", peer_controller="pd", **kw)
    assert h.controllers == {"a": "flatness", "b": "pd"} and h.controller == "flatness"
    assert type(h.uav["b"].controller).__name__ == "PdController"
    assert type(h.uav["a"].controller).__name__ != "PdController"
    same = campaign_diagram(peer="cooperative", peer_controller="pd", **kw)
    assert same is campaign_diagram(peer="cooperative", **kw)
    assert same[1].controllers == {"a": "flatness", "b": "flatness"}


def test_bad_sweep_factor_and_policy(tmp_path):
    with pytest.raises(ValueError, match="unknown key sweep 's'.vary.sigma"):
        config_from_dict({"sweep": [{"name": "s", "samples": 2, "vary": {"sigma": [1.0]}}]})
    with pytest.raises(ValueError, match="policies"):
        config_from_dict({"sweep": [{"name": "s", "samples": 2, "policies": ["acas"]}]})


def test_a_campaign_reads_its_model_and_parses_its_flyability_spec_once(tmp_path, monkeypatch):
    """From its file to the rows: one parse of the network file, one of the flyability spec
    (``none`` at a fixed range flies nothing: the driver and the sampler run, no Drake)."""
    import json

    from drake_ca.core import network_io
    from drake_ca.core.paths import MODELS_DIR
    from drake_ca.flyability.spec import FlyabilitySpec

    model = tmp_path / "model.json"  # content of its own: the per-process cache has not seen it
    doc = json.loads((MODELS_DIR / "lateral" / "agent_best.json").read_text())
    model.write_text(json.dumps({**doc, "metadata": {"note": str(tmp_path)}}))
    cfg = tmp_path / "c.toml"
    cfg.write_text(f'[campaign]\nschema_version = 2\nmodel = "{model}"\n[nominal]\ndetection = "fixed"\n'
                   '[[sweep]]\nname = "s"\nsamples = 3\npolicies = ["none"]\n')
    parses = []
    original = FlyabilitySpec.parse.__func__
    monkeypatch.setattr(FlyabilitySpec, "parse", classmethod(lambda c, *a, **k: parses.append(a) or original(c, *a, **k)))
    before = network_io.STATS["parsed"]
    summary = run_campaign(load_campaign_config(cfg), tmp_path / "out", in_process=True, progress=False)
    assert summary["encounters"] == 3
    assert network_io.STATS["parsed"] == before + 1 and len(parses) == 1


def test_cases_are_the_product_of_vary_over_the_nominal():
    cfg = config_from_dict({"nominal": {"latency_s": 0.05},
                            "sweep": [{"name": "g", "samples": 2,
                                       "vary": {"position_noise_std_m": [0.0, 1.0], "range_multiple": [1.0, 2.0]}}]})
    cases = cfg.cases()
    assert [c.name for c in cases] == ["g,position_noise_std_m=0,range_multiple=1",
                                       "g,position_noise_std_m=0,range_multiple=2",
                                       "g,position_noise_std_m=1,range_multiple=1",
                                       "g,position_noise_std_m=1,range_multiple=2"]
    assert all(c.factors.sensor.latency_s == 0.05 for c in cases)
    assert cfg.cases(samples=7)[0].samples == 7


# -- sampler and geometry -----------------------------------------------------------------


def test_general_encounter_has_the_requested_miss_and_range():
    rng = np.random.default_rng(0)
    angle = rng.uniform(1.0, 180.0, 200)
    miss = rng.uniform(0.0, 4.0, 200)
    r = rng.uniform(5.0, 60.0, 200)
    enc = general_encounter(angle, r, speed_a_m_s=rng.uniform(10, 20, 200),
                            speed_b_m_s=rng.uniform(10, 20, 200), miss_distance_m=miss,
                            miss_side=rng.choice([-1.0, 1.0], 200))
    pred = predict_collision(enc, horizon_s=np.inf, collision_distance_m=1.42)
    np.testing.assert_allclose(pred.d_min_m, miss, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(enc.p_b - enc.p_a, axis=-1), np.maximum(r, miss), rtol=1e-12)
    std = standard_encounter(angle, r, speed_m_s=16.67)
    same = general_encounter(angle, r, speed_a_m_s=16.67, speed_b_m_s=16.67)
    np.testing.assert_allclose(same.p_b, std.p_b, atol=1e-9)


def test_sampler_draws_and_weights():
    cfg = config_from_dict({"sampler": {"near_miss_share": 0.3, "head_on_share": 0.5},
                            "nominal": {"speed_mismatch": True, "position_bias_std_m": 0.5},
                            "sweep": [{"name": "s", "samples": 2000}]})
    case = cfg.cases()[0]
    enc = EncounterConfig()
    d = [draw_geometry(cfg, case, i, enc) for i in range(2000)]
    angles = np.array([x["angle_deg"] for x in d])
    assert angles.min() > 0.0 and angles.max() <= 180.0
    miss = np.array([x["miss_distance_m"] for x in d])
    conflict = np.array([x["conflict"] for x in d])
    assert np.all(miss[conflict] < 1.42) and np.all((miss[~conflict] > 1.42) & (miss[~conflict] <= 3 * 1.42))
    assert abs(conflict.mean() - 0.7) < 0.04
    speeds = np.array([[x["speed_a_m_s"], x["speed_b_m_s"]] for x in d])
    assert speeds.min() >= 10.0 and speeds.max() <= 16.67
    w = np.array([x["weight"] for x in d])
    assert abs(w.mean() - 1.0) < 0.05  # E_q[p/q] = 1
    assert d[5] == draw_geometry(cfg, case, 5, enc)  # a pure function of (seed, case, index)
    assert d[0]["observation_a"].sensor.seed != d[0]["observation_b"].sensor.seed  # independent views
    assert d[0]["observation_a"].sensor.position_bias_m != d[1]["observation_a"].sensor.position_bias_m


def test_clopper_pearson_agrees_with_scipy():
    for k, n in ((0, 10), (0, 3000), (3, 40), (40, 40), (17, 1234)):
        ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
        assert clopper_pearson(k, n) == (ci.low, ci.high)
        p = proportion(np.arange(n) < k)
        assert p["k"] == k and p["ci95"] == [ci.low, ci.high]
    # two-sided 95 %: with no collision the upper end is 1 - 0.025^(1/n), <= 1e-3 from n = 3688
    assert proportion(np.zeros(3688, bool))["ci95"][1] <= 1e-3 < proportion(np.zeros(3687, bool))["ci95"][1]
    # weights: weighted proportion, Kish effective size
    hits = np.array([1, 0, 0, 0], bool)
    p = proportion(hits, np.array([2.0, 1.0, 1.0, 0.0]))
    assert p["p"] == pytest.approx(0.5) and p["n_eff"] == pytest.approx(16 / 6)


# -- worker side ----------------------------------------------------------------------------


def _spec(**kw) -> EncounterSpec:
    base = dict(case="t", sweep="t", policy="model", sample=0, seed="0:0:0", angle_deg=90.0,
                weight=1.0, conflict=True, miss_distance_m=0.0, miss_side=1.0, speed_a_m_s=16.67,
                speed_b_m_s=16.67, peer="cooperative", speed_mismatch=False,
                detection="range", range_multiple=math.nan, r_star_m=math.nan,
                detection_range_m=25.0)
    base.update(kw)
    return EncounterSpec(**base)


def test_reused_diagram_matches_simulate_and_is_built_once():
    from drake_ca.core.paths import MODELS_DIR
    from drake_ca.evaluation.generalisation import DEFAULT_POLICY
    from drake_ca.sim.campaign import STATS, fly_encounter
    from drake_ca.sim.simulation import simulate

    # the lateral (sc/dc) model: moved to models/lateral/ when the vertical model took the default
    lateral = MODELS_DIR / "lateral" / "agent_best.json"
    model = str(lateral if lateral.is_file() else DEFAULT_POLICY)
    settings = CampaignSettings(policy="model", model_path=model, controller="flatness")
    spec = _spec()
    built = STATS["diagrams_built"]
    first = result_row(spec, fly_encounter(spec, settings))
    other = fly_encounter(_spec(angle_deg=150.0, speed_b_m_s=12.0, miss_distance_m=0.7), settings)
    again = result_row(spec, fly_encounter(spec, settings))
    assert STATS["diagrams_built"] == built + 1
    assert {k: v for k, v in first.items() if k != "wall_time_s"} == {
        k: v for k, v in again.items() if k != "wall_time_s"}  # no memory of the run between
    assert other.min_separation_m != first["min_separation_m"]
    ref = simulate(angle_deg=90.0, range_m=25.0, policy=model, controller="flatness")
    # perfect sensing: the 100 Hz report at the range crossing is the witness' instant
    assert first["time_s_a"] == pytest.approx(ref.decisions["a"].time_s, abs=1e-4)
    assert first["strategy_a"] == ref.decisions["a"].strategy
    assert first["min_separation_m"] == pytest.approx(ref.min_separation_m, abs=0.02)
    assert first["coherent"] is True


# -- runner -------------------------------------------------------------------------------


@pytest.mark.slow
def test_tiny_campaign_identical_across_worker_counts(reference, tiny_config, tmp_path):
    out = tmp_path / "two"
    assert main(["campaign", "run", "--config", str(tiny_config), "--out", str(out),
                 "--dask-local", "2", "--json"]) == 0
    assert _same(_rows(out), _rows(reference))
    pids = set(read_results(out).column("worker_pid").to_pylist())
    assert len(pids) == 2
    rows = _rows(reference)
    assert {r["controller"] for r in rows} == {"flatness"}
    assert len({(r["case"], r["policy"], r["sample"]) for r in rows}) == len(rows)
    # a second run into the same folder refuses; --resume finds nothing to do
    assert main(["campaign", "--config", str(tiny_config), "--out", str(out)]) == 2
    summary = run_campaign(load_campaign_config(tiny_config), out, resume=True, workers=1, progress=False)
    assert summary["chunks"] == 0 and _same(_rows(out), _rows(reference))


def _driver(config, out, *extra) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "drake_ca.cli.main", "campaign", "--config", str(config),
                             "--out", str(out), "--json", *extra], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True)


def _wait_for_parts(out: Path, n: int, proc, timeout_s: float = 120.0) -> None:
    t0 = time.time()
    while len(list(out.rglob("part-*.parquet"))) < n:
        assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
        assert time.time() - t0 < timeout_s
        time.sleep(0.05)


@pytest.mark.slow
def test_resume_after_sigkill_loses_and_duplicates_nothing(reference, tiny_config, tmp_path):
    out = tmp_path / "killed"
    proc = _driver(tiny_config, out, "--workers", "1")
    _wait_for_parts(out, 2, proc)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    written = len(list(out.rglob("part-*.parquet")))
    assert 2 <= written < 14  # killed mid-campaign
    assert main(["campaign", "--config", str(tiny_config), "--out", str(out), "--resume",
                 "--workers", "1", "--json"]) == 0
    assert _same(_rows(out), _rows(reference))


@pytest.mark.slow
def test_killed_worker_has_its_tasks_retried(reference, tiny_config, tmp_path):
    import psutil

    out = tmp_path / "worker"
    proc = _driver(tiny_config, out, "--workers", "2")
    _wait_for_parts(out, 1, proc)
    workers = [p for p in psutil.Process(proc.pid).children(recursive=True)
               if "multiprocessing" in " ".join(p.cmdline()) and "resource_tracker" not in " ".join(p.cmdline())]
    assert workers
    workers[0].send_signal(signal.SIGKILL)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err.decode()[-2000:]
    assert _same(_rows(out), _rows(reference))


@pytest.mark.slow
def test_report_files_and_provenance(reference, tmp_path):
    summary = write_report(reference, report_dir=tmp_path)
    import json

    doc = json.loads(Path(summary["report"]).read_text())
    prov = doc["campaign"]["provenance"]
    assert prov["controller"] == "flatness" and len(prov["config_sha256"]) == 64 and prov["model_sha256"]
    assert (tmp_path / "report.md").read_text().count("| nominal |") == 2
    nominal = {g["policy"]: g for g in doc["groups"] if g["case"] == "nominal"}
    p = nominal["model"]["p_collision"]
    ci = binomtest(p["k"], p["n"]).proportion_ci(method="exact")
    assert p["ci95"] == [ci.low, ci.high]
    assert nominal["none"]["p_collision_conflicts"]["p"] == 1.0  # every conflict collides unmitigated
    assert nominal["none"]["p_collision_non_conflicts"]["p"] == 0.0
    assert "risk_ratio" in nominal["model"] and "incoherent_rate" in nominal["model"]
    assert any(Path(f).name == "model_vs_orca.png" for f in summary["figures"])
    assert main(["campaign", "report", str(tmp_path / "nowhere")]) == 2


# -- the typed worker contract ------------------------------------------------------------


def test_the_result_schema_is_stated_once_and_every_row_has_it():
    spec = _spec(offline_strategy="dc")
    outcome = EncounterOutcome(a=UavDecision(), b=UavDecision(), coherent=None, maneuvered=None,
                               min_separation_m=1.0, t_closest_s=2.0, collided=True,
                               max_tracking_error_a_m=0.0, max_tracking_error_b_m=0.0,
                               sim_time_s=0.0, controller="pd", wall_time_s=0.1, worker_pid=1)
    row = result_row(spec, outcome)
    assert list(row) == list(RESULT_COLUMNS)
    kinds = {"string": str, "float64": float, "int64": int, "bool": bool}
    for name, value in row.items():  # every value of the declared type (or None)
        assert value is None or type(value) is kinds[RESULT_COLUMNS[name]], (name, value)
    # written out independently: the columns a report reads, with their Arrow types
    expected = {"case": "string", "sample": "int64", "angle_deg": "float64", "conflict": "bool",
                "obs_seed_a": "int64", "decided_a": "bool", "strategy_b": "string",
                "role_a": "int64", "is_reference_b": "bool", "coherent": "bool",
                "collided": "bool", "controller": "string", "worker_pid": "int64"}
    assert {k: RESULT_COLUMNS[k] for k in expected} == expected
    # the committed files' order: 30 sampled (+ the two seeds) and 27 measured, then the columns
    # added after the first campaigns, each at the end: world heading, monitor, its margin,
    # monitor actions per UAV, the altitude band and the largest altitude excursion, the
    # monitor's hold distance, early-trigger speed and role confirmation, the world mirror
    assert len(RESULT_COLUMNS) == 83  # 68, the protocol's coordination, levels, sensor range, climb band, peer
    # controller, then the two vehicles, the pair's d_col, the peer airframe each UAV plans against and
    # the tables of the pair's range, whether each UAV sensed with its preset's noise, the speed order,
    # the alert confirmation's report count
    assert list(RESULT_COLUMNS)[57:] == ["world_heading_deg", "monitor", "monitor_margin_m",
                                         "monitor_actions_a", "monitor_actions_b", "altitude_band_m",
                                         "max_altitude_excursion_m", "monitor_hold_clear_m",
                                         "monitor_early_vz_m_s", "monitor_confirm_role", "world_mirror",
                                         "coordination", "hedge_push_g", "sensor_range_m", "middle_push_g",
                                         "climb_band_m", "peer_controller", "vehicle_a", "vehicle_b",
                                         "collision_distance_m", "peer_diameter_a_m", "peer_diameter_b_m",
                                         "vehicle_range", "vehicle_sensor", "speed_order_ratio",
                                         "alert_reports"]


def test_a_missing_or_unknown_column_is_an_error():
    spec = _spec()
    outcome = EncounterOutcome(a=UavDecision(), b=UavDecision(), coherent=None, maneuvered=None,
                               min_separation_m=1.0, t_closest_s=2.0, collided=True,
                               max_tracking_error_a_m=0.0, max_tracking_error_b_m=0.0,
                               sim_time_s=0.0, controller="pd", wall_time_s=0.1, worker_pid=1)
    row = result_row(spec, outcome)
    with pytest.raises(ValueError, match="missing columns \\['collided'\\]"):
        check_row({k: v for k, v in row.items() if k != "collided"})
    with pytest.raises(ValueError, match="unknown columns \\['surprise'\\]"):
        check_row(dict(row, surprise=1))
    with pytest.raises(TypeError):
        _spec(surprise=1)
    with pytest.raises(ValueError, match="peer='sideways'"):
        _spec(peer="sideways")
    with pytest.raises(ValueError, match="EncounterSpecs of policy 'none'"):
        CampaignTask(settings=CampaignSettings(policy="none"), specs=(spec,))
    with pytest.raises(ValueError, match="model_path"):
        CampaignSettings(policy="model")
    with pytest.raises(ValueError, match="sensor_period_s"):
        CampaignSettings(policy="none", sensor_period_s=0.5)
