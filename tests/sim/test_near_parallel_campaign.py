"""Near parallel in the committed vertical campaign (training/campaign_vertical): sample 3928 of
the nominal case (0.20 deg, closing 0.06 m/s) collided in the previous campaign, whose flights
started at the horizon cap, inside the conflict distance, and whose monitor let the climber
return before the UAVs passed. With the committed settings (every flight starts before the
detection range is crossed, the horizon counts to the entry, the monitor holds the offset until
the peer is clear) it does not. Sample 887 (0.057 deg, closing 0.017 m/s) still collides: its
hold would have to last minutes beyond the sensor's range (docs/safety.md)."""

import pytest

from drake_ca.core.paths import REPO_ROOT
from drake_ca.evaluation.campaign.config import load_campaign_config
from tests.sim.test_monitor_until_clear import _fly

CFG = load_campaign_config(REPO_ROOT / "training/campaign_vertical/config.toml")
COMMITTED = {"window": CFG.max_time_to_closest_s, "monitor_hold_clear_m": CFG.nominal.monitor.hold_clear_m,
             "monitor_early_vz_m_s": CFG.nominal.monitor.early_vz_m_s}


def test_the_committed_campaign_starts_every_flight_before_the_range_crossing_and_holds():
    assert COMMITTED == {"window": 600.0, "monitor_hold_clear_m": 1.0, "monitor_early_vz_m_s": 0.5}


@pytest.mark.slow
def test_a_near_parallel_collision_of_the_previous_campaign_is_avoided_with_the_committed_settings():
    spec, before = _fly(3928)
    assert spec.angle_deg < 0.25 and before["collided"]
    _, now = _fly(3928, **COMMITTED)
    assert not now["collided"] and now["min_separation_m"] >= 1.42
    assert now["sim_time_s"] > 20.0  # it starts before the range crossing: the approach takes that long


@pytest.mark.slow
def test_the_slowest_near_parallel_encounter_still_collides():
    spec, now = _fly(887, **COMMITTED)
    assert spec.angle_deg < 0.06 and now["collided"]
