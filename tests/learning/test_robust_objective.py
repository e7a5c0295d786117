"""The robust training objective (objective = "r_req"): each scenario's range against an
independent dense scan, the aggregation over draws (every draw, a quantile, the exclusions),
common random numbers, a short training run, and one-line errors for every new setting.

The scan is independent of the bisection and of the objective's aggregation: it evaluates the
true separation on a 0.01 m grid of ranges with 20,001 time samples (the separation itself is
checked against closed-form kinematics in tests/core/test_required_range.py) and rebuilds the
per-angle range from the draws' ranges by hand (time to go + latency + sensor period, times the
cruise closing speed, at least the floor)."""

import json
from dataclasses import replace

import numpy as np
import pytest

import drake_ca.core.required_range as rr
from drake_ca.cli.main import main
from drake_ca.core.encounter import general_encounter
from drake_ca.core.errors import InputError
from drake_ca.core.network import NetworkBatch, load_network
from drake_ca.core.network_io import encounter_config_from_document
from drake_ca.core.paths import MODELS_DIR
from drake_ca.learning.agent_config import AgentConfig, load_agent_config, load_sensor_model
from drake_ca.learning.robust_fitness import RreqFitness
from tests.cli.test_validation import assert_one_line, run
from tests.legacy_vc import legacy_vc

SENSOR = rr.SensorModel(draws=3, seed=4)
ANGLES = (60.0, 120.0, 180.0)


@pytest.fixture(scope="module")
def vertical():
    genome, doc = load_network(MODELS_DIR / "agent_best.json")
    return genome, encounter_config_from_document(doc)


def _separation(genome, cfg, angle, ranges, j):
    """The true separation of draw j of SENSOR at every range of ``ranges``, from the draws'
    definition, with 4,000 time samples over 3x the closest approach."""
    miss, speeds, noise, heading = rr._draws(SENSOR, cfg.collision_distance_m)
    n = ranges.size
    e = general_encounter(np.full(n, angle), ranges, speed_a_m_s=speeds[j, 0], speed_b_m_s=speeds[j, 1],
                          miss_distance_m=abs(miss[j]), miss_side=-1.0 if miss[j] < 0 else 1.0)
    psi = np.full(n, heading[j])
    enc = e.turned(psi)
    d, coherent, _ = rr.true_min_separation(enc, np.tile(noise[j], (n, 1)), NetworkBatch([genome]), cfg, SENSOR,
                                            samples=4000)
    return d, coherent, float(np.linalg.norm(e.v_b[0] - e.v_a[0]))


@pytest.mark.slow
def test_each_scenarios_range_and_the_objective_match_an_independent_dense_scan(vertical):
    genome, cfg = vertical
    fit = RreqFitness(encounter=cfg, sensor=SENSOR, angles_deg=ANGLES, tolerance_m=0.005, samples=4000)
    d_req, v = cfg.required_separation_m, cfg.speed_m_s
    grid = np.arange(cfg.collision_distance_m, 20.0, 0.01)
    expected = []
    for angle in ANGLES:
        per_draw = []
        for j in range(SENSOR.draws):
            d, coherent, closing = _separation(genome, cfg, angle, grid, j)
            safe = d >= d_req
            assert safe[-1] and coherent.all()  # from 60 deg to head-on these draws are saved and coherent
            first = grid[np.flatnonzero(safe)[0]]
            assert safe[grid >= first].all()  # monotone on the grid: the bisection's assumption holds
            per_draw.append(first / closing)
        nominal = 2.0 * v * np.sin(np.radians(angle) / 2.0)
        floor = d_req + cfg.separation_margin_m
        expected.append(max(floor, (max(per_draw) + SENSOR.latency_s + SENSOR.sensor_period_s) * nominal))
    got = fit.robust_ranges(genome)
    # grid step 0.01 m + bisection tolerance 0.005 m, scaled by nominal / draw closing speed (< 1.7)
    np.testing.assert_allclose(got, expected, atol=0.03)
    assert fit([genome])[0] == pytest.approx(max(got), abs=1e-9)  # mean_range_weight 0: the worst angle


