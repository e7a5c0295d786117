"""The threats after the first (:mod:`drake_ca.core.vertical.other_threats`; docs/traffic.md,
"A second threat").

Hand-made world: the own UAV level at 10 m on x = 16.67 t from t = 0, a peer head-on 20 m ahead
(the closest approach at 0.6 s, horizontal miss 0), its vertical state given per test. The
expected values come from closed-form kinematics, not from the code: after the 0.1 s reaction a
0.9 g descent loses 0.5 x 8.83 x 0.5^2 = 1.10 m by the closest approach; a 5 g climb's push is
cut at 0.216 s so that its braking (5 g / 6) stops it inside the 8 m band
(24.5 t^2 + (49 t)^2 / 16.35 <= 8), which puts it at 13.8 m at the closest approach. The peer
moves at its constant estimated climb rate.
"""

import numpy as np
import pytest

from drake_ca.core.config import VerticalEncounterConfig
from drake_ca.core.errors import InputError
from drake_ca.core.sensing import MonitorConfig, ProtocolConfig
from drake_ca.core.vertical.escape import MAX_ESCAPES, N_COEF, evaluate
from drake_ca.core.vertical.monitor_rule import MonitorState, line_plan
from drake_ca.core.vertical.other_threats import (
    check_other,
    displaced,
    escape_away,
    first_sight,
    order_sense,
)

CFG = VerticalEncounterConfig()
V = 16.67
ALT = 10.0
T_CPA = 20.0 / (2 * V)
P_LINE, V_LINE = np.zeros(2), np.array([V, 0.0])
CLEAR = CFG.collision_distance_m + 0.3  # d_col + the traffic monitor's margin
DISP = 1.0  # the traffic campaign's displaced_m


def _own(z: float = ALT, vz: float = 0.0, t: float = 0.0) -> np.ndarray:
    s = np.zeros(12)
    s[0], s[2], s[6], s[8] = V * t, z, V, vz
    return s


def _peer(z: float, vz: float, t: float = 0.0):
    return np.array([20.0 - V * t, 0.0, z]), np.array([-V, 0.0, vz])


def _away(z_peer: float, vz_peer: float, t: float = 0.0, plan=None, own=None):
    p_line = P_LINE + V_LINE * t
    plan = line_plan(t, p_line, V_LINE, ALT) if plan is None else plan
    p_oth, v_oth = _peer(z_peer, vz_peer, t)
    return escape_away(t, *plan, own_state=_own(t=t) if own is None else own, p_line=p_line, v_line=V_LINE,
                       p_oth=p_oth, v_oth=v_oth, config=CFG, altitude_m=ALT, clear_m=CLEAR, displaced_m=DISP)


def _z_at_cpa(away) -> float:
    esc, c, _ = away
    return float(evaluate(esc.breaks_s, c, [T_CPA])[0, 2])


def test_a_level_peer_at_the_own_altitude_is_a_tie_and_the_pair_role_rule_decides():
    # the course rule: the own course 0 deg, the peer's 180 deg, so the peer is the upper and the own
    # UAV descends (to 8.9 m); turned round (the own course 180 deg, the peer's 0 deg) it climbs
    away = _away(ALT, 0.0)
    assert away is not None and away[2]["role"] == -1 and away[2]["strategy"] == "escape"
    assert _z_at_cpa(away) == pytest.approx(ALT - 1.10, abs=0.01)
    p_oth, v_oth = _peer(ALT, 0.0)
    own = _own()
    own[6], v_oth[0] = -V, V  # the own UAV flying -x from the origin, the peer +x from 20 m
    assert order_sense(0.0, T_CPA, own, p_oth, v_oth, CFG, DISP) == 1
    assert order_sense(0.0, T_CPA, _own(), *_peer(ALT, 0.0), CFG, DISP) == -1


def test_a_peer_predicted_below_is_climbed_over():
    # 2 m above at -6 m/s: 8.4 m at the closest approach, 1.6 m below the level own UAV (a conflict)
    away = _away(ALT + 2.0, -6.0)
    assert away is not None and away[2]["role"] == 1
    assert _z_at_cpa(away) - (ALT + 2.0 - 6.0 * T_CPA) == pytest.approx(13.8 - 8.4, abs=0.05)


def test_a_peer_predicted_above_is_descended_from():
    # 1 m below at +4 m/s (displaced: it climbs): 11.4 m at the closest approach (a conflict at 1.4 m).
    # The order descends,
    # to 8.9 m (2.5 m), though a climb would have given about as much (13.8 m: 2.4 m)
    away = _away(ALT - 1.0, 4.0)
    assert away is not None and away[2]["role"] == -1
    assert (ALT - 1.0 + 4.0 * T_CPA) - _z_at_cpa(away) == pytest.approx(11.4 - 8.9, abs=0.01)


