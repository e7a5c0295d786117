"""The sampled lateral + vertical measurement (drake_ca.evaluation.combined_vertical).

Expected values come from the exact, independently written code paths: the vertical step's r*
with its closed-form rotor predicate (VerticalFlyability), the committed DC r* with the committed
flat veto, the exact d_min of drake_ca.core.separation, the 3-D flat inverse of one part's plan
(plan_rotor_thrusts on its own coefficients), and u_i = m (g + a_z) / 4 for a level vehicle.
"""

from __future__ import annotations

import numpy as np
import pytest

from drake_ca.core.detection import detection_ranges
from drake_ca.core.flat_inverse import plan_rotor_thrusts
from drake_ca.core.lateral.flyability import PLANT_YAW_ALONG_X_RAD, committed_veto
from drake_ca.core.maneuvers import trajectory_coefficients
from drake_ca.core.minsnap import evaluate
from drake_ca.core.policy import DC
from drake_ca.core.separation import minimum_separation
from drake_ca.core.vertical.flyability import VerticalFlyability
from drake_ca.core.vertical.plan import VerticalManeuverBatch
from drake_ca.core.vertical.step import step_acceleration_range
from drake_ca.evaluation.combined_vertical import (
    CombinedVerticalSampling,
    combined_vertical_optimum,
    minimum_separation_sampled,
    plans,
    profile_values,
    rotor_thrusts,
    smallest_ranges,
    step_config,
    thrust_sample_times,
)
from drake_ca.evaluation.offline import maneuver_ranges

CFG = step_config()


def test_without_heading_change_it_reproduces_the_vertical_step_r_star():
    exact = detection_ranges(VerticalManeuverBatch([5.0], config=CFG), [180.0], config=CFG,
                             flyability=VerticalFlyability(CFG)).r_star_m[0, 0]
    assert exact == pytest.approx(11.264, abs=0.002)  # docs/vertical.md, step, 5 g, head-on
    assert smallest_ranges(180.0, [5.0], [0.0])[0] == pytest.approx(exact, abs=0.02)


def test_without_push_it_reproduces_the_committed_dc_r_star():
    # 5.991 deg is grid_optimum's DC optimum at 90 deg under the committed veto (16.897 m)
    exact = maneuver_ranges([DC], [5.991], [90.0], flyability=committed_veto())[0, 0]
    assert exact == pytest.approx(16.897, abs=0.002)
    assert smallest_ranges(90.0, [0.0], [5.991])[0] == pytest.approx(exact, abs=0.05)


def test_profile_values_match_the_min_snap_evaluation():
    ctx, lat, ver = plans(90.0, np.array([12.0]), np.array([3.0]), np.array([7.5]), CFG)
    t = np.linspace(lat.context.breaks_s[0, 0] + 1e-6, lat.context.breaks_s[0, -1] - 1e-6, 301)[None, :]
    for k in range(5):
        ref = evaluate(lat.context.breaks_s[0], lat.bump[0][..., None], t[0], derivative=k)[:, 0]
        assert np.allclose(profile_values(lat.context.breaks_s, lat.bump, t, k)[0], ref, rtol=1e-9, atol=1e-9)
    # outside the plan every derivative is 0 (the UAV is on its line)
    assert np.all(profile_values(ver.context.breaks_s, ver.bump, ver.context.breaks_s[:, :1] - 0.1, 0) == 0.0)


@pytest.mark.parametrize(("push", "dc"), [(0.0, 7.5), (3.0, 0.0)])
def test_sampled_separation_matches_the_exact_d_min_of_each_part(push, dc):
    ctx, lat, ver = plans(120.0, np.array([9.0]), np.array([push]), np.array([dc]), CFG)
    exact = minimum_separation(lat if push == 0.0 else ver)[0]
    sampled = minimum_separation_sampled(ctx, lat, ver, CombinedVerticalSampling())[0]
    assert sampled == pytest.approx(exact, abs=1e-6)
    assert sampled >= exact - 1e-12


