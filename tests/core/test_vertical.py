"""The vertical strategy (vc): exact 3-D d_min, coherent roles, the altitude band, the rotor
predicate against the flat inverse, and the one-line errors."""

from dataclasses import asdict

import numpy as np
import pytest
from numpy.polynomial import polynomial as npoly

from drake_ca.core.config import EncounterConfig
from drake_ca.core.detection import detection_ranges
from drake_ca.core.encounter import Encounter, standard_encounter
from drake_ca.core.flat_inverse import flat_state, plan_derivatives, plan_rotor_thrusts
from drake_ca.core.lateral.flyability import PLANT_YAW_ALONG_X_RAD, committed_veto
from drake_ca.core.maneuvers import decision_context, plan_encounter
from drake_ca.core.minsnap import min_snap_coefficients
from drake_ca.core.policy import SC, VC, parse_strategy
from drake_ca.core.separation import minimum_separation
from drake_ca.core.vertical.family import VERTICAL
from drake_ca.core.vertical.flyability import VerticalFlyability
from drake_ca.core.vertical.plan import (
    VerticalManeuverBatch,
    plan_vertical,
    single_uav_vertical_maneuver,
    vertical_shapes,
)
from tests.legacy_vc import legacy_vc

PAPER = legacy_vc()
EARLY = legacy_vc(push_fraction=0.4, return_factor=3.0)
LEVEL = legacy_vc(vertical_roles="climb/level", push_fraction=0.25, return_factor=4.0)
G = 9.81


def _poly_eval(coeffs, breaks, t):
    """Independent evaluation of (4, 8, d) normalised-coefficient polynomials at times t."""
    seg = np.clip(np.searchsorted(breaks, t, side="right") - 1, 0, 3)
    s = (t - breaks[seg]) / np.diff(breaks)[seg]
    out = np.empty((t.size, coeffs.shape[-1]))
    for k in range(4):
        sel = seg == k
        for d in range(coeffs.shape[-1]):
            out[sel, d] = npoly.polyval(s[sel], coeffs[k, :, d])
    return out


def _independent_trajectory(enc, i, breaks, offset_z, uav):
    """One UAV's 3-D min-snap plan from its own waypoints (the generic QP path, not the bump)."""
    p0, v = (enc.p_a[i], enc.v_a[i]) if uav == "a" else (enc.p_b[i], enc.v_b[i])
    v3 = np.append(v, 0.0)
    wp = np.append(p0, 0.0)[None, :] + v3[None, :] * breaks[:, None]
    wp[2, 2] += offset_z
    return min_snap_coefficients(breaks, wp, v3, v3), np.append(p0, 0.0), v3


def _refined_min(dist, lo, hi, n=4001, rounds=3):
    """Dense sampling of ``dist`` on [lo, hi], then twice more around the best sample."""
    best = np.inf
    for _ in range(rounds):
        t = np.linspace(lo, hi, n)
        d = dist(t)
        k = int(np.argmin(d))
        best = min(best, d[k])
        lo, hi = t[max(k - 2, 0)], t[min(k + 2, n - 1)]
    return best


def _sampled_dmin(enc, i, plan):
    breaks = plan.context.breaks_s[i]
    ca, pa, va = _independent_trajectory(enc, i, breaks, plan.offset_a[i, 2], "a")
    cb, pb, vb = _independent_trajectory(enc, i, breaks, plan.offset_b[i, 2], "b")
    planned = lambda t: np.linalg.norm(_poly_eval(cb, breaks, t) - _poly_eval(ca, breaks, t), axis=1)  # noqa: E731
    # After t5 both fly their lines: sampled too, far enough for any closest approach.
    lines = lambda t: np.linalg.norm((pb - pa)[None, :] + (vb - va)[None, :] * t[:, None], axis=1)  # noqa: E731
    best = min(_refined_min(planned, breaks[0], breaks[-1], n=20_001),
               _refined_min(lines, breaks[-1], breaks[-1] + 30.0))
    return best


