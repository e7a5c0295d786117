"""Encounter, reference rule, exact separation and detection range (pure numpy core)."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from drake_ca.core import minsnap as ms
from drake_ca.core.config import TRAINING_ANGLES_DEG, EncounterConfig
from drake_ca.core.detection import SearchConfig, detection_ranges, standard_builder
from drake_ca.core.encounter import Encounter, decision_time, predict_collision, standard_encounter
from drake_ca.core.maneuvers import (
    canonical_inputs,
    decision_context,
    plan_encounter,
    sees_other_on_left,
    trajectory_coefficients,
    waypoints,
)
from drake_ca.core.network import NetworkBatch, random_initial_genome
from drake_ca.core.policy import DC, SC, FixedManeuver
from drake_ca.core.separation import minimum_separation

CFG = EncounterConfig()
V = CFG.speed_m_s


def plan_for(angle, r, strategy, magnitude, config=CFG):
    enc = standard_encounter(np.atleast_1d(angle), np.atleast_1d(r), speed_m_s=V)
    ctx = decision_context(enc, detection_range_m=np.atleast_1d(r), config=config)
    return plan_encounter(ctx, np.full(ctx.active.shape, strategy), np.full(ctx.active.shape, magnitude))


def sampled_min(plan, i, n=20_000):
    """Sampling check: n uniform samples over [t1, t5], then n more around the best one.

    (One uniform pass over a 30 s maneuver has a 1.5 ms step: alone it can overestimate
    the minimum by ~1e-5 m when the UAVs pass 50 m apart at 30 m/s.)
    """
    br = plan.context.breaks_s[i]
    ca, cb = trajectory_coefficients(plan, "a")[i], trajectory_coefficients(plan, "b")[i]

    def dist(t):
        return np.linalg.norm(ms.evaluate(br, cb, t) - ms.evaluate(br, ca, t), axis=-1)

    t = np.linspace(br[0], br[-1], n)
    d = dist(t)
    k = int(np.argmin(d))
    fine = np.linspace(t[max(k - 1, 0)], t[min(k + 1, n - 1)], n)
    return min(d.min(), dist(fine).min())


def test_standard_encounter_geometry():
    enc = standard_encounter(np.array([10.0, 90.0, 180.0]), np.array([50.0, 50.0, 50.0]), speed_m_s=V)
    np.testing.assert_allclose(np.linalg.norm(enc.p_b - enc.p_a, axis=-1), 50.0)
    t_cross = np.linalg.norm(enc.p_a, axis=-1) / V
    np.testing.assert_allclose(enc.at(t_cross).p_a, 0.0, atol=1e-9)
    np.testing.assert_allclose(enc.at(t_cross).p_b, 0.0, atol=1e-9)
    cosang = np.einsum("ij,ij->i", enc.v_a, enc.v_b) / V**2
    np.testing.assert_allclose(np.degrees(np.arccos(np.clip(cosang, -1, 1))), [10.0, 90.0, 180.0], atol=1e-6)


def test_collision_prediction_closed_form():
    enc = standard_encounter(90.0, 20.0, speed_m_s=V)
    pred = predict_collision(enc, horizon_s=10.0, collision_distance_m=1.42)
    np.testing.assert_allclose(pred.t_min_s, 20.0 / (np.sqrt(2) * V))
    np.testing.assert_allclose(pred.d_min_m, 0.0, atol=1e-9)
    assert pred.predicted
    # t_col: separation equals d_col.
    closing = np.sqrt(2) * V
    np.testing.assert_allclose(pred.t_col_s, (20.0 - 1.42) / closing)
    # Parallel flight, no collision: an ordinary result.
    parallel = Encounter(np.zeros(2), np.array([V, 0.0]), np.array([0.0, 5.0]), np.array([V, 0.0]))
    p2 = predict_collision(parallel, horizon_s=10.0, collision_distance_m=1.42)
    assert not p2.predicted
    assert np.isnan(p2.t_col_s)
    assert np.isnan(decision_time(parallel, detection_range_m=100.0, config=CFG))


def test_decision_waits_for_horizon():
    # 1 deg: closing speed ~0.29 m/s, so at 200 m the collision is ~690 s away.
    enc = standard_encounter(1.0, 200.0, speed_m_s=V)
    t1 = decision_time(enc, detection_range_m=200.0, config=CFG)
    pred = predict_collision(enc, horizon_s=np.inf, collision_distance_m=1.42)
    np.testing.assert_allclose(pred.t_min_s - t1, CFG.horizon_s)


def test_no_maneuver_means_zero_separation():
    for strategy in (SC, DC):
        plan = plan_for(np.array([5.0, 60.0, 179.0]), np.array([30.0, 30.0, 30.0]), strategy, 0.0)
        np.testing.assert_allclose(minimum_separation(plan), 0.0, atol=1e-6)


def test_waypoints_follow_design_timing():
    plan = plan_for(90.0, 40.0, DC, 20.0)
    ctx = plan.context
    br = ctx.breaks_s[0]
    np.testing.assert_allclose(br[1] - br[0], CFG.reaction_time_s)
    tau = br[2] - br[1]
    np.testing.assert_allclose(np.diff(br)[1:], tau)
    wp = waypoints(plan, "a")[0]
    coeffs = trajectory_coefficients(plan, "a")[0]
    np.testing.assert_allclose(ms.evaluate(br, coeffs, br), wp, atol=1e-9)
    # DC: left of the original path by tau V tan(phi) at t3, on schedule along it.
    on_line = plan.context.encounter.p_a[0] + plan.context.encounter.v_a[0] * br[2]
    np.testing.assert_allclose(wp[2] - on_line, [0.0, tau * V * np.tan(np.radians(20.0))], atol=1e-9)


@pytest.mark.parametrize("strategy,mag", [(DC, 30.0), (DC, 7.0), (SC, 5.0), (SC, 1.5)])
@pytest.mark.slow
def test_exact_dmin_matches_dense_sampling(strategy, mag):
    rng = np.random.default_rng(7)
    angles = rng.uniform(1.0, 180.0, 12)
    ranges = rng.uniform(2.0, 120.0, 12)
    plan = plan_for(angles, ranges, strategy, mag)
    exact = minimum_separation(plan)
    for i in np.flatnonzero(plan.context.active):
        sample = sampled_min(plan, i)
        assert exact[i] <= sample + 1e-9
        assert sample - exact[i] < 1e-6


def test_canonical_inputs_identical_from_both_uavs():
    rng = np.random.default_rng(1)
    p_a, p_b = rng.normal(0, 50, (500, 2)), rng.normal(0, 50, (500, 2))
    v_a, v_b = rng.normal(0, 15, (500, 2)), rng.normal(0, 15, (500, 2))
    from_a = canonical_inputs(p_a, v_a, p_b, v_b, config=CFG)
    from_b = canonical_inputs(p_b, v_b, p_a, v_a, config=CFG)
    assert np.array_equal(from_a, from_b)  # bitwise
    left_a = sees_other_on_left(p_a, v_a, p_b, v_b)
    assert np.array_equal(left_a, ~sees_other_on_left(p_b, v_b, p_a, v_a))


def test_head_on_tie_break_is_complementary():
    p_a, v_a = np.array([-10.0, 0.0]), np.array([V, 0.0])
    p_b, v_b = np.array([10.0, 0.0]), np.array([-V, 0.0])
    assert sees_other_on_left(p_a, v_a, p_b, v_b) != sees_other_on_left(p_b, v_b, p_a, v_a)
    assert sees_other_on_left(p_a, v_a, p_b, v_b)  # larger vx is the reference
    assert np.array_equal(canonical_inputs(p_a, v_a, p_b, v_b, config=CFG), canonical_inputs(p_b, v_b, p_a, v_a, config=CFG))


def test_sc_roles_complementary_and_right_seer_slows():
    plan = plan_for(90.0, 40.0, SC, 3.0)
    # A flies +x with B ahead on its right: A slows down.
    assert plan.role_a[0] == -1 and plan.role_b[0] == 1


def _swapped(angles, ranges, *, config):
    return standard_builder(angles, ranges, config=config).swapped()


def _mirrored(angles, ranges, *, config):
    enc = standard_builder(angles, ranges, config=config)
    flip = np.array([1.0, -1.0])
    return Encounter(enc.p_a * flip, enc.v_a * flip, enc.p_b * flip, enc.v_b * flip)


def _rotated(angles, ranges, *, config):
    enc = standard_builder(angles, ranges, config=config)
    c, s = np.cos(0.7), np.sin(0.7)
    rot = np.array([[c, -s], [s, c]])
    return Encounter(enc.p_a @ rot.T + 3.0, enc.v_a @ rot.T, enc.p_b @ rot.T + 3.0, enc.v_b @ rot.T)


@pytest.mark.parametrize("policy", [FixedManeuver(DC, 20.0), FixedManeuver(SC, 4.0), "network"])
@pytest.mark.slow
def test_r_star_invariant_to_labels_mirror_and_rotation(policy):
    if policy == "network":
        policy = NetworkBatch([random_initial_genome(s) for s in range(3)])
    angles = np.array([10.0, 45.0, 90.0, 135.0, 170.0])
    base = detection_ranges(policy, angles).r_star_m
    swapped = detection_ranges(policy, angles, builder=_swapped).r_star_m
    np.testing.assert_allclose(swapped, base, atol=1e-9)
    for builder in (_mirrored, _rotated):
        np.testing.assert_allclose(detection_ranges(policy, angles, builder=builder).r_star_m, base, atol=2e-3)


def test_r_star_is_feasible_and_tight():
    res = detection_ranges(FixedManeuver(DC, 30.0), TRAINING_ANGLES_DEG, search=SearchConfig(tol_m=1e-4))
    assert np.all(res.feasible)
    assert np.all(res.d_min_m >= CFG.required_separation_m)
    below = plan_for(TRAINING_ANGLES_DEG, res.r_star_m[0] - 2e-4, DC, 30.0)
    assert np.all(minimum_separation(below) < CFG.required_separation_m)


def test_margin_zero_is_designs_d_col():
    plain = EncounterConfig(separation_margin_m=0.0)
    res = detection_ranges(FixedManeuver(DC, 30.0), [20.0, 180.0], config=plain, search=SearchConfig(tol_m=1e-5))
    np.testing.assert_allclose(res.d_min_m, plain.collision_distance_m, atol=1e-4)
    assert np.all(res.r_star_m < detection_ranges(FixedManeuver(DC, 30.0), [20.0, 180.0]).r_star_m)


def test_penalty_when_nothing_works():
    res = detection_ranges(FixedManeuver(SC, 5.0), [180.0])
    assert res.r_star_m[0, 0] == CFG.penalty_range_m
    assert not res.feasible[0, 0]


def test_flyability_veto_is_honoured_without_monotonicity():
    # Veto every maneuver with tau in (0.1, 0.5) s: feasible, vetoed, then feasible again in r.
    def veto(strategy, v1, magnitude, tau, role):
        return ~((tau > 0.1) & (tau < 0.5))

    closing = 2 * V * np.sin(np.radians(45.0))
    tau_at = lambda r: r / closing - CFG.reaction_time_s  # noqa: E731
    free = detection_ranges(FixedManeuver(DC, 30.0), [90.0]).r_star_m[0, 0]
    assert 0.1 < tau_at(free) < 0.5  # the unvetoed optimum lies inside the band
    vetoed = detection_ranges(FixedManeuver(DC, 30.0), [90.0], flyability=veto)
    # The smallest feasible range is the band's upper edge (to the search tolerance).
    np.testing.assert_allclose(vetoed.r_star_m[0, 0], (0.5 + CFG.reaction_time_s) * closing, atol=2e-3)


def test_paper_timing_needs_more_range():
    paper = EncounterConfig(timing="paper")
    a = detection_ranges(FixedManeuver(DC, 30.0), [5.0, 90.0]).r_star_m
    b = detection_ranges(FixedManeuver(DC, 30.0), [5.0, 90.0], config=paper).r_star_m
    assert np.all(b > a)


@pytest.mark.parametrize(
    "call,match",
    [
        (lambda: standard_encounter(0.0, 10.0, speed_m_s=V), "angle_deg=0"),
        (lambda: standard_encounter(181.0, 10.0, speed_m_s=V), r"\(0, 180\]"),
        (lambda: standard_encounter(float("nan"), 10.0, speed_m_s=V), "not finite"),
        (lambda: standard_encounter(90.0, -1.0, speed_m_s=V), "range_m=-1"),
        (lambda: detection_ranges(FixedManeuver(DC, 10.0), [0.0]), "angle_deg"),
        (lambda: EncounterConfig(timing="late"), "timing"),
    ],
)
def test_bad_input_names_value_and_range(call, match):
    with pytest.raises(ValueError, match=match):
        call()


finite = st.floats(-200, 200, allow_nan=False)
vel = st.floats(-25, 25, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(
    st.tuples(finite, finite, vel, vel, finite, finite, vel, vel),
    st.sampled_from([SC, DC]),
    st.floats(0.0, 1.0),
    st.floats(2.0, 150.0),
)
@pytest.mark.slow
def test_random_encounters_properties(state, strategy, frac, detection):
    pa, pb = np.array(state[0:2]), np.array(state[4:6])
    va, vb = np.array(state[2:4]), np.array(state[6:8])
    assume(np.linalg.norm(va) >= 1.0 and np.linalg.norm(vb) >= 1.0)
    enc = Encounter(pa[None], va[None], pb[None], vb[None])
    mag = frac * (CFG.max_speed_change_m_s if strategy == SC else CFG.max_heading_change_deg)
    ctx = decision_context(enc, detection_range_m=np.array([detection]), config=CFG)
    plan = plan_encounter(ctx, np.array([strategy]), np.array([mag]))
    d = minimum_separation(plan)
    ctx_s = decision_context(enc.swapped(), detection_range_m=np.array([detection]), config=CFG)
    plan_s = plan_encounter(ctx_s, np.array([strategy]), np.array([mag]))
    assert d[0] >= 0.0
    np.testing.assert_allclose(minimum_separation(plan_s), d, atol=1e-9)
    assert np.array_equal(ctx.inputs, ctx_s.inputs)
    if ctx.active[0]:
        assert d[0] <= sampled_min(plan, 0, n=4000) + 1e-9