def test_the_order_is_the_same_from_both_sides():
    rng = np.random.default_rng(7)
    for _ in range(200):
        a, b = _own(), _own()
        a[0:3], b[0:3] = rng.normal(0, 10, 3), rng.normal(0, 10, 3)
        a[6:9], b[6:9] = rng.normal(0, 10, 3), rng.normal(0, 10, 3)
        if rng.random() < 0.3:  # level and near one altitude: the role rule decides
            b[2], a[8], b[8] = a[2] + rng.uniform(-DISP, DISP), 0.0, 0.0
        sa = order_sense(0.0, 0.7, a, b[0:3], b[6:9], CFG, DISP)
        sb = order_sense(0.0, 0.7, b, a[0:3], a[6:9], CFG, DISP)
        assert sa == -sb


def test_a_peer_that_passes_clear_as_it_flies_is_left_alone():
    assert _away(ALT + 6.0, 0.0) is None  # 6 m above, level
    assert _away(ALT + 0.5, 12.0) is None  # climbing away: 7.7 m above at the closest approach
    assert _away(ALT, 0.0, t=T_CPA + 0.01) is None  # past the closest approach


def test_an_escape_that_would_leave_the_band_is_not_taken():
    # the own plan climbing at 20 m/s through 25 m (the band's top is 30 m): no brake stops inside it
    breaks, c = np.array([0.0, 2.0]), np.zeros((1, N_COEF, 3))
    c[0, 0], c[0, 1] = (0.0, 0.0, 25.0), (2.0 * V, 0.0, 2.0 * 20.0)
    assert _away(25.0 + 20.0 * T_CPA, 0.0, plan=(breaks, c), own=_own(25.0, 20.0)) is None


def test_check_other_makes_at_most_max_escapes():
    mon = MonitorState(None, None, grace_s=1e9, escapes_off=True)  # no grace and no escapes_off here
    p_oth, v_oth = _peer(ALT, 0.0)
    kw = dict(t=0.0, p_line=P_LINE, v_line=V_LINE, p_oth=p_oth, v_oth=v_oth, own_state=_own(), config=CFG,
              monitor=MonitorConfig(margin_m=0.3), altitude_m=ALT, displaced_m=DISP)
    action = check_other(mon, **kw)
    assert action is not None and action.state.other_escapes == 1 and action.record["separation_m"] == 20.0
    assert action.state.breaks_s is not None and not action.state.done
    assert check_other(MonitorState(None, None, grace_s=0.0, other_escapes=MAX_ESCAPES), **kw) is None


def test_displaced_reads_altitude_and_climb_rates_alike_from_both_sides():
    own = _own()
    assert displaced(_own(vz=0.6), (np.array([5.0, 0.0, ALT]), np.zeros(3)), 1.0)
    assert not displaced(own, (np.array([5.0, 0.0, ALT + 0.9]), np.zeros(3)), 1.0)
    assert displaced(own, (np.array([5.0, 0.0, ALT - 1.1]), np.zeros(3)), 1.0)
    assert displaced(own, (np.array([5.0, 0.0, ALT]), np.array([0.0, 0.0, 0.6])), 1.0)
    assert not displaced(own, (np.array([5.0, 0.0, ALT]), np.array([0.0, 0.0, -0.4])), 1.0)


def test_the_settings_are_checked():
    hedge = dict(hedge_push_g=1.8, middle_push_g=3.4)
    assert ProtocolConfig(**hedge, displaced_m=1.0).other_threats and not ProtocolConfig(**hedge).other_threats
    with pytest.raises(InputError, match="displaced_m=1 is not allowed without the hedge"):
        ProtocolConfig(displaced_m=1.0)
    for bad in (-1.0, float("nan")):
        with pytest.raises(InputError, match="displaced_m"):
            ProtocolConfig(**hedge, displaced_m=bad)


def test_the_mode_is_the_one_at_first_sight():
    # a peer first seen level at the own altitude keeps the pair's role rule, though the own UAV has
    # begun a climb since (the tick the peer's own decision read the pair): traffic draw 300:87
    mon = MonitorState(None, None, grace_s=0.0)
    far, near = _peer(ALT, 0.0), _peer(ALT, 0.0)
    far = (far[0] + np.array([30.0, 0.0, 0.0]), far[1])  # 50 m: outside a 25 m range, the near one 20 m inside
    mon = first_sight(mon, _own(), (None, far, near), decided=0, range_m=25.0, config=CFG, displaced_m=DISP)
    assert mon.first_modes == ((2, False),)
    again = first_sight(mon, _own(vz=3.0), (None, far, near), decided=0, range_m=25.0, config=CFG, displaced_m=DISP)
    assert again.first_modes == ((2, False),)  # recorded once
    climbing = _own(z=ALT + 0.1, vz=3.0)  # displaced now by its own rate, predicted 1.9 m higher
    assert order_sense(0.0, T_CPA, climbing, *near, CFG, DISP) == 1
    assert order_sense(0.0, T_CPA, climbing, *near, CFG, DISP, mode=False) == -1  # the course rule: the peer is upper
