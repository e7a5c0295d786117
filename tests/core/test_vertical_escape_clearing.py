"""The hold's clearing time (:func:`drake_ca.core.vertical.escape.clearing_time`)."""

import numpy as np
import pytest

from drake_ca.core.vertical.escape import MAX_HOLD_S, clearing_time


def test_a_diverging_peer_is_clear_when_its_distance_reaches_the_radius():
    # 1 m apart, separating at 0.5 m/s along x: 3 m is reached 4 s later
    t = clearing_time([0.0, 0.0], [10.0, 0.0], [1.0, 0.0], [10.5, 0.0], 2.0, 3.0)
    assert t == pytest.approx(6.0)


def test_a_closing_peer_is_clear_only_after_passing():
    # 2 m behind the own UAV's x, closing at 1 m/s: within 3 m until it is 3 m past, 5 s later
    t = clearing_time(np.zeros(2), np.zeros(2), [-2.0, 0.0], [1.0, 0.0], 0.0, 3.0)
    assert t == pytest.approx(5.0)


def test_a_peer_at_rest_inside_is_held_at_most_the_cap_and_one_outside_not_at_all():
    assert clearing_time(np.zeros(2), np.zeros(2), [1.0, 0.0], [0.0, 0.0], 1.0, 3.0) == 1.0 + MAX_HOLD_S
    assert clearing_time(np.zeros(2), np.zeros(2), [5.0, 0.0], [0.0, 0.0], 1.0, 3.0) == 1.0
    # a slow separation is capped too, and a line that never comes within the radius is clear
    assert clearing_time(np.zeros(2), np.zeros(2), [1.0, 0.0], [0.001, 0.0], 0.0, 3.0) == MAX_HOLD_S
    assert clearing_time(np.zeros(2), np.zeros(2), [-10.0, 5.0], [1.0, 0.0], 0.0, 3.0) == 0.0
