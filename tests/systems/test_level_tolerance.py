"""The levels' tests of vertical states under sensor noise (:class:`CruiseTolerance`).

With perfect sensing a UAV at cruise is exactly there; under noise its peers read its altitude and
climb rate with the sensor's std, and the perfect-sensing thresholds (0.1 m, 0.1 m/s) are one std
of the nominal sensor (0.1 m, 0.1 m/s): about a third of the reports of a UAV at rest at cruise
read "off cruise", and two UAVs then disagree on which of them climbs. Expected rates here come
from the normal distribution (scipy), not from the code.
"""

import math

import numpy as np
import pytest
from scipy.stats import norm

from drake_ca.core.sensing import ProtocolConfig, SensorConfig, levels_for_sensor
from drake_ca.systems.level_escape import (
    AT_CRUISE_M,
    EXACT,
    TIE_VZ_M_S,
    CruiseTolerance,
    View,
    at_cruise,
    escape_sense,
)

ALT_M = 30.0
SIGMA = 0.1  # the nominal sensor's std, altitude (m) and climb rate (m/s)


def test_the_tolerance_is_five_sigma_or_the_perfect_sensing_threshold():
    assert CruiseTolerance.for_noise(0.0, 0.0) == EXACT == CruiseTolerance(altitude_m=0.1, leaving_m_s=0.1, climb_m_s=0.5)
    assert CruiseTolerance.for_noise(0.1, 0.1) == CruiseTolerance(altitude_m=0.5, leaving_m_s=0.5, climb_m_s=0.5)
    assert CruiseTolerance.for_noise(0.01, 0.2) == CruiseTolerance(altitude_m=0.1, leaving_m_s=1.0, climb_m_s=1.0)


def test_the_protocol_takes_the_sensors_noise_and_keeps_a_larger_allowance():
    levels = ProtocolConfig(levels=True)
    assert levels_for_sensor(levels, SensorConfig(), "none") is levels
    nominal = SensorConfig(position_noise_std_m=0.1, velocity_noise_std_m_s=0.1, latency_s=0.05)
    p = levels_for_sensor(levels, nominal, "predict")  # the report carried over 50 ms by a noisy climb rate
    assert p.level_noise_std_m == pytest.approx(math.sqrt(0.1**2 + (0.1 * 0.05) ** 2), rel=1e-12)
    assert p.level_noise_std_m_s == 0.1
    assert levels_for_sensor(levels, nominal, "none").level_noise_std_m == 0.1
    wide = ProtocolConfig(levels=True, level_noise_std_m=0.3, level_noise_std_m_s=0.3)
    assert levels_for_sensor(wide, nominal, "predict") is wide


def test_a_peer_at_rest_at_cruise_reads_at_cruise_on_every_noisy_report_with_the_tolerance():
    rng = np.random.default_rng(7)
    m = 20_000
    z = ALT_M + SIGMA * rng.standard_normal(m)
    vz = SIGMA * rng.standard_normal(m)
    exact = np.mean([not at_cruise(a, b, ALT_M) for a, b in zip(z, vz, strict=True)])
    # independent: P(|N| > 1 sigma) for the altitude; the climb rate's 5 sigma is all but never out
    expected = 1.0 - (1.0 - 2.0 * norm.sf(AT_CRUISE_M / SIGMA)) * (1.0 - 2.0 * norm.sf(0.5 / SIGMA))
    assert exact == pytest.approx(expected, abs=4.0 * math.sqrt(expected * (1 - expected) / m))
    tol = CruiseTolerance.for_noise(SIGMA, SIGMA)
    # 5 sigma on both: P(out) ~ 1.2e-6 per report, so none of 20,000
    assert not any(not at_cruise(a, b, ALT_M, tol) for a, b in zip(z, vz, strict=True))


def test_two_level_uavs_agree_on_who_climbs_from_their_noisy_views_with_the_tolerance():
    """A at 90 deg and B at 270 deg head-on (courses far from the 0 / 2 pi wrap, so the order is
    stable under the course noise); each sees itself exactly and the other through the sensor."""
    rng = np.random.default_rng(11)
    own = {"A": (np.array([0.0, 0.0, ALT_M]), np.array([0.0, 10.0, 0.0])),
           "B": (np.array([0.5, 30.0, ALT_M]), np.array([0.0, -10.0, 0.0]))}

    def sense(me, other, tol):
        p, v = own[other]
        noisy_p, noisy_v = p + SIGMA * rng.standard_normal(3), v + SIGMA * rng.standard_normal(3)
        view = View(np.array([own[me][0], noisy_p]), np.array([own[me][1], noisy_v]), (None, 0))
        return escape_sense(view, 1, ALT_M, tol)

    def disagreements(tol, m=4000):
        return sum(sense("A", "B", tol) == sense("B", "A", tol) for _ in range(m))

    # independent lower bound: with the exact thresholds each noisy altitude outside 0.1 m sets the
    # sense by its sign alone, and the two readings' signs are independent
    assert disagreements(EXACT) > 0.1 * 4000
    assert TIE_VZ_M_S == AT_CRUISE_M == SIGMA
    assert disagreements(CruiseTolerance.for_noise(SIGMA, SIGMA)) == 0
