"""The hedge's resolution of a peer that moves vertically before any protocol push could show
(:func:`drake_ca.core.vertical.monitor_rule.resolve_hedge`, its module docstring).

Hand-made world: the own UAV level at 10 m on x = 16.67 t (a one-segment straight plan), the peer
head-on 20 m ahead, the decision at 1.0 s, the reaction 0.1 s, 50 ms latency: a report at
t = 1.08 s is of the state at 1.03 s, before the earliest push (1.1 s).
"""

import numpy as np
import pytest

from drake_ca.core.config import VerticalEncounterConfig
from drake_ca.core.vertical.escape import N_COEF, VERTICAL_SPEED_THRESHOLD_M_S
from drake_ca.core.vertical.monitor_rule import MonitorState, resolve_hedge

CFG = VerticalEncounterConfig()
V = 16.67
LEVELS = {"top": 5.0, "bottom": 1.8, "middle": 3.4}


def _state(hedge: int) -> MonitorState:
    breaks = np.array([0.0, 10.0])
    c = np.zeros((1, N_COEF, 3))
    c[0, 0] = (0.0, 0.0, 10.0)
    c[0, 1, 0] = V * 10.0  # x = V t over the normalised segment
    return MonitorState(breaks, c, grace_s=0.0, confirm_s=np.nan, hedge_pending=hedge)


def _resolve(t: float, vz: float, hedge: int = -1):
    own_p = np.array([V * t, 0.0])
    return resolve_hedge(_state(hedge), 1.0, t=t, p_line=np.array([0.0, 0.0]), v_line=np.array([V, 0.0]),
                         p_oth=np.array([own_p[0] + 20.0, 0.0, 10.0]), v_oth=np.array([-V, 0.0, vz]),
                         own_p=own_p, own_v=np.array([V, 0.0]), config=CFG, levels=LEVELS,
                         agreed_roles=False, latency_s=0.05, altitude_m=10.0, climb_band_m=20.0)


@pytest.mark.parametrize(("vz", "sense"), [(1.0, -1), (3.0, -1), (20.0, -1), (-1.0, 1), (-3.0, 1)])
def test_a_peer_moving_vertically_before_any_push_is_answered_by_the_other_sense(vz, sense):
    """A climber's climb goes on (a twin that decided a tick earlier has only begun its push), so
    the own UAV descends from it; from a descender it climbs. The rule reads only the sign."""
    action = _resolve(1.08, vz)
    assert action is not None and action.record["strategy"] == "unexplained"
    assert action.record["role"] == sense and action.state.hedge_pending == 0


@pytest.mark.parametrize("hedge", [1, 2, -1])
def test_every_level_descends_from_a_twin_that_climbed_first(hedge):
    """A twin at the top that decided 20 ms earlier shows +1 m/s at the own first report: the own
    UAV, whatever its level, goes down (climbing, it would chase a climber at 5 g)."""
    action = _resolve(1.08, 1.0, hedge=hedge)
    assert action.record["role"] == -1


def test_a_still_peer_or_a_push_in_time_is_not_unexplained():
    # below the threshold before the push: no resolution yet (the candidates are not apart)
    assert _resolve(1.08, 0.9 * VERTICAL_SPEED_THRESHOLD_M_S) is None
    # after the earliest push a climb rate is the levels' business, not unexplained
    late = _resolve(1.30, 3.0)
    assert late is None or late.record is None or late.record["strategy"] == "resolve"
