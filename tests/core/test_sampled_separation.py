"""The Hermite minimum of sampled trajectories (core.sampled_separation)."""

from __future__ import annotations

import numpy as np
import pytest

from drake_ca.core.sampled_separation import hermite_min_separation


def test_hermite_minimum_is_exact_for_straight_lines():
    t = np.linspace(0.0, 2.0, 5)  # samples 0.5 s apart, true minimum at t = 1.23 s
    pa = np.stack([10.0 * (t - 1.23), np.zeros_like(t), np.zeros_like(t)], axis=1)
    pb = np.stack([np.zeros_like(t), 10.0 * (t - 1.23), np.full_like(t, 0.3)], axis=1)
    va = np.tile([10.0, 0.0, 0.0], (5, 1))
    vb = np.tile([0.0, 10.0, 0.0], (5, 1))
    d, tc = hermite_min_separation(t, pa, va, pb, vb)
    # independent: |(10 s, -10 s, 0.3)| with s = t - 1.23 is smallest at s = 0, where it is 0.3
    assert d == pytest.approx(0.3, abs=1e-9) and tc == pytest.approx(1.23, abs=1e-9)


def test_hermite_minimum_is_exact_for_cubics():
    # A cubic relative motion is its own Hermite interpolant: the minimum is exact between
    # samples far apart. r(t) = (t^3 - t, 0.5): |r| is smallest where t^3 - t = 0 -> 0.5.
    t = np.array([0.3, 1.7])
    d = np.stack([t**3 - t, np.full_like(t, 0.5)], axis=1)
    w = np.stack([3 * t**2 - 1, np.zeros_like(t)], axis=1)
    zero = np.zeros_like(d)
    dist, tc = hermite_min_separation(t, zero, zero, d, w)
    assert dist == pytest.approx(0.5, abs=1e-12) and tc == pytest.approx(1.0, abs=1e-9)


def test_single_sample():
    p = np.array([[0.0, 0.0, 0.0]])
    q = np.array([[3.0, 4.0, 0.0]])
    assert hermite_min_separation(np.array([2.0]), p, p, q, p) == (5.0, 2.0)
