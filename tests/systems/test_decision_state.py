"""Plans as Drake trajectories: a zero-length segment is dropped, not passed to Drake (which
aborts the process on breaks closer than its epsilon)."""

import numpy as np

from drake_ca.systems.decision_state import MIN_SEGMENT_S, plan_trajectory


def _coeffs(n_seg):
    rng = np.random.default_rng(0)
    c = np.zeros((n_seg, 8, 3))
    c[:, :2, :] = rng.uniform(-1, 1, (n_seg, 2, 3))
    return c


def test_a_zero_length_segment_is_dropped_and_the_rest_is_kept():
    breaks = np.array([0.0, 0.1, 0.1, 0.5, 0.9, 1.4])  # segment 1 has zero length
    coeffs = _coeffs(5)
    traj = plan_trajectory(breaks, coeffs)
    assert traj.get_number_of_segments() == 4
    np.testing.assert_allclose(traj.get_segment_times(), [0.0, 0.1, 0.5, 0.9, 1.4])
    # inside a kept segment the value is that segment's polynomial in normalised time
    s = 0.25
    expected = sum(coeffs[3, k, :] * s**k for k in range(8))  # original segment 3: [0.5, 0.9]
    np.testing.assert_allclose(traj.value(0.5 + s * 0.4).ravel(), expected, atol=1e-12)
    assert MIN_SEGMENT_S <= 1e-9


def test_plans_without_short_segments_are_unchanged():
    breaks = np.array([0.0, 0.1, 0.35, 0.6, 0.85, 1.1])
    coeffs = _coeffs(5)
    traj = plan_trajectory(breaks, coeffs)
    assert traj.get_number_of_segments() == 5
