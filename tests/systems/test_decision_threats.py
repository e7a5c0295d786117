"""The decision against the threat among many peers (systems/decision, issue 26)."""

from __future__ import annotations

import numpy as np
import pytest

from drake_ca.core.config import EncounterConfig
from drake_ca.core.policy import DC, FixedManeuver
from drake_ca.systems.decision import DecisionSystem
from drake_ca.systems.trajectory import straight_plan

V = 16.67
HEAD_ON = (np.array([40.0, 0.0]), np.array([-V, 0.0]))  # closest approach at 1.2 s
CROSSING = (np.array([10.0, -10.0]), np.array([0.0, V]))  # at 0.6 s, 14.1 m away
MISS = (np.array([5.0, 8.0]), np.array([-V, 0.0]))  # nearest and soonest, but misses by 8 m


def _decide(tracks, r=50.0):
    system = DecisionSystem(nominal_plan=straight_plan(np.zeros(2), np.array([V, 0.0])), detection_range_m=r,
                            policy=FixedManeuver(DC, 20.0), config=EncounterConfig(), trigger="external")
    context = system.CreateDefaultContext()
    own = np.zeros(12)
    own[2], own[6] = 10.0, V
    system.GetInputPort("own_state").FixValue(context, own)
    system.GetInputPort("tracks").FixValue(context, tuple(tracks))
    system.GetInputPort("identities").FixValue(context, (None,) * len(tracks))
    margin = system._margin(context)
    system.ExecuteForcedEvents(context)
    return system, context, margin


def test_the_threat_is_the_soonest_conflict_not_the_first_peer():
    system, context, _ = _decide([HEAD_ON, CROSSING, None])
    assert system.get_threat(context) == 1
    assert system.get_record(context).separation_m == pytest.approx(np.hypot(10.0, 10.0))
    system, context, _ = _decide([CROSSING, HEAD_ON])
    assert system.get_threat(context) == 0


def test_a_peer_not_in_conflict_is_no_threat_however_near():
    system, context, _ = _decide([MISS, HEAD_ON])
    assert system.get_threat(context) == 1
    system, context, _ = _decide([MISS])
    assert system.get_record(context) is None and system.get_threat(context) is None


def test_a_peer_out_of_range_is_no_threat():
    system, context, _ = _decide([CROSSING, HEAD_ON], r=20.0)  # the head-on peer is 40 m away
    assert system.get_threat(context) == 0
    system, context, _ = _decide([HEAD_ON], r=20.0)
    assert system.get_record(context) is None


def test_the_witness_is_the_smallest_over_the_peers():
    alone = [_decide([t])[2] for t in (HEAD_ON, CROSSING, MISS)]
    assert _decide([HEAD_ON, CROSSING, MISS, None])[2] == min(alone)
    assert _decide([None, None])[2] == 1.0


def test_one_peer_decides_as_before():
    # the record of the only peer is the record of the two-UAV decision: same inputs, same plan
    one, c1, m1 = _decide([HEAD_ON])
    many, c2, m2 = _decide([MISS, HEAD_ON])
    assert one.get_threat(c1) == 0 and many.get_threat(c2) == 1
    r1, r2 = one.get_record(c1), many.get_record(c2)
    assert r1.inputs == r2.inputs and r1.breaks_s == r2.breaks_s and r1.separation_m == r2.separation_m


def test_the_witness_skips_no_peer_that_could_lower_it():
    """The witness over many peers skips the full witness of a peer whose range term alone reaches
    the smallest so far; the result is the plain minimum over every peer's own witness, bit for bit,
    over random traffic around the own UAV (far and near peers, any course, any order)."""
    rng = np.random.default_rng(7)
    for _ in range(40):
        n = int(rng.integers(2, 12))
        tracks = [(rng.uniform(-80.0, 80.0, 2), rng.uniform(-V, V, 2)) for _ in range(n)]
        r = float(rng.uniform(5.0, 60.0))
        alone = [_decide([t], r=r)[2] for t in tracks]
        assert _decide(tracks, r=r)[2] == min(alone)
