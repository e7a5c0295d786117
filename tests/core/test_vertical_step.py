"""The step profile of the vertical strategy: its altitude from constant accelerations
integrated independently, exact 3-D d_min against dense sampling, the band, the closed-form
rotor predicate against the flat inverse, coherent roles, and a head-on range from kinematics."""

import numpy as np
import pytest
from numpy.polynomial import polynomial as npoly

from drake_ca.core.detection import detection_ranges
from drake_ca.core.encounter import Encounter, standard_encounter
from drake_ca.core.flat_inverse import plan_derivatives, plan_rotor_thrusts
from drake_ca.core.lateral.flyability import PLANT_YAW_ALONG_X_RAD
from drake_ca.core.maneuvers import decision_context
from drake_ca.core.separation import minimum_separation
from drake_ca.core.vertical.flyability import VerticalFlyability
from drake_ca.core.vertical.plan import (
    VerticalManeuverBatch,
    plan_vertical,
    single_uav_vertical_maneuver,
)
from drake_ca.core.vertical.step import SMOOTHSTEP_PEAK_CURVATURE, step_push
from tests.legacy_vc import legacy_vc

STEP = legacy_vc(vertical_profile="step")
LEVEL = legacy_vc(vertical_profile="step", vertical_roles="climb/level", brake_ratio=4.0,
                                hold_factor=1.5, altitude_band_m=6.0)
G = 9.81


def _poly_eval(coeffs, breaks, t):
    seg = np.clip(np.searchsorted(breaks, t, side="right") - 1, 0, len(breaks) - 2)
    s = (t - breaks[seg]) / np.diff(breaks)[seg]
    out = np.empty((t.size, coeffs.shape[-1]))
    for k in range(coeffs.shape[0]):
        sel = seg == k
        for d in range(coeffs.shape[-1]):
            out[sel, d] = npoly.polyval(s[sel], coeffs[k, :, d])
    return out


def _altitude_by_integration(a_push, tau, t_r, config, t):
    """z(t) from the profile's definition, by integrating piecewise-constant accelerations
    (push a, brake -a/kappa, hold 0) and then a rest-to-rest return whose peak acceleration is
    a/kappa: written from the docstring's table, not from the code's coefficients."""
    k = config.brake_ratio
    f = min(1.0, np.sqrt(2 * config.altitude_band_m / ((1 + k) * a_push * tau**2))) if a_push > 0 else 1.0
    t_push, t_brake = f * tau, k * f * tau
    v1 = a_push * t_push
    z1 = 0.5 * a_push * t_push**2
    z2 = z1 + v1 * t_brake - 0.5 * (a_push / k) * t_brake**2
    hold = (max(1 - (1 + k) * f, 0) + config.hold_factor) * tau
    # rest-to-rest septic return from z2 with peak |z''| = a/kappa: duration from its curvature
    c = 7.513188404399  # max |S''| of 35s^4-84s^5+70s^6-20s^7, by hand from S''' roots
    t_ret = np.sqrt(c * z2 / (a_push / k)) if a_push > 0 else 1.0
    e = np.cumsum([0.0, t_r, t_push, t_brake, hold, t_ret])
    z = np.zeros_like(t)
    m = (t >= e[1]) & (t < e[2])
    z[m] = 0.5 * a_push * (t[m] - e[1]) ** 2
    m = (t >= e[2]) & (t < e[3])
    z[m] = z1 + v1 * (t[m] - e[2]) - 0.5 * (a_push / k) * (t[m] - e[2]) ** 2
    z[(t >= e[3]) & (t < e[4])] = z2
    m = (t >= e[4]) & (t < e[5])
    s = (t[m] - e[4]) / t_ret
    z[m] = z2 * (1 - (35 * s**4 - 84 * s**5 + 70 * s**6 - 20 * s**7))
    return z, e


def test_smoothstep_peak_curvature_by_hand():
    # S''' = 840 s (1 - s)^3 ... roots of 1 - 6s + 10s^2 - 5s^3 in [0, 1]: s = (5 - sqrt 5) / 10.
    s = (5 - np.sqrt(5)) / 10
    assert SMOOTHSTEP_PEAK_CURVATURE == pytest.approx(abs(420 * s**2 - 1680 * s**3 + 2100 * s**4 - 840 * s**5),
                                                      rel=1e-12)


