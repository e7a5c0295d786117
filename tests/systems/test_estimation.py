"""Peer estimation from timestamped reports: the latency case first (issue 17, item 1)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drake_ca.core.config import EncounterConfig
from drake_ca.core.estimation import (
    ESTIMATORS,
    WHITE_ACCELERATION_PSD_M2_S3,
    PeerEstimate,
    check_estimator,
    kalman_update,
    predict_update,
)
from drake_ca.core.policy import DC, FixedManeuver
from drake_ca.core.sensing import ObservationModel, SensorConfig
from drake_ca.systems.pipeline import MakeUavPipelineDiagram
from drake_ca.systems.plant import STATE_SIZE
from drake_ca.systems.trajectory import straight_plan

V = 16.67
PERIOD = 0.01
R_90_M = 18.55
"""About the committed model's r* at 90 deg: a range the campaign flies."""


def _line(p0, v, t):
    x = np.zeros(STATE_SIZE)
    x[0:2] = np.asarray(p0) + np.asarray(v) * t
    x[6:8] = v
    return x


def _run(observation, *, angle_deg=90.0, range_m=R_90_M, lead_s=2.0, t_end_s=None):
    """Fly UAV A's pipeline alone on the exact straight lines of a standard encounter
    (equal speeds, zero miss) with 100 Hz reports from ``lead_s`` before the separation reaches
    ``range_m`` until the nominal closest approach (or ``t_end_s``); ``(record, t_cross)``."""
    th = math.radians(angle_deg)
    v_a, v_b = np.array([V, 0.0]), V * np.array([math.cos(th), math.sin(th)])
    w = np.linalg.norm(v_b - v_a)
    t_cross = lead_s
    t_cpa = t_cross + range_m / w
    # both meet at the origin at t_cpa (zero miss): p(t) = v (t - t_cpa)
    p_a0, p_b0 = -v_a * t_cpa, -v_b * t_cpa
    config = EncounterConfig()
    diagram, h = MakeUavPipelineDiagram(config=config, policy=FixedManeuver(DC, 20.0), altitude_m=10.0,
                                        nominal_plan=straight_plan(p_a0, v_a), period_s=PERIOD)
    context = diagram.CreateDefaultContext()
    h.SetEncounter(context, nominal_plan=straight_plan(p_a0, v_a), detection_range_m=range_m,
                   observation=observation)
    end = t_cpa if t_end_s is None else t_end_s
    for k in range(int(round(end / PERIOD)) + 1):
        t = k * PERIOD
        context.SetTime(t)
        diagram.GetInputPort("own_state").FixValue(context, _line(p_a0, v_a, t))
        diagram.GetInputPort("peer_state_0").FixValue(context, _line(p_b0, v_b, t))
        diagram.ExecuteForcedEvents(context, publish=False)
        record = h.record(context)
        if record is not None:
            return record, t_cross
    return None, t_cross


def _first_tick_in_range(t_cross: float) -> float:
    # the true separation shrinks through range_m at t_cross: the first tick at or after it
    return math.ceil(t_cross / PERIOD - 1e-9) * PERIOD


# -- the latency case ------------------------------------------------------------------------


def test_latency_hides_the_conflict_without_timestamps():
    # 200 ms old reports at 90 deg: the peer is seen V * 0.2 s = 3.33 m back along its track,
    # which moves the predicted miss by 3.33 m * sin 45 deg = 2.36 m > d_col (2 x 0.5 m arm +
    # hub, about 1 m): no conflict is ever predicted, so no decision before the closest approach
    d_col = EncounterConfig().collision_distance_m
    assert V * 0.2 * math.sin(math.radians(45.0)) > d_col
    record, _ = _run(ObservationModel(sensor=SensorConfig(latency_s=0.2)))
    assert record is None


@pytest.mark.parametrize("estimator", ["predict", "kalman"])
def test_timestamps_restore_the_decision_at_200_ms(estimator):
    record, t_cross = _run(ObservationModel(sensor=SensorConfig(latency_s=0.2), estimator=estimator))
    assert record is not None
    # the estimate is the true current state, so it decides when the true separation reaches r
    assert record.time_s == pytest.approx(_first_tick_in_range(t_cross), abs=1e-9)
    fresh, _ = _run(ObservationModel())
    assert fresh.time_s == pytest.approx(record.time_s, abs=1e-9)
    assert np.allclose(record.inputs, fresh.inputs, atol=1e-9)
    assert record.strategy == fresh.strategy == "dc"


def test_predict_is_bitwise_none_without_latency_or_noise():
    for angle in (30.0, 90.0, 150.0):
        plain, _ = _run(ObservationModel(), angle_deg=angle)
        predicted, _ = _run(ObservationModel(estimator="predict"), angle_deg=angle)
        assert plain is not None and predicted == plain  # every field, bit for bit


