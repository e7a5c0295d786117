"""Whom a UAV of the levels escapes from, when it may decide again as at the trigger, whom its
plan is checked against, and a peer that may be returning to cruise (systems/level_decision,
systems/level_escape; docs/traffic.md, "Whom to escape from, and a return in the envelope")."""

from __future__ import annotations

import numpy as np
import pytest

from drake_ca.core.config import VerticalEncounterConfig
from drake_ca.core.vertical.level_plan import envelope_clearance
from drake_ca.core.vertical.levels import conflict_edges
from drake_ca.systems.level_decision import LevelDecider
from drake_ca.systems.level_escape import AT_CRUISE_M, LevelEscape, View, line_coefficients

ALT, V = 10.0, 16.67
CFG = VerticalEncounterConfig()


def _view(positions, velocities) -> View:
    return View(np.array(positions, float), np.array(velocities, float), (None,) + tuple(range(len(positions) - 1)))


def _edges(view):
    return conflict_edges(view.positions[:, :2], view.velocities[:, :2], config=CFG)


def test_the_escape_is_from_a_member_whose_line_conflicts_with_the_own():
    # own east along y = 0; peer 0 head-on 40 m ahead (they meet at x = 20 m in 1.2 s); peer 1
    # off cruise at 18 m, flying south at x = -20 m: it meets peer 0 there in 3.6 s, when the own
    # UAV is 80 m east of it
    view = _view([[0.0, 0.0, ALT], [40.0, 0.0, ALT], [-20.0, 60.0, 18.0]],
                 [[V, 0.0, 0.0], [-V, 0.0, 0.0], [0.0, -V, 0.0]])
    edges = _edges(view)
    assert {(a, b) for a, b, _ in edges} == {(0, 1), (1, 2)}  # the own line meets peer 0 only
    members = (0, 1, 2)
    # asked to escape from peer 1 (which joined through peer 0): the escape is from peer 0
    assert LevelDecider.escape_target(view, 1, members, edges) == 1
    assert LevelDecider.escape_target(view, 0, members, edges) == 1
    # with no member's line conflicting with the own, there is no one to escape from
    assert LevelDecider.escape_target(view, 1, (0, 2), edges) is None


def test_the_own_uav_is_at_cruise_by_the_test_its_members_apply_to_it():
    decider = LevelDecider(CFG, ALT)
    peer = [[40.0, 0.0, ALT], [-V, 0.0, 0.0]]
    for z, vz, expected in [(ALT, 0.0, True), (ALT + 0.05, 0.4, True), (ALT, 0.6, False),
                            (ALT + 1.5 * AT_CRUISE_M, 0.0, False), (ALT - 0.05, -0.45, True)]:
        view = _view([[0.0, 0.0, z], peer[0]], [[V, 0.0, vz], peer[1]])
        assert decider.still_at_cruise(view) is expected, (z, vz)
        # the member's view of the own UAV: the same state as a track, the same answer
        mirrored = _view([peer[0], [0.0, 0.0, z]], [peer[1], [V, 0.0, vz]])
        assert bool(decider._at_cruise(mirrored.positions[1, 2], mirrored.velocities[1, 2])) is expected


def test_a_member_that_joined_through_others_is_checked_when_it_meets_the_own_line():
    # own holding at 18 m on its line (a plan decided earlier); peer 0, decided with, far away;
    # peer 1, a member not yet checked, head-on at 18 m and 12 m ahead: the trigger holds now
    decider, t = LevelDecider(CFG, ALT), 0.0
    breaks = np.array([-1.0, 10.0])
    c = line_coefficients(breaks, np.zeros(2), np.array([V, 0.0]), t)
    c[:, 0, 2] = 18.0
    view = _view([[0.0, 0.0, 18.0], [0.0, 200.0, ALT], [12.0, 0.0, 18.0]],
                 [[V, 0.0, 0.0], [0.0, V, 0.0], [-V, 0.0, 0.0]])
    kw = dict(breaks_s=breaks, coefficients=c, p_line=np.zeros(2), v_line=np.array([V, 0.0]), climb_band_m=20.0,
              detection_range_m=13.67)
    out = decider.redecide(t, view, cluster=(0, 1), checked=(0,), **kw)
    assert out["threat"] == 1 and out["strategy"] == "escape" and out["checked"] == (0, 1)
    # checked already: nothing to do
    assert decider.redecide(t, view, cluster=(0, 1), checked=(0, 1), **kw) is None


def test_a_member_off_cruise_and_not_moving_away_may_be_returning():
    escape = LevelEscape(CFG, ALT)
    own = [[0.0, 0.0, ALT], [V, 0.0, 0.0]]
    for z, vz, expected in [(18.0, 0.0, ALT), (17.8, -1.3, ALT), (6.0, 2.0, ALT),  # holding, on its way back
                            (18.0, 3.0, None), (6.0, -1.0, None),  # moving away: an escape or a climb
                            (ALT + 0.05, 0.0, None)]:  # at cruise
        view = _view([own[0], [12.0, 0.0, z]], [own[1], [-V, 0.0, vz]])
        assert escape.return_to(view, 1) == expected, (z, vz)


def test_a_returning_peer_s_cruise_altitude_is_in_its_envelope():
    # own level at cruise on its line; a peer head-on holding at 18 m: 8 m above the own plan
    # as it stands, 0 m at the crossing if it returns (the distance is then the horizontal miss)
    breaks = np.array([0.0, 3.0])
    c = line_coefficients(breaks, np.zeros(2), np.array([V, 0.0]), 0.0)
    c[:, 0, 2] = ALT
    kw = dict(t=0.0, t_end_s=2.0, z_range_m=(2.0, 30.0))
    peer_p, peer_v = np.array([2 * V, 0.5, 18.0]), np.array([-V, 0.0, 0.0])
    assert envelope_clearance(breaks, c, peer_p, peer_v, **kw) == pytest.approx(np.hypot(8.0, 0.5), abs=1e-3)
    assert envelope_clearance(breaks, c, peer_p, peer_v, return_to_m=ALT, **kw) == pytest.approx(0.5, abs=1e-3)