def test_draws_are_common_random_numbers_and_the_value_does_not_depend_on_the_batch(vertical):
    genome, cfg = vertical
    fit = RreqFitness(encounter=cfg, sensor=replace(SENSOR, draws=2), angles_deg=(30.0, 180.0), mean_range_weight=0.03)
    alone = fit([genome])
    assert np.array_equal(fit([genome, genome]), np.concatenate([alone, alone]))
    assert np.array_equal(fit([genome]), alone)  # the same draws on every call: deterministic
    other = RreqFitness(encounter=cfg, sensor=replace(SENSOR, draws=2, seed=5), angles_deg=(30.0, 180.0),
                        mean_range_weight=0.03)
    assert other([genome])[0] != alone[0]  # the seed, not the call, picks the draws


def test_a_quantile_keeps_fewer_draws_and_sensor_noise_costs_range(vertical):
    genome, cfg = vertical
    every = RreqFitness(encounter=cfg, sensor=replace(SENSOR, draws=8), angles_deg=(90.0,))
    half = replace(every, quantile=0.5)
    clean = replace(every, sensor=replace(SENSOR, draws=8, position_noise_std_m=0.0, velocity_noise_std_m_s=0.0))
    noisy = replace(every, sensor=replace(SENSOR, draws=8, position_noise_std_m=1.0, velocity_noise_std_m_s=0.5))
    assert half.robust_ranges(genome)[0] < every.robust_ranges(genome)[0]
    assert clean.robust_ranges(genome)[0] < noisy.robust_ranges(genome)[0]


def test_a_draw_that_a_maneuver_does_not_save_counts_as_the_largest_range_tried():
    """Exclusions by hand: an incoherent draw and one no view reads as a conflict are left out;
    a draw with a maneuver that no range saves counts as the upper end."""
    from drake_ca.learning.robust_fitness import robust_range_m

    cfg = legacy_vc(vertical_profile="step")
    draws = rr.DrawRanges(range_m=np.array([[5.0, 6.0, 7.0, 8.0]]), saved=np.array([[True, True, False, False]]),
                          coherent=np.array([[True, False, True, True]]),
                          active_at_max=np.array([[True, True, False, True]]),
                          closing_m_s=np.full((1, 4), 10.0), upper_m=np.full((1, 4), 30.0))
    sensor = rr.SensorModel(latency_s=0.0, sensor_period_s=0.0)
    nominal = 2.0 * cfg.speed_m_s * np.sin(np.radians(90.0) / 2.0)
    got = robust_range_m(draws, np.array([90.0]), cfg, sensor, quantile=1.0)
    assert got[0] == pytest.approx(30.0 / 10.0 * nominal)  # draw 3: maneuvered, never saved
    # Draws 0 and 3 are kept; the quantile never rounds down ('higher'): of two, any quantile is the larger.
    assert robust_range_m(draws, np.array([90.0]), cfg, sensor, quantile=0.01)[0] == pytest.approx(got[0])
    draws = replace(draws, saved=np.array([[True, True, False, True]]))
    got = robust_range_m(draws, np.array([90.0]), cfg, sensor, quantile=1.0)
    assert got[0] == pytest.approx(8.0 / 10.0 * nominal)  # draw 3 saved at 8 m


def test_a_short_training_run_on_the_robust_objective(tmp_path, repo_root):
    toml = tmp_path / "robust.toml"
    toml.write_text((repo_root / "training/agent_robust.toml").read_text()
                    .replace("draws = 10", "draws = 1"))
    out = tmp_path / "run"
    assert main(["train", "--config", str(toml), "--out", str(out), "--population", "4", "--generations", "1",
                 "--seed", "0", "--json", "--no-progress"]) == 0
    run = json.loads((out / "run.json").read_text())
    assert run["objective"] == "r_req" and run["provenance"]["fitness_version"] == 1
    best = json.loads((out / "best.json").read_text())
    assert best["maneuver"]["maneuver_family"] == "vc" and 1.6 < run["fitness"] < 30.0


