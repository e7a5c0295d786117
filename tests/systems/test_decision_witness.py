"""The decision's witness margins on plain floats (drake_ca.systems.decision_trigger), against
values worked out by hand for head-on peers on the x axis."""

import math

import numpy as np

from drake_ca.core.config import EncounterConfig
from drake_ca.core.family import family_of
from drake_ca.systems.decision_trigger import detection_margin, growth_margin, witness_margin

CONFIG = EncounterConfig()
MARGIN = witness_margin(family=family_of(CONFIG), horizon_s=CONFIG.horizon_s,
                        conflict_distance_m=CONFIG.conflict_distance_m)
V = 16.67


def _own():
    state = np.zeros(12)
    state[6] = V  # flying +x at the cruise speed
    return state


def _head_on(x_m):
    return (np.array([x_m, 0.0, 0.0]), np.array([-V, 0.0, 0.0]))


def test_a_far_head_on_peer_is_its_range_term():
    """Head-on at 100 m, range 13.67 m: the closest approach is a collision (d_min 0, t_min > 0),
    so the witness is the larger of the range term, 100 - 13.67, and the horizon term; far away
    the range term is the larger."""
    g = detection_margin(_own(), (_head_on(100.0),), 13.67, MARGIN)
    assert math.isclose(g, 100.0 - 13.67, rel_tol=0.0, abs_tol=1e-12)


def test_the_nearest_peer_sets_it_and_no_track_gives_one():
    g = detection_margin(_own(), (None, _head_on(100.0), _head_on(40.0)), 13.67, MARGIN)
    assert math.isclose(g, 40.0 - 13.67, rel_tol=0.0, abs_tol=1e-12)
    assert detection_margin(_own(), (None, None), 13.67, MARGIN) == 1.0


def test_a_peer_whose_range_term_reaches_g_is_skipped():
    """The skip returns ``g`` itself: the peer's witness, a max over its range term, is no smaller."""
    assert MARGIN(5.0, _own().tolist(), _head_on(100.0), 13.67) == 5.0


def test_the_cluster_growth_watches_only_peers_outside_or_unchecked():
    """It starts at 1 (nothing to watch: both members checked), so only a peer within 1 m of its range
    term shows."""
    own = _own().tolist()
    tracks = (_head_on(30.0), _head_on(14.5))
    assert growth_margin(own, tracks, cluster=(0, 1), checked=(0, 1), detection_range_m=13.67, margin=MARGIN) == 1.0
    # peer 1 outside the cluster: from the own UAV its witness is 14.5 - 13.67; from member 0 (at
    # 30 m, flying parallel to it 15.5 m apart) at least 15.5 - 13.67; the smaller is taken
    g = growth_margin(own, tracks, cluster=(0,), checked=(0,), detection_range_m=13.67, margin=MARGIN)
    assert math.isclose(g, 14.5 - 13.67, rel_tol=0.0, abs_tol=1e-12)
    # peer 1 in the cluster but not checked: its witness from the own UAV alone
    g = growth_margin(own, tracks, cluster=(0, 1), checked=(0,), detection_range_m=13.67, margin=MARGIN)
    assert math.isclose(g, 14.5 - 13.67, rel_tol=0.0, abs_tol=1e-12)
