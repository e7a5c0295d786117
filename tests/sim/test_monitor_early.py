"""The monitor's early option: a peer clearly moving the own plan's way (incoherent roles) is
acted on without the grace. Sample 7334 of the committed vertical campaign's nominal case
(30.9 deg, both descend, closest approach 0.48 s after the decision) still collides, but the
tie-break's loser reverses before the grace ends and the minimum separation grows."""

import pytest

from drake_ca.core.sensing import MonitorConfig
from tests.sim.test_monitor_until_clear import _fly


@pytest.mark.slow
def test_incoherent_roles_are_reversed_before_the_grace():
    _, committed = _fly(7334)
    assert committed["collided"] and committed["monitor_actions_a"] + committed["monitor_actions_b"] == 0
    _, early = _fly(7334, monitor_early_vz_m_s=0.5)
    assert early["monitor_actions_a"] + early["monitor_actions_b"] == 1
    assert early["min_separation_m"] >= committed["min_separation_m"] + 0.1


def test_the_early_option_is_bounded():
    with pytest.raises(ValueError, match=r"monitor_early_vz_m_s=11 is outside the allowed range \[0, 10\]"):
        MonitorConfig(early_vz_m_s=11.0)