def test_the_committed_robust_toml_is_the_vertical_one_with_the_robust_objective(repo_root):
    robust = load_agent_config(repo_root / "training/agent_robust.toml")
    assert (robust.objective, robust.r_req_quantile) == ("r_req", 1.0)
    assert replace(robust, objective="r_star") == load_agent_config(repo_root / "training/agent_vertical.toml")
    assert load_sensor_model(repo_root / "training/agent_robust.toml") == rr.SensorModel(draws=10)
    assert load_sensor_model(repo_root / "training/agent_vertical.toml") is None


@pytest.mark.parametrize("kwargs,message", [
    ({"objective": "robust"}, "objective='robust' is not allowed; use one of r_star, r_req"),
    ({"r_req_quantile": 0.0}, "r_req_quantile=0 is outside the allowed range (0, 1]"),
    ({"r_req_quantile": 1.5}, "r_req_quantile=1.5 is outside the allowed range (0, 1]"),
])
def test_bad_objective_settings_are_one_line_errors(kwargs, message):
    with pytest.raises(InputError) as err:
        AgentConfig(**kwargs)
    assert message in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("table,message", [
    ("wind = 1", "[sensor] 'wind' is not a setting of SensorModel"),
    ("draws = 2.5", "[sensor] draws=2.5 is not an integer"),
    ("draws = 0", "draws=0 is outside the allowed range [1, 100000]"),
    ('latency_s = "fast"', "[sensor] latency_s='fast' must be a number"),
    ("position_noise_std_m = -1", "position_noise_std_m=-1 is outside the allowed range [0, 100]"),
])
def test_bad_sensor_tables_are_one_line_errors_on_the_cli(tmp_path, capsys, table, message):
    toml = tmp_path / "bad.toml"
    toml.write_text(f'objective = "r_req"\n[encounter]\nmaneuver_family = "vc"\n[sensor]\n{table}\n')
    code, _, err = run(capsys, ["train", "--config", toml, "--out", tmp_path / "o", "--json"])
    assert_one_line(code, err, message)
    assert not (tmp_path / "o").exists()  # validated before any work


def test_the_robust_objective_refuses_the_lateral_family(tmp_path, capsys):
    toml = tmp_path / "lateral.toml"
    toml.write_text('objective = "r_req"\n')
    code, _, err = run(capsys, ["train", "--config", toml, "--out", tmp_path / "o", "--json"])
    assert_one_line(code, err, "objective='r_req' needs maneuver_family='vc'")


def test_the_committed_model_is_the_full_push_at_every_draw_of_the_robust_objective(vertical, repo_root):
    """docs/training.md, "Measured": the committed network pushes the full 5 g at every draw of
    training/agent_robust.toml, so its robust value is that of a constant 5 g push (which the
    robust training run also reaches): 13.525132176 m."""
    from drake_ca.core.vertical.plan import VerticalManeuverBatch
    from drake_ca.learning.robust_fitness import robust_range_m

    genome, cfg = vertical
    sensor = load_sensor_model(repo_root / "training/agent_robust.toml")
    fit = RreqFitness(encounter=cfg, sensor=sensor, mean_range_weight=0.03)
    push = rr.draw_ranges(VerticalManeuverBatch([5.0], config=cfg), fit.angles_deg, config=cfg, sensor=sensor,
                          tolerance_m=fit.tolerance_m, r_max_m=fit.r_max_m, samples=fit.samples,
                          max_time_to_go_s=fit.max_time_to_go_s)
    constant = robust_range_m(push, np.asarray(fit.angles_deg), cfg, sensor, quantile=1.0)
    np.testing.assert_array_equal(fit.robust_ranges(genome), constant)
    assert fit([genome])[0] == pytest.approx(13.525132176, abs=1e-9)
