"""The monitor's hold option: a held offset is kept until the peer is estimated clear
horizontally. Sample 637 of the committed vertical campaign's nominal case (0.55 deg) collides
with the committed settings and with ``monitor_until_clear_m = 1`` (the climber returns to
cruise altitude while the peer is still within d_col), and not with ``monitor_hold_clear_m = 1``."""

import pytest

from drake_ca.core.sensing import MonitorConfig
from tests.sim.test_monitor_until_clear import _fly


@pytest.mark.slow
def test_a_near_parallel_collision_that_watching_leaves_is_avoided_by_holding_until_clear():
    spec, committed = _fly(637)
    assert spec.angle_deg < 1.0 and committed["collided"]  # as in training/campaign_vertical
    assert _fly(637, monitor_until_clear_m=1.0)[1]["collided"]
    _, held = _fly(637, monitor_hold_clear_m=1.0)
    assert not held["collided"] and held["min_separation_m"] >= 1.42
    # an extension is a hold, not an escape: the escape budget is untouched
    assert held["monitor_actions_a"] + held["monitor_actions_b"] <= committed["monitor_actions_a"] + committed[
        "monitor_actions_b"]


def test_the_hold_option_is_bounded():
    with pytest.raises(ValueError, match=r"monitor_hold_clear_m=-1 is outside the allowed range \[0, 100\]"):
        MonitorConfig(hold_clear_m=-1.0)