@pytest.mark.parametrize("config", [STEP, LEVEL], ids=["step", "level"])
@pytest.mark.parametrize("tau", [0.2, 0.26, 1.0, 4.0])
@pytest.mark.parametrize("mag", [0.3, 2.0, 5.0])
def test_altitude_is_the_integrated_profile_inside_the_band(config, tau, mag):
    if mag > config.magnitude_bound:
        pytest.skip("magnitude outside this configuration's range")
    breaks, coeffs = single_uav_vertical_maneuver(speed_m_s=16.67, magnitude=mag, tau_s=tau, role=1.0, config=config)
    t = np.linspace(0.0, breaks[-1] * (1 - 1e-12), 30_001)
    z = _poly_eval(coeffs, breaks, t)[:, 2]
    z_ref, edges = _altitude_by_integration(mag * G, tau, config.reaction_time_s, config, t)
    np.testing.assert_allclose(breaks, edges, rtol=1e-12)
    np.testing.assert_allclose(z, z_ref, atol=1e-9 * max(1.0, z_ref.max()))
    assert z.max() <= config.altitude_band_m * (1 + 1e-12) and z.min() >= -1e-12
    end = plan_derivatives(breaks, coeffs, [breaks[-1]], (0, 1, 2))
    assert np.allclose([end[0][0, 2], end[1][0, 2], end[2][0, 2]], 0.0, atol=1e-9)
    # Held through the closest approach: still above its t3 value until t3 + hold_factor tau.
    t3 = config.reaction_time_s + tau
    z3 = _poly_eval(coeffs, breaks, np.array([t3]))[0, 2]
    later = _poly_eval(coeffs, breaks, np.linspace(t3, t3 + config.hold_factor * tau, 200))[:, 2]
    assert np.all(later >= z3 - 1e-12)


@pytest.mark.parametrize("role", [1.0, -1.0])
@pytest.mark.parametrize("tau", [0.22, 1.5])
def test_rotor_predicate_matches_the_flat_inverse(role, tau):
    """The closed-form a_z range gives the same extremes of the four rotor thrusts as the flat
    inverse of the 3-D plan sampled densely (level vehicle: four equal thrusts)."""
    veh = STEP.vehicle
    fly = VerticalFlyability(STEP)
    for mag in (0.5, 3.0, 5.0):
        breaks, coeffs = single_uav_vertical_maneuver(speed_m_s=16.67, magnitude=mag, tau_s=tau, role=role,
                                                      config=STEP)
        times = np.sort(np.concatenate([np.linspace(0.0, breaks[-1], 20_001), breaks[1:-1] + 1e-9,
                                        breaks[1:-1] - 1e-9]))
        u = plan_rotor_thrusts(breaks, coeffs, vehicle=veh, yaw_rad=PLANT_YAW_ALONG_X_RAD, times=times)
        assert np.allclose(u, u[:, :1], atol=1e-9)
        lo, hi = fly.thrust_fractions(mag, tau, role)
        assert u.min() / veh.max_rotor_thrust_n == pytest.approx(float(lo), abs=1e-6)
        assert u.max() / veh.max_rotor_thrust_n == pytest.approx(float(hi), abs=1e-6)


def test_predicate_vetoes_pushes_beyond_the_rotors():
    """Climber: rotors at 2 m g allow 7 g; braking by cutting thrust allows kappa g of push."""
    loose = legacy_vc(vertical_profile="step", max_push_g=10.0, brake_ratio=9.0)
    fly = VerticalFlyability(loose)
    ok = fly(np.full(4, 3), 16.67, np.array([6.9, 7.1, 2.0, 0.5]), 0.3, np.array([1.0, 1.0, -1.0, -1.0]))
    assert ok.tolist() == [True, False, True, True]
    tight = VerticalFlyability(legacy_vc(vertical_profile="step", brake_ratio=4.0))
    assert tight(3, 16.67, np.array([3.9, 4.1]), 0.3, 1.0).tolist() == [True, False]


def _sampled_dmin(enc, i, plan):
    breaks = plan.context.breaks_s[i]
    t = np.linspace(0.0, breaks[-1] + 20.0, 400_001)
    dz = np.zeros_like(t)
    for off, sign in ((plan.offset_a[i, 2], -1.0), (plan.offset_b[i, 2], 1.0)):
        inside = t < breaks[-1]
        dz[inside] += sign * off * _poly_eval(plan.bump[i][..., None], breaks, t[inside])[:, 0]
    rel = (enc.p_b[i] - enc.p_a[i])[None, :] + (enc.v_b[i] - enc.v_a[i])[None, :] * t[:, None]
    return np.sqrt(np.sum(rel**2, axis=1) + dz**2).min()