def _random_encounters(n, seed):
    """General placements on (near) collision courses: unequal speeds, both near a common
    point at nearly the same time, up to 0.5 m off."""
    rng = np.random.default_rng(seed)
    speed = rng.uniform(5.0, 20.0, (n, 2))
    heading = rng.uniform(-np.pi, np.pi, (n, 2))
    va = speed[:, :1] * np.stack([np.cos(heading[:, 0]), np.sin(heading[:, 0])], axis=-1)
    vb = speed[:, 1:] * np.stack([np.cos(heading[:, 1]), np.sin(heading[:, 1])], axis=-1)
    meet, t_meet = rng.uniform(-50, 50, (n, 2)), rng.uniform(0.3, 2.0, (n, 1))
    pa = meet - va * t_meet
    pb = meet - vb * (t_meet + rng.uniform(-0.02, 0.02, (n, 1))) + rng.uniform(-0.5, 0.5, (n, 2))
    return Encounter(pa, va, pb, vb)


@pytest.mark.slow  # dense sampling of every profile: about 3 s
@pytest.mark.parametrize("config", [PAPER, EARLY, LEVEL], ids=["paper", "early", "level"])
def test_vertical_exact_dmin_matches_dense_sampling(config):
    """The exact 3-D d_min is never above, and within 1e-6 m of, dense sampling of the two
    UAVs' independently solved 3-D min-snap plans (standard and random encounters)."""
    angles = np.array([5.0, 30.0, 90.0, 150.0, 180.0, 180.0])
    ranges = np.array([3.0, 8.0, 14.0, 20.0, 12.0, 30.0])
    encs = [standard_encounter(angles, ranges, speed_m_s=16.67), _random_encounters(40, 1)]
    checked = 0
    for enc in encs:
        sep = np.linalg.norm(enc.p_b - enc.p_a, axis=-1)
        ctx = decision_context(enc, detection_range_m=sep, config=config)
        mags = np.linspace(0.3, 4.0, sep.size)
        plan = plan_vertical(ctx, mags, config=config)
        exact = minimum_separation(plan)
        for i in np.flatnonzero(ctx.active):
            sampled = _sampled_dmin(enc, i, plan)
            assert exact[i] <= sampled + 1e-9
            assert sampled - exact[i] <= 1e-6
            checked += 1
    assert checked >= 10


def test_head_on_vertical_dmin_is_the_vertical_separation():
    """Exactly on a collision course head-on, the horizontal separation vanishes at t3, and
    with the paper's timing b(t3) = 1: d_min <= |dz_b - dz_a| = 2 m / b_peak, and above the
    straight-flight 0."""
    enc = standard_encounter(np.array([180.0]), np.array([25.0]), speed_m_s=16.67)
    ctx = decision_context(enc, detection_range_m=np.array([25.0]), config=PAPER)
    plan = plan_vertical(ctx, np.array([2.0]), config=PAPER)
    d = minimum_separation(plan)[0]
    peak = vertical_shapes(ctx.breaks_s[0, 1] / ctx.tau_s[0], PAPER).peak
    assert plan.offset_b[0, 2] - plan.offset_a[0, 2] == pytest.approx(4.0 / peak)  # B, the reference, climbs
    assert 1.0 < d <= 4.0 / peak + 1e-12


def test_both_uavs_compute_equal_inputs_offsets_and_complementary_roles():
    """Swapping the labels swaps the plans bit for bit: same inputs, same decoded magnitude
    (a policy of the inputs), roles exchanged, exactly one UAV climbs."""
    enc = _random_encounters(500, 7)
    rng = np.random.default_rng(8)
    weights = rng.normal(size=(4, 3)) * 3.0
    for config in (PAPER, LEVEL):
        views = []
        for e in (enc, enc.swapped()):
            sep = np.linalg.norm(e.p_b - e.p_a, axis=-1)
            ctx = decision_context(e, detection_range_m=sep, config=config)
            _, mag = VERTICAL.decode(ctx.inputs @ weights + 1.0, config)
            views.append((ctx, mag, plan_vertical(ctx, mag, config=config)))
        (c1, m1, p1), (c2, m2, p2) = views
        assert np.array_equal(c1.inputs, c2.inputs) and np.array_equal(m1, m2)
        assert np.array_equal(p1.role_a, p2.role_b) and np.array_equal(p1.role_b, p2.role_a)
        assert np.array_equal(p1.offset_a, p2.offset_b) and np.array_equal(p1.offset_b, p2.offset_a)
        assert np.array_equal(p1.context.breaks_s, p2.context.breaks_s)
        roles = {tuple(sorted(r)) for r in zip(p1.role_a, p1.role_b, strict=True)}
        assert roles == ({(-1.0, 1.0)} if config is PAPER else {(0.0, 1.0)})
        # the reference UAV (sees the other on its left) is the one that climbs
        assert np.array_equal(p1.role_a == 1.0, c1.a_is_reference)


