"""Who takes which altitude level (core/vertical/levels; docs/traffic.md, "Levels")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drake_ca.core.config import VerticalEncounterConfig
from drake_ca.core.vertical.levels import (
    COURSE_QUANTUM_RAD,
    cluster_of,
    cluster_times,
    conflict_edges,
    course_key,
    order_keys,
    ranks,
    urgent_ranks,
)

CFG = VerticalEncounterConfig()
V = CFG.speed_m_s


def _circle(n, r, phi_deg=0.0, mirror=False):
    """n UAVs at distance r from the centre, UAV k on course 360 k / n + phi (mirrored: y -> -y)."""
    c = np.radians(360.0 * np.arange(n) / n + phi_deg)
    u = np.stack([np.cos(c), np.sin(c)], axis=-1)
    if mirror:
        u = u * np.array([1.0, -1.0])
    return -r * u, V * u


def _ranks_of(p, v):
    return ranks(range(len(p)), order_keys(p, v))


def test_a_course_a_hair_below_zero_is_zero_not_a_full_turn():
    # docs/traffic.md: a descending UAV on course 0 reads vy = -1.8e-27 m/s
    assert course_key([V, -1.8e-27]) == 0 == course_key([V, 0.0]) == course_key([V, 1e-27])
    assert course_key([0.0, V]) == round(math.pi / 2 / COURSE_QUANTUM_RAD)
    assert course_key([0.0, -V]) == round(1.5 * math.pi / COURSE_QUANTUM_RAD)
    # 180 deg from either side of the wrap of atan2 (a -0.0 or +0.0 across, or 6e-14 rad past it)
    assert course_key([-V, -0.0]) == course_key([-V, 0.0]) == course_key([-V, -1e-12]) == round(math.pi / COURSE_QUANTUM_RAD)


def test_the_order_is_the_world_course_order_by_hand():
    # courses 10, 200, 100 deg: ranks 0, 2, 1 (the larger course is the higher, as the course rule
    # orders two); equal courses: the one ahead along the course is higher
    c = np.radians([10.0, 200.0, 100.0])
    v = V * np.stack([np.cos(c), np.sin(c)], axis=-1)
    p = np.zeros((3, 2))
    assert _ranks_of(p, v) == {0: 0, 1: 2, 2: 1}
    p2 = np.array([[0.0, 0.0], [30.0, 0.0], [-30.0, 5.0]])
    v2 = np.array([[V, 0.0], [V, 0.0], [V, 0.0]])  # one stream: ranked by x (the position along it)
    assert _ranks_of(p2, v2) == {0: 1, 1: 2, 2: 0}


@pytest.mark.parametrize("n", [3, 4, 5, 8])
def test_the_circle_ranks_turn_with_the_world_and_mirroring_reverses_them(n):
    step = 360.0 / n
    base = _ranks_of(*_circle(n, 40.0))
    assert base == {k: k for k in range(n)}  # UAV k on course 360 k / n
    # turned by less than one spacing: no course crosses the wrap, the ranks are unchanged
    for phi in (0.3 * step, 0.9 * step):
        assert _ranks_of(*_circle(n, 40.0, phi)) == base
    # turned by (j + 1/2) spacings: UAV k's course is 360 (k + j + 1/2) / n mod 360, so the UAVs
    # with k + j >= n wrap to the bottom: rank (k + j) mod n
    for j in range(1, n):
        assert _ranks_of(*_circle(n, 40.0, (j + 0.5) * step)) == {k: (k + j) % n for k in range(n)}
    # mirrored: UAV k's course is -360 k / n, i.e. 0 for UAV 0 and 360 - 360 k / n for the others
    assert _ranks_of(*_circle(n, 40.0, mirror=True)) == {0: 0, **{k: n - k for k in range(1, n)}}


def test_every_uav_computes_the_same_ranks_from_its_own_view():
    # each UAV lists itself first and its peers in its own order; the ranks per UAV are the same
    rng = np.random.default_rng(3)
    p, v = _circle(7, 35.0, 11.0)
    p = p + rng.normal(0.0, 0.5, p.shape)
    truth = _ranks_of(p, v)
    for own in range(7):
        order = [own] + [k for k in rng.permutation(7) if k != own]
        seen = _ranks_of(p[order], v[order])
        assert {order[i]: r for i, r in seen.items()} == truth


def test_the_trigger_graph_of_a_circle_links_neighbours_within_range():
    # n = 6 at distance r: neighbours 2 r sin(30 deg) = r apart, second neighbours r sqrt(3), the
    # opposite pair 2 r; all lines meet at the centre in r / V
    r = 10.0
    p, v = _circle(6, r)
    every = conflict_edges(p, v, config=CFG)
    assert len(every) == 15 and all(t == pytest.approx(r / V) for _, _, t in every)
    near = conflict_edges(p, v, config=CFG, range_m=r * 1.0001)
    assert sorted((a, b) for a, b, _ in near) == [(0, 1), (0, 5), (1, 2), (2, 3), (3, 4), (4, 5)]
    assert conflict_edges(p, v, config=CFG, range_m=0.99 * r) == []
    assert cluster_of(0, near, 6) == (0, 1, 2, 3, 4, 5)
    # the same pairs whichever way round they are listed
    flipped = conflict_edges(p[::-1], v[::-1], config=CFG, range_m=r * 1.0001)
    assert sorted(t for *_, t in flipped) == sorted(t for *_, t in near)


def test_a_conflict_that_has_passed_or_misses_is_no_link():
    # A (x = 0, +V) and B (50 m, -V) head-on; C 40 m behind A on A's course (equal velocities:
    # never closer); D 5 m behind A flying away from it (passed), towards C 35 m away; B and C
    # close from 90 m
    p = np.array([[0.0, 0.0], [50.0, 0.0], [-40.0, 0.0], [-5.0, 0.0]])
    v = np.array([[V, 0.0], [-V, 0.0], [V, 0.0], [-V, 0.0]])
    edges = conflict_edges(p, v, config=CFG)
    assert [(a, b) for a, b, _ in edges] == [(0, 1), (1, 2), (2, 3)]
    assert [t for *_, t in edges] == pytest.approx([50.0 / (2 * V), 90.0 / (2 * V), 35.0 / (2 * V)])
    # beyond the 10 s horizon: no link
    far = conflict_edges(np.array([[0.0, 0.0], [2.0 * V * 10.5, 0.0]]), np.array([[V, 0.0], [-V, 0.0]]), config=CFG)
    assert far == []


def test_clusters_and_their_times_by_hand():
    edges = [(0, 1, 2.0), (1, 2, 3.5), (3, 4, 1.0)]
    assert cluster_of(0, edges, 6) == (0, 1, 2) == cluster_of(2, edges, 6)
    assert cluster_of(3, edges, 6) == (3, 4)
    assert cluster_of(5, edges, 6) == (5,)
    assert cluster_times((0, 1, 2), edges) == (2.0, 3.5)
    assert all(math.isnan(x) for x in cluster_times((0, 2), edges))


KEYS = [(k, 0.0, 0.0) for k in range(6)]  # the key order is the index order


def test_the_pair_meeting_first_takes_the_lowest_and_the_highest_level():
    # hand-placed: (1, 2) meet first -> levels 0 and 3 (the larger key above); (0, 3) next, neither
    # placed -> the lowest and highest free, 1 and 2; (0, 1) last, both placed
    edges = [(0, 1, 3.0), (1, 2, 1.0), (0, 3, 2.0)]
    assert urgent_ranks(range(4), KEYS, edges) == {1: 0, 2: 3, 0: 1, 3: 2}


def test_a_later_pair_with_one_placed_takes_the_free_level_farthest_from_it():
    # (0, 1) first -> 0 and 3; (1, 2): 1 is at 3, the farthest free level is 1 (not 2);
    # (1, 3): 1 at 3, the one free level left, 2
    edges = [(0, 1, 1.0), (1, 2, 2.0), (1, 3, 2.5)]
    assert urgent_ranks(range(4), KEYS, edges) == {0: 0, 1: 3, 2: 1, 3: 2}


def test_members_without_a_conflict_among_them_take_the_levels_left_in_key_order():
    # (0, 4) -> 0 and 4; (1, 3) -> 1 and 3; 2 has no conflict with a member: the level left, 2.
    # A pair with neither placed takes the run's ends, the larger key above: (5, 2) -> 2 below 3
    assert urgent_ranks(range(5), KEYS, [(0, 4, 1.0), (1, 3, 2.0)]) == {0: 0, 4: 4, 1: 1, 3: 3, 2: 2}
    edges = [(0, 4, 1.0), (1, 3, 1.5), (2, 5, 2.0)]
    assert urgent_ranks(range(6), KEYS, edges) == {0: 0, 4: 5, 1: 1, 3: 4, 2: 2, 5: 3}


def test_the_levels_are_the_same_whoever_computes_them():
    # every UAV lists itself first: the ranks follow the UAVs, not the indices
    rng = np.random.default_rng(5)
    keys = [(int(k), float(x), 0.0) for k, x in zip(rng.permutation(7), rng.normal(size=7), strict=True)]
    edges = [(a, b, float(t)) for a in range(7) for b in range(a + 1, 7) if (t := rng.uniform()) < 0.6]
    base = urgent_ranks(range(7), keys, edges)
    assert sorted(base.values()) == list(range(7))
    for _ in range(5):
        perm = rng.permutation(7)  # index i of the new view is UAV perm[i]
        inv = {int(u): i for i, u in enumerate(perm)}
        view_edges = [(min(inv[a], inv[b]), max(inv[a], inv[b]), t) for a, b, t in edges]
        got = urgent_ranks(range(7), [keys[int(u)] for u in perm], view_edges)
        assert {int(perm[i]): r for i, r in got.items()} == base
