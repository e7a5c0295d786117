"""Traffic scenarios (core/traffic): the geometry checked by hand, and the bad input refused."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drake_ca.core.encounter import standard_encounter
from drake_ca.core.errors import InputError
from drake_ca.core.traffic import (
    SETTLE_S,
    circle,
    closest_approaches,
    conflict_pairs,
    random_traffic,
    streams,
)

V, D_COL = 16.67, 1.42
KW = dict(speed_m_s=V, collision_distance_m=D_COL)


@pytest.mark.parametrize("n", [3, 4, 6, 8, 12, 16])
def test_every_pair_of_a_circle_meets_at_the_centre_at_the_same_time(n):
    s = circle(n, 60.0, **KW)
    assert s.n == n and len(set(s.names)) == n
    np.testing.assert_allclose(np.linalg.norm(s.positions, axis=1), 60.0, rtol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(s.velocities, axis=1), V, rtol=1e-15)
    # each flies towards the centre: velocity antiparallel to position
    np.testing.assert_allclose(s.velocities / V, -s.positions / 60.0, atol=1e-15)
    # the centre reached at R / V by every UAV, the antipodal point at 2 R / V
    np.testing.assert_allclose(s.positions + s.velocities * (60.0 / V), 0.0, atol=1e-12)
    np.testing.assert_allclose(s.positions + s.velocities * s.flight_time_s, -s.positions, atol=1e-12)
    pairs, t, d = closest_approaches(s)
    assert len(pairs) == n * (n - 1) // 2
    np.testing.assert_allclose(t, 60.0 / V, rtol=1e-12)
    assert np.all(d < 1e-9)
    assert len(conflict_pairs(s, D_COL)) == n * (n - 1) // 2
    # neighbours 2 R sin(pi / n) apart, by hand
    gaps = np.linalg.norm(s.positions - np.roll(s.positions, 1, axis=0), axis=1)
    np.testing.assert_allclose(gaps, 2 * 60.0 * math.sin(math.pi / n), rtol=1e-12)
    assert s.t_end_s == pytest.approx(2 * 60.0 / V + SETTLE_S)


def test_a_two_uav_circle_is_the_head_on_encounter_bit_for_bit():
    s = circle(2, 50.0, **KW)
    enc = standard_encounter(180.0, 100.0, speed_m_s=V)
    assert np.array_equal(s.positions, np.stack([enc.p_a, enc.p_b]))
    assert np.array_equal(s.velocities, np.stack([enc.v_a, enc.v_b]))


def test_a_circle_too_small_for_its_uavs_is_refused():
    n = 12
    need = D_COL / (2 * math.sin(math.pi / n))
    circle(n, need * 1.0001, **KW)
    with pytest.raises(InputError, match=r"closer than d_col = 1.42 m; use --radius >= 2.743"):
        circle(n, need * 0.999, **KW)
    with pytest.raises(InputError, match="--uavs"):
        circle(1, 50.0, **KW)


def test_streams_meet_pairwise_at_the_crossing():
    s = streams(7, spacing_m=20.0, angle_deg=90.0, lead_m=60.0, **KW)
    assert s.parameters["stream_a"] == 4 and s.parameters["stream_b"] == 3
    a, b = s.positions[:4], s.positions[4:]
    np.testing.assert_allclose(a[:, 1], 0.0, atol=1e-12)  # stream A on the x axis, along +x
    np.testing.assert_allclose(np.diff(a[:, 0]), -20.0)
    np.testing.assert_allclose(b[:, 0], 0.0, atol=1e-12)  # stream B on the y axis, along +y
    np.testing.assert_allclose(np.diff(b[:, 1]), -20.0)
    # the k-th of each stream reaches the crossing at (60 + 20 k) / V: only those pairs conflict
    assert conflict_pairs(s, D_COL) == [(0, 4), (1, 5), (2, 6)]
    pairs, t, d = closest_approaches(s)
    row = [list(p) for p in pairs].index([1, 5])
    assert t[row] == pytest.approx(80.0 / V) and d[row] < 1e-9
    with pytest.raises(InputError, match="--spacing"):
        streams(4, spacing_m=1.0, **KW)


def test_random_traffic_stays_in_its_box_and_is_seeded():
    s = random_traffic(12, density_per_km2=50.0, flight_time_s=10.0, seed=4, **KW)
    half = s.parameters["box_side_m"] / 2
    assert s.parameters["box_side_m"] == pytest.approx(1000 * math.sqrt(12 / 50.0))
    dest = s.positions + s.velocities * 10.0
    assert np.all(np.abs(s.positions) <= half) and np.all(np.abs(dest) <= half)
    np.testing.assert_allclose(np.linalg.norm(s.velocities, axis=1), V)
    gaps = np.linalg.norm(s.positions[:, None] - s.positions[None], axis=-1) + np.eye(12) * 1e9
    assert gaps.min() >= D_COL
    again = random_traffic(12, density_per_km2=50.0, flight_time_s=10.0, seed=4, **KW)
    assert np.array_equal(s.positions, again.positions)
    other = random_traffic(12, density_per_km2=50.0, flight_time_s=10.0, seed=5, **KW)
    assert not np.array_equal(s.positions, other.positions)


def test_a_density_whose_box_cannot_hold_a_flight_is_refused():
    # 4 UAVs at 144 per km^2: a box of 166.7 m, the flight 166.7 m long
    random_traffic(4, density_per_km2=143.0, flight_time_s=10.0, seed=0, **KW)
    with pytest.raises(InputError, match=r"--density=500 .* shorter than one flight"):
        random_traffic(4, density_per_km2=500.0, flight_time_s=10.0, seed=0, **KW)