def test_exactly_head_on_tie_break_gives_complementary_roles():
    enc = Encounter(np.array([[-10.0, 0.0]]), np.array([[5.0, 0.0]]), np.array([[10.0, 0.0]]),
                    np.array([[-5.0, 0.0]]))
    roles = []
    for e in (enc, enc.swapped()):
        ctx = decision_context(e, detection_range_m=np.array([20.0]), config=PAPER)
        p = plan_vertical(ctx, np.array([1.0]), config=PAPER)
        roles.append((p.role_a[0], p.role_b[0]))
    assert roles[0] == roles[1][::-1] and sorted(roles[0]) == [-1.0, 1.0]


@pytest.mark.parametrize("config", [PAPER, EARLY, legacy_vc(push_fraction=0.15, return_factor=6.0,
                                                                       altitude_band_m=3.0)])
def test_altitude_band_is_never_left_and_the_uav_returns(config):
    """Dense independent sampling: the largest altitude change is the magnitude (to 1e-6),
    never above the band, and the plan ends level at the original altitude."""
    band = config.altitude_band_m
    for tau in (0.05, 0.3, 1.0, 5.0, 9.9):
        for mag in (band, 0.5 * band, 0.3):
            for role in (1.0, -1.0):
                breaks, coeffs = single_uav_vertical_maneuver(speed_m_s=16.67, magnitude=mag, tau_s=tau,
                                                              role=role, config=config)
                t = np.linspace(breaks[0], breaks[-1], 40_001)
                z = _poly_eval(coeffs, breaks, t)[:, 2]
                assert np.max(np.abs(z)) <= band * (1 + 1e-12)
                assert np.max(np.abs(z)) == pytest.approx(mag, rel=1e-6)
                assert role * z[np.argmax(np.abs(z))] > 0  # the climber's peak is up
                end = plan_derivatives(breaks, coeffs, [breaks[-1]], (0, 1, 2))
                assert np.allclose([end[0][0, 2], end[1][0, 2], end[2][0, 2]], 0.0, atol=1e-9)


def test_encounter_plans_stay_in_the_band_through_the_search():
    """Network outputs beyond the band are clipped; the searched plans stay inside it."""
    config = legacy_vc(altitude_band_m=2.5, push_fraction=0.4, return_factor=3.0)
    _, mag = VERTICAL.decode(np.array([[50.0, 0.0, 0.0], [-3.0, 0.0, 0.0]]), config)
    assert mag.tolist() == [2.5, 0.0]
    enc = standard_encounter(np.array([10.0, 90.0, 180.0]), np.array([6.0, 15.0, 22.0]), speed_m_s=16.67)
    ctx = decision_context(enc, detection_range_m=np.array([6.0, 15.0, 22.0]), config=config)
    plan = plan_vertical(ctx, np.array([2.5, 2.5, 2.5]), config=config)
    for i in range(3):
        breaks = plan.context.breaks_s[i]
        t = np.linspace(breaks[0], breaks[-1], 20_001)
        for off in (plan.offset_a[i], plan.offset_b[i]):
            z = _poly_eval(plan.bump[i][..., None] * off[2], breaks, t)[:, 0]
            assert np.max(np.abs(z)) <= 2.5 * (1 + 1e-12)


