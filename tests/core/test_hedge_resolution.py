"""The hedge's resolution (:mod:`drake_ca.core.vertical.hedge_resolution`), check by check.

Hand-made world: the own UAV level at 10 m on x = 16.67 t (a one-segment straight plan), the peer
head-on 20 m ahead at every report (the closest approach 0.6 s on), the own decision at 1.0 s,
the reaction 0.1 s (the own push from 1.1 s), 50 ms latency, a report every 10 ms. A peer's
climb rate in a report of time tr is a push from its own start: a (tr - start).
"""

import math

import numpy as np
import pytest

from drake_ca.core.config import VerticalEncounterConfig
from drake_ca.core.vertical.escape import N_COEF
from drake_ca.core.vertical.hedge_resolution import ONSET_ORDER_S, resolve_hedge
from drake_ca.core.vertical.monitor_rule import MonitorState

CFG = VerticalEncounterConfig()
G = CFG.vehicle.gravity_m_s2
V = 16.67
LATENCY = 0.05
OBSERVED = {"top": 5.0, "bottom": 2.5}  # two observed levels: the bottom is shared


def _state(hedge: int) -> MonitorState:
    breaks = np.array([0.0, 10.0])
    c = np.zeros((1, N_COEF, 3))
    c[0, 0] = (0.0, 0.0, 10.0)
    c[0, 1, 0] = V * 10.0  # x = V t over the normalised segment
    return MonitorState(breaks, c, grace_s=0.0, confirm_s=np.nan, hedge_pending=hedge)


def _push(start_s: float, g: float):
    return lambda tr: max(tr - start_s, 0.0) * g * G


def _run(vz_of_report, hedge: int, levels=OBSERVED, t_end: float = 2.0, wrap_deg=None,
         peer_course_deg: float = 180.0):
    """Every check from the decision on: the records made, and the memory at the end."""
    c, s_ = math.cos(math.radians(peer_course_deg)), math.sin(math.radians(peer_course_deg))
    mon, records = _state(hedge), []
    for k in range(int(round((t_end - 1.0) / 0.01)) + 1):
        t = 1.0 + 0.01 * k
        own_p = np.array([V * t, 0.0])
        action = resolve_hedge(mon, 1.0, t=t, p_line=own_p, v_line=np.array([V, 0.0]),
                               p_oth=np.array([own_p[0] + 20.0, 0.0, 10.0]),
                               v_oth=np.array([V * c, V * s_, vz_of_report(t - LATENCY)]), own_p=own_p,
                               own_v=np.array([V, 0.0]), config=CFG, levels=levels, agreed_roles=False,
                               latency_s=LATENCY, altitude_m=10.0, climb_band_m=20.0, wrap_deg=wrap_deg)
        if action is not None:
            mon = action.state
            if action.record is not None:
                records.append((round(t, 2), action.record["role"]))
        if mon.hedge_pending == 0:
            break
    return records, mon


def test_the_bottom_descends_from_a_top_twin_that_pushed_first():
    """The top pushed 20 ms before the own push (its range crossed R_req first): its 5 g climb is
    told from the bottom's 2.5 g at (5 - 2.5) g dt >= 1 m/s, dt >= 41 ms after its onset, before
    the own push could show (its constant climb rate then is small: the rule must not chase it)."""
    records, mon = _run(_push(1.08, 5.0), hedge=-1)
    assert [r for _, r in records] == [-1] and mon.hedge_pending == 0
    assert records[0][0] <= 1.08 + LATENCY + 0.06


def test_the_bottom_climbs_and_then_descends_from_a_top_twin_that_pushed_later():
    """The top pushes 60 ms after the own push: the bottom first reads it level (2.5 g apart
    41 ms after its push) and climbs, then its push shows, 5 g: the bottom's climb, begun a
    reaction time after its resolution, would pass below the twin, so it descends."""
    records, _ = _run(_push(1.16, 5.0), hedge=-1)
    assert [r for _, r in records] == [1, -1]


def test_a_slow_climber_is_a_level_peer_to_both_levels():
    """An ORCA peer that climbs at 1 g as it turns (nearer 0 than 2.5 g): the bottom climbs at the
    upper's push, once, and the top keeps its climb (no record)."""
    records, mon = _run(_push(1.05, 1.0), hedge=-1)
    assert [r for _, r in records] == [1] and mon.hedge_pending == 0 and math.isnan(mon.watch_until_s)
    records, mon = _run(_push(1.05, 1.0), hedge=1)
    assert records == [] and mon.hedge_pending == 0


