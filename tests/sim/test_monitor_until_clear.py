"""The monitor's near-parallel option: keep watching while the peer is still close (its
predicted closest approach is noise there). Sample 1336 of the committed vertical campaign's
nominal case (0.50 deg, closing 0.14 m/s) collides with the committed settings and not with it."""

import dataclasses

import pytest

from drake_ca.core.paths import REPO_ROOT
from drake_ca.core.sensing import MonitorConfig
from drake_ca.evaluation.campaign.config import (
    load_campaign_config,
    model_encounter_config,
    required_range_of,
)
from drake_ca.evaluation.campaign.sampler import encounter_spec
from drake_ca.sim.campaign import fly_encounter
from drake_ca.sim.campaign_rows import CampaignSettings, result_row


def _fly(i=1336, *, window=None, **observation):
    """Fly sample ``i`` of the committed campaign's nominal case: ``(spec, result row)``. The
    monitor's near-parallel options are off (the previous campaign's settings) unless
    ``observation`` sets them on both UAVs' observation models; ``window`` is the flight's
    ``max_time_to_closest_s`` (None: the previous campaign's start, capped at the horizon).
    Sample i is drawn unmirrored (``world_mirror`` off), as in the campaigns before it."""
    monitor = {"until_clear_m": 0.0, "hold_clear_m": 0.0, "early_vz_m_s": 0.0, "confirm_role": False,
               **{k.removeprefix("monitor_"): v for k, v in observation.items()}}
    cfg = load_campaign_config(REPO_ROOT / "training/campaign_vertical/config.toml")
    enc = model_encounter_config(cfg)
    case = next(c for c in cfg.cases() if c.name == "nominal")
    # the samples as drawn before the campaign mirrored half of them (world_mirror): the
    # sample numbers in these tests are that campaign's
    case = dataclasses.replace(case, factors=dataclasses.replace(case.factors, world_mirror=False))
    spec = encounter_spec(cfg, case, i, enc, None, None, policy="model", required_range=required_range_of(cfg))
    obs = {}
    for k in "ab":
        o = getattr(spec, f"observation_{k}")
        obs[k] = dataclasses.replace(o, monitor=dataclasses.replace(o.monitor, **monitor))
    spec = dataclasses.replace(spec, observation_a=obs["a"], observation_b=obs["b"])
    settings = CampaignSettings(policy="model", config=enc, controller="flatness", model_path=str(cfg.model_path),
                                sensor_period_s=cfg.sensor_period_s, lead_time_s=cfg.lead_time_s, accuracy=cfg.accuracy,
                                max_time_to_closest_s=window)
    return spec, result_row(spec, fly_encounter(spec, settings))


@pytest.mark.slow
def test_a_near_parallel_collision_of_the_campaign_is_avoided_when_the_monitor_keeps_watching():
    spec, committed = _fly()
    assert spec.angle_deg < 1.0 and committed["collided"]  # as in training/campaign_vertical
    _, watched = _fly(monitor_until_clear_m=1.0)
    assert not watched["collided"] and watched["min_separation_m"] >= 1.42
    assert watched["monitor_actions_a"] + watched["monitor_actions_b"] >= 1


def test_the_option_is_bounded():
    with pytest.raises(ValueError, match=r"monitor_until_clear_m=-1 is outside the allowed range \[0, 100\]"):
        MonitorConfig(until_clear_m=-1.0)
