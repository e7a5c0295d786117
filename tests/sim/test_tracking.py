"""Closed-loop tracking: straight flight, a flyable and an unflyable DC maneuver, bad inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.trajectories import PiecewisePolynomial

from drake_ca.core.config import VehicleConfig
from drake_ca.sim.tracking import (
    TrackingResult,
    dc_test_maneuver,
    simulate_tracking,
    straight_trajectory,
    unflyable,
)

SPEED = VehicleConfig().cruise_speed_m_s


def test_straight_flight_tracks_within_a_centimetre():
    result = simulate_tracking(straight_trajectory(speed_m_s=SPEED, duration_s=3.0))
    assert not result.diverged
    assert result.max_error_m < 0.01
    assert result.peak_rotor_fraction == pytest.approx(0.125, rel=1e-6)
    assert result.saturated_time_fraction == 0.0
    assert result.simulated_time_s == pytest.approx(4.0)
    assert not unflyable(result)


def test_diagonal_straight_flight_in_3d():
    traj = PiecewisePolynomial.FirstOrderHold(
        [0.0, 2.0], np.array([[0.0, 20.0], [0.0, -20.0], [5.0, 6.0]]))
    result = simulate_tracking(traj)
    assert result.max_error_m < 0.01


def test_gentle_dc_maneuver_is_flyable():
    traj = dc_test_maneuver(phi_deg=10.0, tau_s=1.0, speed_m_s=SPEED)
    result = simulate_tracking(traj)
    assert not result.diverged
    assert result.max_error_m < 0.1
    assert not unflyable(result)


def test_aggressive_dc_maneuver_is_unflyable():
    traj = dc_test_maneuver(phi_deg=30.0, tau_s=0.1, speed_m_s=SPEED)
    result = simulate_tracking(traj)
    assert result.max_error_m > 0.355 or result.diverged
    assert unflyable(result)
    assert result.peak_rotor_fraction > 0.99


@pytest.mark.slow
def test_dc_30_deg_tau_3_tracks_within_10_cm():
    traj = dc_test_maneuver(phi_deg=30.0, tau_s=3.0, speed_m_s=SPEED)
    result = simulate_tracking(traj)
    assert result.max_error_m < 0.1


def test_unflyable_threshold_and_divergence():
    base = dict(max_horizontal_error_m=0.0, reason="", peak_rotor_fraction=0.1,
                saturated_time_fraction=0.0, max_tilt_deg=0.0, simulated_time_s=1.0,
                wall_time_s=0.1, num_samples=10)
    assert not unflyable(TrackingResult(max_error_m=0.3, diverged=False, **base))
    assert unflyable(TrackingResult(max_error_m=0.4, diverged=False, **base))
    assert unflyable(TrackingResult(max_error_m=0.0, diverged=True, **base))
    assert unflyable(TrackingResult(max_error_m=math.nan, diverged=False, **base))
    assert not unflyable(TrackingResult(max_error_m=0.4, diverged=False, **base), threshold_m=0.5)


def test_divergence_is_reported_not_raised():
    # A tiny divergence bound: the monitor stops the run early and reports it.
    traj = dc_test_maneuver(phi_deg=30.0, tau_s=0.1, speed_m_s=SPEED)
    result = simulate_tracking(traj, divergence_bound_m=0.05)
    assert result.diverged and "above" in result.reason
    assert result.simulated_time_s < traj.end_time()


def test_non_finite_trajectory_raises_value_error():
    bad = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.array([[0.0, np.inf], [0.0, 0.0]]))
    with pytest.raises(ValueError, match="not finite"):
        simulate_tracking(bad)


def test_bad_arguments_raise_value_error():
    traj = straight_trajectory(speed_m_s=SPEED, duration_s=1.0)
    with pytest.raises(ValueError, match="t_end_s"):
        simulate_tracking(traj, t_end_s=-1.0)
    with pytest.raises(ValueError, match="accuracy"):
        simulate_tracking(traj, accuracy=0.0)


@pytest.mark.parametrize("strategy,index", [("dc", 171), ("dc", 210), ("dc", 749),
                                            ("sc", 186), ("sc", 387), ("sc", 700)])
def test_committed_flyability_rows_are_reproduced(strategy, index):
    # Rows within ~15 % of the 0.355 m threshold: the simulation speed-ups must not move the
    # ground truth of the committed classifier data (same label and error to 1e-9 m).
    from pathlib import Path

    from drake_ca.flyability.samples import read_csv, simulate_sample

    path = Path(__file__).resolve().parents[2] / "training" / "data" / f"flyability_{strategy}.csv"
    data = read_csv(path)
    i = int(np.flatnonzero(np.asarray(data["index"]) == index)[0])
    params = {"strategy": strategy, "v1_m_s": float(data["v1_m_s"][i]),
              "magnitude": float(data["magnitude"][i]), "tau_s": float(data["tau_s"][i]),
              "role": int(data["role"][i]), "controller": str(data["controller"][i])}
    assert params["controller"] == "pd"  # files without the column were flown by pd
    row = simulate_sample(params)
    assert row["label"] == int(data["label"][i])
    assert row["max_tracking_error_m"] == pytest.approx(float(data["max_tracking_error_m"][i]),
                                                        abs=1e-9)
