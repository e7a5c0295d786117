"""plan_escape's ``reverse_fully``: a reversal pushes until the motion against the sense stops; and
evaluate_with_velocity is the two evaluate calls, bit for bit."""

import numpy as np
import pytest

from drake_ca.core.vertical.escape import evaluate, evaluate_with_velocity, plan_escape


def _peak(reverse_fully):
    # climbing at 9 m/s, reversed to descend at 0.9 g with the closest approach 0.07 s ahead
    esc = plan_escape(t0_s=0.0, z0_m=10.0, vz0_m_s=9.0, az0_m_s2=0.0, sense=-1, push_m_s2=8.83,
                      brake_m_s2=1.5, t_cpa_s=0.07, reaction_s=0.0, hold_s=0.0, cruise_altitude_m=10.0,
                      band_m=8.0, reverse_fully=reverse_fully)
    c = np.zeros((len(esc.z_coefficients), 8, 3))
    c[:, :, 2] = esc.z_coefficients
    z = evaluate(esc.breaks_s, c, np.linspace(esc.breaks_s[0], esc.breaks_s[-1], 4001))[:, 2]
    return float(z.max()), float(z[-1])


def test_a_full_reversal_stops_the_climb_at_the_push():
    peak, end = _peak(True)
    assert peak == pytest.approx(10.0 + 9.0**2 / (2 * 8.83), abs=1e-3) and end == pytest.approx(10.0)
    # the default leaves the climb to the braking: far past the band (the monitor's early escape uses the above)
    assert _peak(False)[0] > 18.0


def test_value_and_velocity_in_one_call_are_the_two_calls_bits():
    rng = np.random.default_rng(5)
    for segments in (1, 4, 5):
        breaks = np.cumsum(np.r_[0.3, rng.uniform(0.05, 1.0, segments)])
        coeffs = rng.standard_normal((segments, 8, 3))
        t = np.r_[rng.uniform(breaks[0] - 1.0, breaks[-1] + 1.0, 200), breaks]
        p, v = evaluate_with_velocity(breaks, coeffs, t)
        assert p.tobytes() == evaluate(breaks, coeffs, t).tobytes()
        assert v.tobytes() == evaluate(breaks, coeffs, t, 1).tobytes()
        for one in t[:20]:  # the monitor's single-time calls
            p1, v1 = evaluate_with_velocity(breaks, coeffs, [one])
            assert p1.tobytes() == evaluate(breaks, coeffs, [one]).tobytes()
            assert v1.tobytes() == evaluate(breaks, coeffs, [one], 1).tobytes()