def test_early_push_reaches_the_offset_early_and_stays_beyond_it_through_t3():
    for tau in (0.1, 0.5, 2.0, 9.0):
        breaks, coeffs = single_uav_vertical_maneuver(speed_m_s=16.67, magnitude=1.0, tau_s=tau, role=1.0,
                                                      config=EARLY)
        assert breaks[2] == pytest.approx(0.1 + 0.4 * tau) and breaks[4] == pytest.approx(0.1 + 6.4 * tau)
        t = np.linspace(breaks[2], 0.1 + tau, 2001)  # from the waypoint to the closest approach t3
        z = _poly_eval(coeffs, breaks, t)[:, 2]
        assert np.all(z >= z[0] * (1 - 1e-12))


def test_paper_timing_bump_is_the_sc_dc_bump():
    enc = standard_encounter(np.array([30.0, 180.0]), np.array([9.0, 20.0]), speed_m_s=16.67)
    ctx = decision_context(enc, detection_range_m=np.array([9.0, 20.0]), config=PAPER)
    assert np.array_equal(plan_vertical(ctx, [1.0, 1.0], config=PAPER).bump,
                          plan_encounter(ctx, np.array([SC, SC]), np.array([1.0, 1.0])).bump)
    almost = legacy_vc(push_fraction=1.0 - 1e-12)  # the generic min-snap path
    rho = np.array([0.01, 0.3, 2.0])
    np.testing.assert_allclose(vertical_shapes(rho, almost).bump, vertical_shapes(rho, PAPER).bump, atol=1e-8)


@pytest.mark.parametrize(("config", "tau", "role", "frac"), [
    (PAPER, 0.4, 1.0, 0.9), (PAPER, 0.4, -1.0, 0.9), (PAPER, 2.0, 1.0, 0.5),
    (EARLY, 0.3, 1.0, 0.95), (EARLY, 0.3, -1.0, 0.95), (LEVEL, 1.0, 1.0, 0.7),
])
def test_vertical_predicate_matches_the_flat_inverse_of_the_3d_plan(config, tau, role, frac):
    """The flat inverse of the 3-D plan keeps the vehicle level with four equal rotor thrusts
    m (g + a_z) / 4, a_z from independent differentiation; the predicate's extremes agree."""
    fly = VerticalFlyability(config)
    veh = config.vehicle
    # the magnitude at a fraction of the climb / descent limit, so the thrust stays positive
    limit = _magnitude_limit(fly, tau, role)
    mag = min(frac * limit, config.altitude_band_m)
    breaks, coeffs = single_uav_vertical_maneuver(speed_m_s=16.67, magnitude=mag, tau_s=tau, role=role,
                                                  config=config)
    t = np.linspace(breaks[0], breaks[-1], 8001)
    u = plan_rotor_thrusts(breaks, coeffs, vehicle=veh, yaw_rad=PLANT_YAW_ALONG_X_RAD, times=t)
    seg = np.clip(np.searchsorted(breaks, t, side="right") - 1, 0, 3)
    s = (t - breaks[seg]) / np.diff(breaks)[seg]
    a_z = np.array([npoly.polyval(si, npoly.polyder(coeffs[k, :, 2], 2)) for si, k in zip(s, seg, strict=True)])
    a_z /= np.diff(breaks)[seg] ** 2
    np.testing.assert_allclose(u, np.repeat((veh.mass_kg * (G + a_z) / 4)[:, None], 4, axis=1), atol=1e-9)
    acc = plan_derivatives(breaks, coeffs, t, (2, 3, 4))
    state = flat_state(*acc, yaw_rad=PLANT_YAW_ALONG_X_RAD, vehicle=veh)
    assert np.max(np.abs(state.rpy[:, :2])) < 1e-12 and np.max(np.abs(state.body_rate)) < 1e-9
    lo, hi = fly.thrust_fractions(mag, tau, role)
    u_max = veh.max_rotor_thrust_n
    assert lo <= u.min() / u_max + 1e-12 and hi >= u.max() / u_max - 1e-12
    assert u.min() / u_max - lo < 1e-4 and hi - u.max() / u_max < 1e-4
    assert bool(fly(VC, 16.67, mag, tau, role)) == (mag <= limit)


