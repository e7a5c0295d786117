"""A random-traffic flight under the nominal sensor: the levels' tests of vertical states at the
perfect-sensing thresholds (0.1 m, 0.1 m/s, one std of that sensor: the protocol without its
noise allowance) collide, and at 5 sigma
(:class:`drake_ca.systems.level_escape.CruiseTolerance`, which ``fly_traffic`` sets from its
sensor) the flight is clear (docs/traffic.md, "The levels with a sampled sensor")."""

import pytest

import drake_ca.core.sensing as sensing
from drake_ca.core.sensing import SensorConfig
from drake_ca.evaluation.campaign.traffic import TrafficTask, detection_range_of, flight_row
from drake_ca.evaluation.campaign.traffic_config import load_traffic_config
from drake_ca.evaluation.generalisation import load_policy

CONFIG = "training/campaign_traffic_range18/config.toml"
FLIGHT = 29  # one conflict pair; with the perfect-sensing thresholds it passes at 0.475 m
NOMINAL = SensorConfig(position_noise_std_m=0.1, velocity_noise_std_m_s=0.1, latency_s=0.05, seed=29_000)


def _row(monkeypatch):
    import drake_ca.evaluation.campaign.traffic as campaign

    fly = campaign.fly_traffic
    monkeypatch.setattr(campaign, "fly_traffic", lambda *a, **k: fly(*a, **{**k, "sensor": NOMINAL, "estimator": "predict"}))
    config = load_traffic_config(CONFIG)
    batch, _, _, enc, _ = load_policy(config.model_path)
    case = next(c for c in config.cases() if c.density_per_km2 == 300.0)
    task = TrafficTask(policy=batch, config=enc, detection_range_m=detection_range_of(config), uavs=config.uavs,
                       flight_time_s=config.flight_time_s, straight_uavs=0, case=case, samples=(),
                       campaign_seed=config.seed)
    return flight_row(task, FLIGHT, config.scenario_seed(300.0, FLIGHT))


@pytest.mark.slow  # two 10-UAV flights checked at every 10 ms report: about 30 s
def test_the_levels_tolerate_the_nominal_sensor_only_at_five_sigma(monkeypatch):
    row = _row(monkeypatch)
    assert row["conflict_pairs"] == 1 and row["conflict_collisions"] == 0
    assert row["min_conflict_separation_m"] > 6.0  # as with perfect sensing (7.01 m)
    with monkeypatch.context() as m:
        m.setattr(sensing, "levels_for_sensor", lambda protocol, *_: protocol)  # the protocol without the allowance
        exact = _row(m)
    assert exact["conflict_collisions"] == 1 and exact["min_conflict_separation_m"] < 1.42