def test_dropout_is_bridged_by_prediction():
    # 95 % of the reports lost: without an estimator a decision waits for the next report that
    # gets through; with the prediction it comes at the crossing tick (reports began 2 s before)
    sensor = SensorConfig(dropout_probability=0.95, seed=7)
    bridged, t_cross = _run(ObservationModel(sensor=sensor, estimator="predict"))
    assert bridged.time_s == pytest.approx(_first_tick_in_range(t_cross), abs=1e-9)
    plain, _ = _run(ObservationModel(sensor=sensor))
    assert plain is not None and plain.time_s > bridged.time_s


# -- the estimators, against independent arithmetic -------------------------------------------


def test_prediction_is_exact_for_straight_flight():
    est = predict_update(None, sample_time_s=1.0, position=(1.0, 2.0), velocity=(3.0, -4.0))
    p, v = est.at(1.5)
    assert p.tolist() == [2.5, 0.0] and v.tolist() == [3.0, -4.0]  # (1 + 1.5, 2 - 2)
    p, v = est.at(1.0)
    assert p.tolist() == [1.0, 2.0]  # the report itself, bit for bit


def test_kalman_on_noise_free_reports_is_the_report():
    # R = 0: the gain is the identity, so the filter follows the reports exactly
    est = None
    for k in range(5):
        t = 0.01 * k
        est = kalman_update(est, sample_time_s=t, position=(10.0 + 5.0 * t, -3.0),
                            velocity=(5.0, 0.0), position_std_m=0.0, velocity_std_m_s=0.0)
    p, v = est.at(0.04 + 0.2)
    assert np.allclose(p, [10.0 + 5.0 * 0.24, -3.0], atol=1e-12)
    assert np.allclose(v, [5.0, 0.0], atol=1e-12)


@pytest.mark.slow  # about 2 s
def test_kalman_converges_on_a_noisy_straight_track():
    # sigma_p = sigma_v = 0.1, 100 Hz reports for 1 s of straight flight, 80 seeded tracks.
    # Velocity bound, independently: a velocity alone as a random walk of variance q dt per
    # report, measured with variance s^2, has the steady-state posterior variance P solving
    # P = (P + q dt) s^2 / (P + q dt + s^2), i.e. P^2 + q dt P - q dt s^2 = 0; the position
    # reports only add information, and the true track has no process noise, so the filter's
    # velocity error is below sqrt(P) (0.052 m/s; 10 % slack for 160 samples). Position: the
    # posterior never exceeds one report's variance; with 100 fused reports it is far below,
    # so half the raw noise is a bound that a filter not fusing would fail.
    sp, sv = 0.1, 0.1
    qdt = WHITE_ACCELERATION_PSD_M2_S3 * 0.01
    p_steady = (-qdt + math.sqrt(qdt**2 + 4.0 * qdt * sv**2)) / 2.0
    p_true0, v_true = np.array([-20.0, 5.0]), np.array([12.0, -9.0])
    rng = np.random.default_rng(17)
    errs_p, errs_v = [], []
    for _ in range(80):
        est = None
        for k in range(101):
            t = 0.01 * k
            est = kalman_update(est, sample_time_s=t,
                                position=p_true0 + v_true * t + sp * rng.standard_normal(2),
                                velocity=v_true + sv * rng.standard_normal(2),
                                position_std_m=sp, velocity_std_m_s=sv)
        p, v = est.at(1.0)
        errs_p.append(p - (p_true0 + v_true * 1.0))
        errs_v.append(v - v_true)
    rms_p = math.sqrt(np.mean(np.square(errs_p)))
    rms_v = math.sqrt(np.mean(np.square(errs_v)))
    assert rms_p < 0.5 * sp
    assert rms_v < 1.1 * math.sqrt(p_steady) < 0.6 * sv
    assert abs(np.mean(errs_p)) < 0.01 and abs(np.mean(errs_v)) < 0.01  # unbiased


def test_kalman_bridges_a_gap_by_prediction():
    est = kalman_update(None, sample_time_s=0.0, position=(0.0, 0.0), velocity=(10.0, 0.0),
                        position_std_m=0.1, velocity_std_m_s=0.1)
    assert isinstance(est, PeerEstimate)
    p, _ = est.at(0.5)
    assert np.allclose(p, [5.0, 0.0])
    again = kalman_update(est, sample_time_s=0.0, position=(9.0, 9.0), velocity=(0.0, 0.0),
                          position_std_m=0.1, velocity_std_m_s=0.1)
    assert again is est  # a repeated sample time is not fused twice


def test_estimator_is_validated_with_one_line():
    assert ESTIMATORS == ("none", "predict", "kalman")
    with pytest.raises(ValueError, match=r"^estimator='ekf' is not allowed; use one of "):
        ObservationModel(estimator="ekf")
    with pytest.raises(ValueError, match="estimator"):
        check_estimator("Kalman")
