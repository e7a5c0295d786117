"""The decision's alert confirmation: a conflict predicted on N consecutive checks, or a collision on
one (ProtocolConfig.alert_reports)."""

from __future__ import annotations

import numpy as np
import pytest

from drake_ca.core.config import VerticalEncounterConfig
from drake_ca.core.errors import InputError
from drake_ca.core.sensing import MonitorConfig, ObservationModel, ProtocolConfig, SensorConfig
from drake_ca.core.vertical.plan import VerticalManeuverBatch
from drake_ca.systems.decision import DecisionSystem
from drake_ca.systems.trajectory import straight_plan

V = 16.67
CONFIG = VerticalEncounterConfig(altitude_band_m=8.0)  # d_col 1.42 m, conflict distance 1.92 m
IN_CONFLICT = (np.array([40.0, 1.7]), np.array([-V, 0.0]))  # misses by 1.7 m, in the margin: a conflict, 40 m away
FAR_CONFLICT = (np.array([60.0, 1.7]), np.array([-V, 0.0]))  # the same line, beyond a 50 m range
COLLISION = (np.array([40.0, 0.0]), np.array([-V, 0.0]))  # head-on: a predicted collision
MISS = (np.array([40.0, 8.0]), np.array([-V, 0.0]))  # misses by 8 m: no conflict


def _system(trigger: str = "external", reports: int = 3):
    plan = straight_plan(np.zeros(2), np.array([V, 0.0]))
    system = DecisionSystem(nominal_plan=plan, detection_range_m=50.0, policy=VerticalManeuverBatch([1.0]),
                            config=CONFIG, trigger=trigger, altitude_m=10.0)
    context = system.CreateDefaultContext()
    own = np.zeros(12)
    own[2], own[6] = 10.0, V
    system.GetInputPort("own_state").FixValue(context, own)
    system.GetInputPort("identities").FixValue(context, (None,))
    system.SetEncounter(context, nominal_plan=plan, detection_range_m=50.0,
                        protocol=ProtocolConfig(alert_reports=reports))
    return system, context


def _checks(system, context, tracks) -> int | None:
    """Run one check per track in ``tracks``; the 1-based check at which the system decided."""
    for k, track in enumerate(tracks, start=1):
        system.GetInputPort("tracks").FixValue(context, (track,))
        system.ExecuteForcedEvents(context)
        if system.get_record(context) is not None:
            return k
    return None


@pytest.mark.parametrize("reports", [1, 2, 3, 5])
def test_a_conflict_in_range_is_decided_on_its_nth_consecutive_check(reports):
    system, context = _system(reports=reports)
    assert _checks(system, context, [IN_CONFLICT] * 8) == reports


def test_the_checks_before_the_range_count_so_the_crossing_is_not_delayed():
    # two checks beyond the range that predict the conflict, then the first check in range decides
    system, context = _system(reports=3)
    assert _checks(system, context, [FAR_CONFLICT, FAR_CONFLICT, IN_CONFLICT]) == 3
    system, context = _system(reports=3)
    assert _checks(system, context, [FAR_CONFLICT] * 6) is None  # never in range: never decided


def test_a_check_without_a_conflict_or_without_a_track_starts_the_count_again():
    system, context = _system(reports=3)
    assert _checks(system, context, [IN_CONFLICT, IN_CONFLICT, MISS, IN_CONFLICT, IN_CONFLICT, IN_CONFLICT]) == 6
    system, context = _system(reports=3)
    assert _checks(system, context, [IN_CONFLICT, IN_CONFLICT, None, IN_CONFLICT, IN_CONFLICT]) is None


def test_a_predicted_collision_is_decided_at_once():
    system, context = _system(reports=3)
    assert _checks(system, context, [COLLISION]) == 1
    system, context = _system(reports=3)
    assert _checks(system, context, [MISS, IN_CONFLICT, COLLISION]) == 3  # not counted: the collision itself
    assert system.get_record(context).separation_m == pytest.approx(40.0)


def test_a_new_encounter_starts_from_no_count():
    system, context = _system(reports=3)
    assert _checks(system, context, [IN_CONFLICT, IN_CONFLICT]) is None
    plan = straight_plan(np.zeros(2), np.array([V, 0.0]))
    system.SetEncounter(context, nominal_plan=plan, detection_range_m=50.0, protocol=ProtocolConfig(alert_reports=3))
    assert _checks(system, context, [IN_CONFLICT, IN_CONFLICT, IN_CONFLICT]) == 3


def test_one_report_is_the_decision_as_without_the_setting():
    system, context = _system(reports=1)
    plain, plain_context = _system(reports=1)
    plan = straight_plan(np.zeros(2), np.array([V, 0.0]))
    plain.SetEncounter(plain_context, nominal_plan=plan, detection_range_m=50.0)  # the default protocol
    assert _checks(system, context, [MISS, IN_CONFLICT]) == _checks(plain, plain_context, [MISS, IN_CONFLICT]) == 2
    assert system.get_record(context) == plain.get_record(plain_context)


def test_bad_alert_reports_are_one_line_errors():
    for bad in (0, 21, 2.0, True, "3"):
        with pytest.raises(InputError, match=r"^alert_reports=.* \[1, 20\]$"):
            ProtocolConfig(alert_reports=bad)
    with pytest.raises(InputError, match="^alert_reports=3 needs a noisy sensor or the monitor"):
        ObservationModel(protocol=ProtocolConfig(alert_reports=3))
    ObservationModel(protocol=ProtocolConfig(alert_reports=3), sensor=SensorConfig(position_noise_std_m=0.1))
    ObservationModel(protocol=ProtocolConfig(alert_reports=3), monitor=MonitorConfig())
    with pytest.raises(ValueError, match="needs the decision trigger 'periodic' or 'external'"):
        _system(trigger="witness", reports=3)