def test_exact_dmin_matches_dense_sampling():
    angles = np.array([3.0, 20.0, 60.0, 90.0, 135.0, 180.0, 180.0])
    ranges = np.array([1.7, 3.5, 6.0, 8.2, 10.0, 11.3, 13.0])
    enc = standard_encounter(angles, ranges, speed_m_s=16.67)
    ctx = decision_context(enc, detection_range_m=ranges, config=STEP)
    plan = plan_vertical(ctx, np.array([5.0, 1.0, 5.0, 3.0, 5.0, 5.0, 0.7]), config=STEP)
    d = minimum_separation(plan)
    for i in range(angles.size):
        ref = _sampled_dmin(enc, i, plan)
        assert d[i] <= ref + 1e-9
        assert d[i] == pytest.approx(ref, abs=2e-4)


def test_both_uavs_compute_equal_magnitudes_and_complementary_roles():
    rng = np.random.default_rng(3)
    n = 300
    ang = rng.uniform(1.0, 180.0, n)
    r = rng.uniform(2.0, 15.0, n)
    enc = standard_encounter(ang, r, speed_m_s=16.67)
    swapped = Encounter(enc.p_b, enc.v_b, enc.p_a, enc.v_a)
    mag = rng.uniform(0.0, 5.0, n)
    p1 = plan_vertical(decision_context(enc, detection_range_m=r, config=STEP), mag, config=STEP)
    p2 = plan_vertical(decision_context(swapped, detection_range_m=r, config=STEP), mag, config=STEP)
    act = p1.context.active
    assert np.array_equal(act, p2.context.active) and act.mean() > 0.5
    assert np.array_equal(p1.role_a[act], p2.role_b[act]) and np.array_equal(p1.role_a[act], -p1.role_b[act])
    assert np.array_equal(p1.offset_a[act], p2.offset_b[act])
    assert np.array_equal(p1.context.breaks_s[act], p2.context.breaks_s[act])


def test_head_on_range_from_constant_acceleration_kinematics():
    """Head-on, both push through the closest approach (f = 1 there): the vertical gap grows as
    A (t - t_r)^2 / 2 (A = a_c + a_d) until t3 = r / closing speed, then the pair brakes at A / kappa
    while the horizontal gap is closing (t3 - t). The smallest r whose minimum 3-D distance, on a
    dense time grid of that formula, is >= d_col + margin (bisection) is r* of the 5 g maneuver."""
    a_c, a_d, k, t_r = 5.0 * G, 0.9 * G, STEP.brake_ratio, STEP.reaction_time_s
    d_req = STEP.required_separation_m
    closing = 2 * STEP.speed_m_s

    def d_min(r):
        t3 = r / closing
        tau = t3 - t_r
        t = np.linspace(t_r, t3 + k * tau, 200_001)
        s = np.maximum(t - t3, 0.0)
        push = np.minimum(t, t3) - t_r
        dz = 0.5 * (a_c + a_d) * push**2 + (a_c + a_d) * tau * s - 0.5 * (a_c + a_d) / k * s**2
        return np.sqrt((closing * (t3 - t)) ** 2 + dz**2).min()

    lo, hi = 5.0, 20.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if d_min(mid) >= d_req else (mid, hi)
    assert step_push(5.0, hi / closing - t_r, STEP)[2] == 1.0  # the push is not cut short by the band
    r = detection_ranges(VerticalManeuverBatch([5.0], config=STEP), [180.0], config=STEP,
                         flyability=VerticalFlyability(STEP)).r_star_m[0, 0]
    assert r == pytest.approx(hi, abs=0.01)


@pytest.mark.parametrize("kwargs,message", [
    ({"vertical_profile": "ramp"}, "vertical_profile='ramp' is not allowed; use one of bump, step"),
    ({"max_push_g": 0.0}, "max_push_g=0 is outside the allowed range (0, 20]"),
    ({"descent_push_g": 1.5}, "descent_push_g=1.5 is outside the allowed range (0, 1]"),
    ({"brake_ratio": 0.5}, "brake_ratio=0.5 is outside the allowed range [1, 20]"),
    ({"hold_factor": 0.0}, "hold_factor=0 is outside the allowed range (0, 10]"),
    ({"altitude_band_m": -1.0}, "altitude_band_m=-1 is outside the allowed range (0, inf)"),
])
def test_bad_values_give_one_line_errors(kwargs, message):
    with pytest.raises(ValueError) as err:
        legacy_vc(vertical_profile=kwargs.pop("vertical_profile", "step"), **kwargs)
    assert message in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(ValueError, match=r"magnitude \(vertical push, g\)=6 is outside the allowed range \[0, 5\]"):
        VerticalManeuverBatch([6.0], config=STEP)