def test_combined_separation_is_at_least_each_parts():
    """Lateral offsets are horizontal, vertical ones along z: |r|^2 = |r_h|^2 + z^2 at every t."""
    smp = CombinedVerticalSampling()
    r = np.array([6.0, 9.0, 14.0])
    for a in (30.0, 150.0):
        both = minimum_separation_sampled(*plans(a, r, np.full(3, 2.0), np.full(3, 10.0), CFG), smp)
        lat = minimum_separation_sampled(*plans(a, r, np.zeros(3), np.full(3, 10.0), CFG), smp)
        ver = minimum_separation_sampled(*plans(a, r, np.full(3, 2.0), np.zeros(3), CFG), smp)
        assert np.all(both >= np.maximum(lat, ver) - 1e-9)


def test_lateral_thrusts_are_the_flat_inverse_of_the_plan_at_the_uavs_heading():
    ctx, lat, ver = plans(90.0, np.array([15.0]), np.array([0.0]), np.array([10.0]), CFG)
    times = thrust_sample_times(lat, ver, 16)
    times = times[:, times[0] < lat.context.breaks_s[0, -1]]  # the step lasts longer; after t5: the line
    coeffs = trajectory_coefficients(lat, "b")[0]
    coeffs3 = np.concatenate([coeffs, np.zeros(coeffs.shape[:-1] + (1,))], axis=-1)
    ref = plan_rotor_thrusts(lat.context.breaks_s[0], coeffs3, vehicle=CFG.vehicle,
                             yaw_rad=np.pi / 2 + PLANT_YAW_ALONG_X_RAD, times=times[0])
    got = rotor_thrusts(ctx, lat, ver, "b", times, vehicle=CFG.vehicle)[0]
    assert np.allclose(got, ref, atol=1e-8)


def test_vertical_thrusts_are_a_quarter_of_m_g_plus_a_z_and_span_the_closed_form_range():
    ctx, lat, ver = plans(180.0, np.array([11.0]), np.array([4.0]), np.array([0.0]), CFG)
    times = thrust_sample_times(lat, ver, 64)
    m, g = CFG.vehicle.mass_kg, CFG.vehicle.gravity_m_s2
    for uav, role in (("a", ver.role_a), ("b", ver.role_b)):
        u = rotor_thrusts(ctx, lat, ver, uav, times, vehicle=CFG.vehicle)[0]
        assert np.allclose(u, u[:, :1], atol=1e-9)  # level: four equal thrusts
        lo, hi = step_acceleration_range(4.0, ctx.tau_s, role, CFG)
        assert 4.0 * u.min() / m - g == pytest.approx(float(lo[0]), abs=1e-6)
        assert 4.0 * u.max() / m - g == pytest.approx(float(hi[0]), abs=1e-6)


def test_bad_grid_values_are_refused():
    with pytest.raises(ValueError, match="push_g"):
        combined_vertical_optimum([90.0], push_g=[6.0], dc_deg=[0.0])
    with pytest.raises(ValueError, match="dc_deg"):
        combined_vertical_optimum([90.0], push_g=[1.0], dc_deg=[-1.0])


def test_small_grid_best_pair_and_its_bounds_head_on():
    """Head-on on a 2 x 2 grid: the vertical-only best is the 5 g step (11.264 m) and no pair
    beats the physical limit (10.14 m, docs/limit.md)."""
    out = combined_vertical_optimum([180.0], push_g=[4.5, 5.0], dc_deg=[0.0, 2.5])
    assert out["vertical"]["push_g"][0] == 5.0
    assert out["vertical"]["r_star_m"][0] == pytest.approx(11.264, abs=0.02)
    assert np.all(out["r_m"] >= 10.14)
    assert out["combined"]["r_star_m"][0] <= out["vertical"]["r_star_m"][0]