def _magnitude_limit(fly, tau, role):
    """Largest magnitude whose a_z stays in [-g, 7 g], from the predicate's unit response."""
    lo, hi = fly.vertical_acceleration_range(1.0, tau, role)
    return min(G / -lo if lo < 0 else np.inf, 7 * G / hi if hi > 0 else np.inf)


@pytest.mark.parametrize("role", [1.0, -1.0])
def test_descent_is_bounded_by_free_fall(role):
    """At the limit the smallest vertical acceleration is -g exactly (rotors at 0) for both
    the climber (braking) and the descender (pushing down); a hair above, it is vetoed."""
    fly = VerticalFlyability(PAPER)
    tau = 0.5
    limit = _magnitude_limit(fly, tau, role)
    lo, hi = fly.vertical_acceleration_range(limit, tau, role)
    assert lo == pytest.approx(-G, rel=1e-12) and hi < 7 * G
    assert fly(VC, 16.67, limit * (1 - 1e-9), tau, role) and not fly(VC, 16.67, limit * (1 + 1e-6), tau, role)
    assert fly(VC, 16.67, 10.0, tau, 0.0)  # a level UAV is always flyable


def test_vertical_r_star_is_feasible_with_the_veto():
    fly = VerticalFlyability(EARLY)
    res = detection_ranges(VerticalManeuverBatch([2.0, 3.0], config=EARLY), [30.0, 180.0], config=EARLY,
                           flyability=fly)
    assert np.all(res.feasible) and np.all(res.d_min_m >= EARLY.required_separation_m - 1e-12)
    assert np.all(res.strategy == VC)


def test_default_configuration_and_lateral_rows_unchanged():
    """The vertical settings are not fields of EncounterConfig (training provenance records
    them all), and a lateral predicate answers the lateral rows."""
    assert "altitude_band_m" not in asdict(EncounterConfig())
    fly = VerticalFlyability(PAPER, lateral=committed_veto())
    got = fly(np.array([SC, VC]), 16.67, np.array([3.0, 1.0]), np.array([2.0, 2.0]), np.array([1.0, 1.0]))
    assert got[0] == committed_veto()(SC, 16.67, 3.0, 2.0, 1.0)[()] and got[1]


@pytest.mark.parametrize(("call", "message"), [
    (lambda: legacy_vc(altitude_band_m=-1.0), "altitude_band_m=-1 is outside the allowed range (0, inf)"),
    (lambda: legacy_vc(push_fraction=1.5), "push_fraction=1.5 is outside the allowed range (0, 1]"),
    (lambda: legacy_vc(return_factor=0.5), "return_factor=0.5 is outside the allowed range [1, 10]"),
    (lambda: legacy_vc(vertical_roles="up/down"),
     "vertical_roles='up/down' is not allowed; use one of climb/descend, climb/level, level/descend"),
    (lambda: VerticalManeuverBatch([1.0, 12.0], config=legacy_vc()), "magnitude (vertical, m)=12 is outside the allowed range [0, 10]"),
    (lambda: single_uav_vertical_maneuver(speed_m_s=16.67, magnitude=-0.5, tau_s=1.0, role=1.0, config=PAPER),
     "magnitude (vertical, m)=-0.5 is outside the allowed range [0, 10]"),
    (lambda: parse_strategy("up"), "strategy='up' is not allowed; use one of sc, dc, sc+dc, vc"),
    (lambda: EncounterConfig(maneuver_family="v"), "maneuver_family='v' is not allowed; use one of sc/dc, sc+dc, vc"),
    (lambda: detection_ranges(VerticalManeuverBatch([1.0]), [90.0], config=PAPER, flyability=committed_veto()),
     "flyability does not cover the vertical strategy"),
    (lambda: VerticalFlyability(PAPER)(SC, 16.67, 1.0, 1.0, 1.0), "strategy: VerticalFlyability answers only"),
])
def test_bad_values_give_one_line_errors(call, message):
    with pytest.raises(ValueError) as err:
        call()
    assert message in str(err.value) and "\n" not in str(err.value)
    assert parse_strategy("VC") == VC