def test_a_level_peer_sends_the_bottom_up_and_is_watched_until_the_closest_approach():
    records, mon = _run(lambda tr: 0.0, hedge=-1, t_end=1.3)
    assert [r for _, r in records] == [1] and mon.hedge_pending == -1
    assert mon.watch_until_s == pytest.approx(records[0][0] + 20.0 / (2 * V))
    records, mon = _run(lambda tr: 0.0, hedge=-1, t_end=2.0)
    assert [r for _, r in records] == [1] and mon.hedge_pending == 0


@pytest.mark.parametrize(("start_s", "expected"), [(1.1 - 2.5 * ONSET_ORDER_S, [-1]),
                                                   (1.1 + 2.5 * ONSET_ORDER_S, [])])
def test_two_tops_are_ordered_by_who_pushed_first(start_s, expected):
    """Two unheard identities, both at the top: the one that pushed later descends; the earlier
    keeps its climb (no record)."""
    records, mon = _run(_push(start_s, 5.0), hedge=1)
    assert [r for _, r in records] == expected and mon.hedge_pending == 0


def test_a_noise_spike_is_not_an_onset():
    spike = lambda tr: 0.6 if abs(tr - 1.06) < 0.004 else 0.0  # noqa: E731
    records, mon = _run(spike, hedge=-1, t_end=1.3)
    assert math.isnan(mon.peer_onset_s) and [r for _, r in records] == [1]


THREE = {"top": 5.0, "middle": 3.4, "bottom": 1.8}  # the observed levels


@pytest.mark.parametrize(("course_deg", "expected"), [(90.0, [1]), (1.0, [-1]), (358.0, [-1])])
def test_a_peer_away_from_the_wrap_is_no_middle_to_the_bottom(course_deg, expected):
    """Three levels: a peer of its own climbing at 2 g from 1.05 s. Near the 0/360 deg wrap it may
    be the middle (3.4 g): 2 g is above the midpoint 1.7 g between level and middle, so the bottom
    descends. Elsewhere the candidates are level and the top (5 g): 2 g is below the midpoint 2.5 g,
    so it climbs at the upper's push."""
    records, _ = _run(_push(1.05, 2.0), hedge=-1, levels=THREE, wrap_deg=2.9, peer_course_deg=course_deg)
    assert [r for _, r in records] == expected


def test_a_middle_twin_at_the_wrap_still_sends_the_bottom_down():
    """The middle (course 1 deg, within 2.9 deg of the wrap) pushing 3.4 g in step with the own
    bottom: the bottom descends."""
    records, _ = _run(_push(1.1, 3.4), hedge=-1, levels=THREE, wrap_deg=2.9, peer_course_deg=1.0)
    assert [r for _, r in records] == [-1]


@pytest.mark.parametrize(("start_s", "expected"), [(1.1 - 2.5 * ONSET_ORDER_S, [-1]),
                                                   (1.1 + 2.5 * ONSET_ORDER_S, [1])])
def test_two_middles_at_the_wrap_are_a_tie_ordered_by_who_pushed_first(start_s, expected):
    """Both courses within 2.9 deg of the wrap: each UAV is the middle, pushing 3.4 g. A middle
    twin's rate lies at the midpoint (3.4 g) between the bottom's 1.8 g and the top's 5 g, so
    without a tie candidate both UAVs read it alike and took one sense. As a tie, the one that
    pushed later descends and the earlier climbs at the upper's push."""
    records, mon = _run(_push(start_s, 3.4), hedge=2, levels=THREE, wrap_deg=2.9, peer_course_deg=359.0)
    assert [r for _, r in records] == expected and mon.hedge_pending == 0


@pytest.mark.parametrize(("g", "expected"), [(5.0, [-1]), (1.8, [1])])
def test_the_middle_still_reads_a_top_or_a_bottom_at_the_wrap(g, expected):
    """With the tie candidate, a peer at the wrap pushing the top's 5 g still sends the middle down,
    and one at the bottom's 1.8 g still up."""
    records, _ = _run(_push(1.1, g), hedge=2, levels=THREE, wrap_deg=2.9, peer_course_deg=1.0)
    assert [r for _, r in records] == expected

