"""Whom a UAV of the levels escapes from, when it may decide again as at the trigger, when the
levels are too late, whom its plan is checked against, and a peer that may be returning to cruise
(systems/level_decision, systems/level_escape; docs/traffic.md, "Whom to escape from, and a return
in the envelope", "Levels only in time", "A hold between two threats")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drake_ca.core.config import VerticalEncounterConfig
from drake_ca.core.vertical.level_plan import envelope_clearance, level_shapes
from drake_ca.core.vertical.levels import conflict_edges
from drake_ca.systems.level_decision import KEEP, LevelDecider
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


def test_levels_only_in_time():
    # own east at cruise; peer 0 head-on, its closest approach in t_go; peer 1 from the south,
    # crossing the own line 8.3 m ahead half a second from now: a cluster of three, all at cruise
    decider = LevelDecider(CFG, ALT)
    kw = dict(p_line=np.zeros(2), v_line=np.array([V, 0.0]), climb_band_m=20.0, detection_range_m=13.67)

    def view(t_go):
        return _view([[0.0, 0.0, ALT], [2.0 * V * t_go, 0.0, ALT], [0.5 * V, -0.5 * V, ALT]],
                     [[V, 0.0, 0.0], [-V, 0.0, 0.0], [0.0, V, 0.0]])

    # 0.3 s: 0.2 s of push after the reaction time, the top and the bottom (5 g + 5/6 g) 0.2^2 / 2
    # = 1.14 m apart at the closest approach, below d_col: no levels, an escape (or a hold)
    late = view(0.3)
    assert len(decider.cluster(late, 13.67)[0]) == 3
    out = decider.decide(0.0, late, threat=0, **kw)
    assert out["strategy"] in ("escape", "hold")
    # deciding again, the own plan stays and the newcomer is checked against it
    assert decider.decide(0.0, late, threat=0, keep_plan=True, **kw) is KEEP
    # 0.5 s: 4.6 m apart, and the middle level 2.3 m from each: the levels
    assert decider.decide(0.0, view(0.5), threat=0, keep_plan=True, **kw)["strategy"] == "level"
    # the gate is where the two pushes from rest, (5 g + 5/6 g) tau^2 / 2, reach d_col: tau* = 0.2228 s
    g = CFG.vehicle.gravity_m_s2
    t_go = CFG.reaction_time_s + math.sqrt(2.0 * CFG.collision_distance_m / (5.0 * g + 5.0 * g / 6.0))
    for dt, expected in [(-1e-3, False), (1e-3, True)]:
        shapes = level_shapes(t_decision_s=0.0, t_cpa_s=t_go + dt, t_last_s=t_go + dt, config=CFG, climb_band_m=20.0)
        assert decider.in_time(shapes) is expected, dt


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


def test_a_member_off_cruise_on_its_way_back_is_returning():
    escape = LevelEscape(CFG, ALT)
    own = [[0.0, 0.0, ALT], [V, 0.0, 0.0]]
    for z, vz, expected in [(17.8, -1.3, ALT), (6.0, 2.0, ALT), (18.0, -0.11, ALT),  # on its way back
                            (18.0, 0.0, None), (8.56, 0.05, None),  # holding: its return is checked first
                            (18.0, 3.0, None), (6.0, -1.0, None),  # moving away: an escape or a climb
                            (ALT + 0.05, -0.5, None)]:  # at cruise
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


def test_a_uav_at_cruise_between_a_threat_passing_above_and_one_below_holds():
    # own east at cruise; peer 0 head-on 1 m above it, peer 1 crossing from the south 1 m below,
    # both meeting the own line about 0.6 s from now: peer 0 passes above, peer 1 below, and
    # either escape of the own UAV would cross one of them
    escape = LevelEscape(CFG, ALT)
    kw = dict(t=0.0, p_line=np.zeros(2), v_line=np.array([V, 0.0]), climb_band_m=20.0)
    pos = [[0.0, 0.0, ALT], [1.2 * V, 0.0, ALT + 1.0], [0.6 * V, -0.6 * V, ALT - 1.0]]
    vel = [[V, 0.0, 0.0], [-V, 0.0, 0.0], [0.0, V, 0.0]]
    view = _view(pos, vel)
    assert escape.threats(view, 1) == [1, 2]
    assert escape.between(view, [1, 2], kw["t"], kw["p_line"], kw["v_line"], 20.0)
    assert escape.escape(view=view, q=1, current=None, peers=(0, 1), **kw)["strategy"] == "hold"
    # both on one side (peer 1 above too): not between, and the own UAV escapes (down)
    below_none = _view([pos[0], pos[1], [pos[2][0], pos[2][1], ALT + 1.0]], vel)
    assert not escape.between(below_none, [1, 2], kw["t"], kw["p_line"], kw["v_line"], 20.0)
    # the own UAV already moving (0.6 m/s, beyond the monitor's 0.5): not at cruise, not between
    moving = _view(pos, [[V, 0.0, 0.6]] + vel[1:])
    assert not escape.between(moving, [1, 2], kw["t"], kw["p_line"], kw["v_line"], 20.0)


def test_a_return_predicts_a_peer_at_cruise_escaping_either_way():
    decider = LevelDecider(CFG, ALT)
    view = _view([[0.0, 0.0, 18.0], [30.0, 0.0, ALT], [30.0, 5.0, 16.0]],
                 [[V, 0.0, 0.0], [-V, 0.0, 0.0], [-V, 0.0, 0.0]])
    plans = decider.either_way(view, [1, 2], 0.0, 20.0)
    assert plans[2] == ()  # off cruise: its own plan is under way
    # at cruise: its escape from the own UAV up, then down (the segments' starting altitudes)
    (_, up), (_, down) = plans[1]
    assert float(np.max(up[:, 0, 2])) > ALT + 1.0 and float(np.min(down[:, 0, 2])) < ALT - 1.0
