"""The monitor's role confirmation (``monitor_confirm_role``): the decision is taken again at
the last report before its push, with the peer's mean reported velocity since the decision.
Sample 2784 of the vertical campaign's nominal case (74 deg, a course at the course rule's
0/360 deg wrap; both UAVs climb) collides with the hold and the early trigger alone and not
with the confirmation: one UAV's second reading, over about 9 reports, takes the other role."""

import pytest

from drake_ca.core.errors import InputError
from drake_ca.core.sensing import MonitorConfig
from tests.sim.test_monitor_until_clear import _fly

WITH = {"window": 600.0, "monitor_hold_clear_m": 1.0, "monitor_early_vz_m_s": 0.5}


@pytest.mark.slow
def test_incoherent_roles_at_the_course_wrap_are_confirmed_away_before_the_push():
    spec, alone = _fly(2784, **WITH)
    assert alone["collided"] and alone["role_a"] == alone["role_b"]
    _, confirmed = _fly(2784, monitor_confirm_role=True, **WITH)
    assert not confirmed["collided"] and confirmed["min_separation_m"] >= 1.42
    assert confirmed["role_a"] != confirmed["role_b"]  # the recorded decision is the confirmed one
    # the confirmed UAV decides again within the reaction time of its first decision
    assert abs(confirmed["time_s_a"] - confirmed["time_s_b"]) < 0.1 + 0.02


@pytest.mark.slow
def test_a_coherent_encounter_is_flown_unchanged_by_the_confirmation():
    _, alone = _fly(5, **WITH)
    _, confirmed = _fly(5, monitor_confirm_role=True, **WITH)
    for key in ("role_a", "role_b", "time_s_a", "time_s_b", "collided"):
        assert confirmed[key] == alone[key], key
    # the extra reports are extra integrator steps: the flight agrees to the integrator accuracy
    assert confirmed["min_separation_m"] == pytest.approx(alone["min_separation_m"], abs=5e-3)


def test_the_confirmation_option_is_a_boolean():
    with pytest.raises(InputError, match="monitor_confirm_role='yes' is not allowed; use true or false"):
        MonitorConfig(confirm_role="yes")
