"""Traffic flown with a sampled sensor (``fly_traffic(sensor=...)``): the levels on the exact
3-UAV circle, the case docs/traffic.md ("The levels with a sampled sensor") measures."""

import json

import pytest

from drake_ca.core.errors import InputError
from drake_ca.core.sensing import ProtocolConfig, SensorConfig
from drake_ca.core.traffic import circle
from drake_ca.evaluation.generalisation import load_policy
from drake_ca.evaluation.traffic import fly_traffic

R_REQ_M = 13.6707  # the model file's largest R_req


@pytest.fixture(scope="module")
def model():
    batch, _, _, config, _ = load_policy(None)
    return batch, config


def _fly(model, sensor, estimator="none"):
    batch, config = model
    scenario = circle(3, 60.0, speed_m_s=config.speed_m_s, collision_distance_m=config.collision_distance_m)
    return fly_traffic(scenario, policy=batch, config=config, detection_range_m=R_REQ_M,
                       protocol=ProtocolConfig(levels=True), sensor=sensor, estimator=estimator)


def test_the_perfect_sensor_flies_the_circle_clear_and_any_noise_breaks_its_tie(model):
    """Perfect sensing (the witness): every UAV takes a level, clear at 1.874 m. The exact circle's
    pairs all meet at one instant, and the levels' order breaks that tie from bit-equal views:
    1e-12 m/s of velocity noise is enough for two UAVs to take the same level (the known failure)."""
    r = _fly(model, None)
    assert all(role is not None for role in r.roles.values())
    assert not r.collisions and abs(r.min_separation_m - 1.874) < 5e-4
    assert _fly(model, SensorConfig(velocity_noise_std_m_s=1e-12, seed=1)).collisions


def test_latency_breaks_the_levels_order_on_the_exact_circle(model):
    """The known failure: with 50 ms of latency each UAV ranks the cluster from its own current
    state and its peers' 50 ms old ones, so on the exact circle (every pair meeting at one instant)
    two UAVs take the same level; extrapolating the reports over the latency (``predict``) clears it
    at n = 3 (not at larger n: docs/traffic.md)."""
    late = SensorConfig(latency_s=0.05)
    assert _fly(model, late).collisions
    fixed = _fly(model, late, "predict")
    assert not fixed.collisions and fixed.min_separation_m > 1.42


def test_a_sensor_of_the_wrong_type_is_one_line(model):
    with pytest.raises(InputError, match="sensor="):
        _fly(model, {"latency_s": 0.05})


def test_the_cli_flies_a_sampled_sensor_and_records_it(capsys):
    from drake_ca.cli.main import main

    assert main(["traffic", "--scenario", "circle", "--uavs", "3", "--levels", "--latency", "0.05",
                 "--estimator", "predict", "--no-progress", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["sensor"] == {"position_noise_std_m": 0.0, "velocity_noise_std_m_s": 0.0, "latency_s": 0.05,
                             "estimator": "predict", "seed": 0}
    assert out["collision_count"] == 0 and abs(out["min_separation_m"] - 1.836) < 5e-4  # as fly_traffic's above


@pytest.mark.parametrize(("flags", "needle"), [
    (["--latency", "7"], "--latency=7 is outside the allowed range [0, 5]"),
    (["--estimator", "ukf"], "--estimator='ukf' is not allowed"),
    (["--velocity-noise", "-1"], "--velocity-noise=-1 is outside the allowed range"),
    (["--driver", "orca", "--latency", "0.05"], "allowed with --driver model only"),
])
def test_bad_sensor_flags_are_one_line_and_exit_2(flags, needle, capsys):
    from drake_ca.cli.main import main

    assert main(["traffic", "--scenario", "circle", "--uavs", "3", "--json", *flags]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1
