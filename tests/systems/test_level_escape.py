"""The sense two UAVs of the levels agree on (systems/level_escape; docs/traffic.md, "Several threats")."""

from __future__ import annotations

import numpy as np

from drake_ca.systems.level_escape import View, escape_sense, leaving

ALT = 10.0


def _senses(a, b):
    """The senses ``a`` and ``b`` (each ``(x, y, z, vx, vy, vz)``) take from each other."""
    a, b = np.asarray(a, float), np.asarray(b, float)

    def view(own, other):
        return View(np.array([own[:3], other[:3]]), np.array([own[3:], other[3:]]), (None, 0))

    return escape_sense(view(a, b), 1, ALT), escape_sense(view(b, a), 1, ALT)


def test_the_higher_climbs_and_the_lower_descends():
    assert _senses((0, 0, 10.5, 15, 0, 0), (30, 0, 10.0, -15, 0, 0)) == (1, -1)
    assert _senses((0, 0, 8.0, 15, 0, 3.0), (30, 0, 10.0, -15, 0, -3.0)) == (-1, 1)  # altitude, not climb rate


def test_at_equal_altitudes_a_maneuver_begun_goes_on():
    # 1 cm below the cruise altitude and descending at 0.3 m/s: a descent begun (flight
    # 20261224:300:1168's u01, 0.14 s after its decision) descends from a UAV at cruise, whichever
    # the levels' order would have put higher
    for peer in ((30, 0, ALT, -15, 0, 0), (30, 0, ALT, 15, 0, 0), (-30, 5, ALT, 0, 15, 0)):
        assert _senses((0, 0, ALT - 0.01, 15, 0, -0.3), peer) == (-1, 1)
        assert _senses((0, 0, ALT + 0.01, 15, 0, 0.3), peer) == (1, -1)
    assert leaving(ALT - 0.01, -0.3, ALT) and leaving(ALT, 0.2, ALT) and not leaving(ALT, 0.05, ALT)


def test_at_equal_altitudes_a_uav_braking_back_to_cruise_is_at_cruise():
    # 3 cm above, coming down at 0.36 m/s: the end of a climb's return (flight 20261224:300:218's
    # u06). It has not begun a maneuver: the levels' order decides, as between two UAVs at rest
    assert not leaving(ALT + 0.03, -0.36, ALT)
    peer = (30, 5, ALT, -15, 0, 0)
    assert _senses((0, 0, ALT + 0.03, 15, 0, -0.36), peer) == _senses((0, 0, ALT, 15, 0, 0), peer)


def test_the_levels_order_decides_ties_and_both_agree():
    a, b = (0, 0, ALT, 15, 0, 0), (30, 5, ALT, -15, 0, 0)
    sa, sb = _senses(a, b)
    assert sa == -sb and sa in (1, -1)
    assert _senses(b, a) == (sb, sa)  # the same two states, named the other way round
