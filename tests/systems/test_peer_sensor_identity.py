"""The Basic ID messages a PeerSensor hears, before and during the flight (its module docstring).

Expected values by hand: two UAVs 100 m apart closing head-on at 2 x 16.67 m/s; a peer's
messages every 3 s from its phase, heard within the broadcast range.
"""

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from drake_ca.core.sensing import SensorConfig
from drake_ca.systems.peer_sensor import PeerSensor

V = 16.67


def _identity_at(t: float, *, gap_m: float, sensor: SensorConfig, phase_s: float):
    """The identity the sensor shows at its first tick, at time ``t`` (UAVs ``gap_m`` apart)."""
    builder = DiagramBuilder()
    ps = builder.AddSystem(PeerSensor(num_peers=1))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    context.SetTime(t)
    sub = ps.GetMyContextFromRoot(context)
    own, peer = np.zeros(12), np.zeros(12)
    own[6], peer[0], peer[6] = V, gap_m, -V
    ps.get_input_port(0).FixValue(sub, own)
    ps.get_input_port(1).FixValue(sub, peer)
    ps.SetSensor(sub, sensor, broadcasts=[(7, phase_s)])
    return ps.GetOutputPort("identities").Eval(sub)[0]


def test_a_message_sent_before_the_flight_is_heard_at_its_first_tick():
    # the message of -0.5 s: the UAVs were 100 + 33.34 x 0.5 = 116.7 m apart, inside 300 m
    assert _identity_at(0.0, gap_m=100.0, sensor=SensorConfig(), phase_s=2.5) == 7


def test_out_of_range_before_the_flight_is_not_heard_until_a_message_in_range():
    # 116.7 m at -0.5 s, farther before: nothing within 110 m before the flight
    sensor = SensorConfig(id_range_m=110.0)
    assert _identity_at(0.0, gap_m=100.0, sensor=sensor, phase_s=2.5) is None
    # within 117 m the -0.5 s message is heard
    assert _identity_at(0.0, gap_m=100.0, sensor=SensorConfig(id_range_m=117.0), phase_s=2.5) == 7


def test_every_message_lost_is_not_heard():
    sensor = SensorConfig(id_dropout_probability=1.0)
    assert _identity_at(0.0, gap_m=100.0, sensor=sensor, phase_s=2.5) is None


@pytest.mark.parametrize("gap_m", [100.0, 250.0])
def test_the_messages_heard_before_are_those_in_range_on_the_straight_lines(gap_m):
    """Range at the message times -0.5, -3.5, ... s: gap + 33.34 x 0.5, + 33.34 x 3.5, ...; the
    first in range is heard. A 300 m range: 250 m + 16.7 m (at -0.5 s) is inside it."""
    assert _identity_at(0.0, gap_m=gap_m, sensor=SensorConfig(), phase_s=2.5) == 7
    # 250 + 16.67 = 266.7 > 260: none before the flight within 260 m
    expected = 7 if gap_m + 2 * V * 0.5 <= 260.0 else None
    assert _identity_at(0.0, gap_m=gap_m, sensor=SensorConfig(id_range_m=260.0), phase_s=2.5) == expected
