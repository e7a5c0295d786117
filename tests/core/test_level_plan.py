"""The plans of the altitude levels (core/vertical/level_plan; docs/traffic.md, "Levels")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drake_ca.core.config import VerticalEncounterConfig
from drake_ca.core.vertical.escape import evaluate
from drake_ca.core.vertical.level_plan import (
    envelope_clearance,
    escape_from,
    level_altitudes,
    level_plan,
    level_shapes,
    level_spacing_m,
)

CFG = VerticalEncounterConfig()
G = CFG.vehicle.gravity_m_s2
UP, CUT = 5.0 * G, 5.0 * G / 6.0  # the top's push, and the braking (also the descent's push)
TR = CFG.reaction_time_s
V = CFG.speed_m_s


def _z(breaks, z, t):
    return evaluate(breaks, z[:, :, None], t)[:, 0]


def _z_dot(breaks, z, t, k):
    return evaluate(breaks, z[:, :, None], t, k)[:, 0]


def test_short_time_to_go_both_shapes_push_through_the_first_conflict():
    # tau = 0.3 s: neither band binds, C(t_c) = 5 g tau^2 / 2 and D(t_c) = (5/6) g tau^2 / 2
    tau = 0.3
    s = level_shapes(t_decision_s=1.0, t_cpa_s=1.0 + TR + tau, t_last_s=1.0 + TR + tau, config=CFG, climb_band_m=20.0)
    assert s.climb_at_cpa_m == pytest.approx(0.5 * UP * tau**2, rel=1e-12)
    assert s.descent_at_cpa_m == pytest.approx(0.5 * CUT * tau**2, rel=1e-12)
    # each then brakes to rest: the climb at 5/6 g (peak 1/2 a tau^2 (1 + 6)), the descent at its push
    assert float(s.climb.z_coefficients[:, 0].max()) == pytest.approx(0.5 * UP * tau**2 * 7.0, rel=1e-9)
    assert float(s.descent.z_coefficients[:, 0].min()) == pytest.approx(-0.5 * CUT * tau**2 * 2.0, rel=1e-9)
    # three levels evenly spaced at t_c
    x = level_altitudes(3, s)
    assert x == pytest.approx([-s.descent_at_cpa_m, 0.5 * (s.climb_at_cpa_m - s.descent_at_cpa_m), s.climb_at_cpa_m])
    assert level_spacing_m(3, s) == pytest.approx((0.5 * UP + 0.5 * CUT) * tau**2 / 2.0)


def test_long_time_to_go_the_bands_cut_the_pushes():
    # the climb stops at the 20 m band: a s^2 / 2 (1 + 6) = 20; the descent at 8 m: a s^2 / 2 x 2 = 8
    s = level_shapes(t_decision_s=0.0, t_cpa_s=3.0, t_last_s=3.5, config=CFG, climb_band_m=20.0)
    s_up = math.sqrt(2.0 * 20.0 / (UP * 7.0))
    s_dn = math.sqrt(2.0 * 8.0 / (CUT * 2.0))
    assert s.climb.breaks_s[2] == pytest.approx(TR + s_up, abs=1e-9)
    assert s.descent.breaks_s[2] == pytest.approx(TR + s_dn, abs=1e-9)
    assert float(s.climb.z_coefficients[:, 0].max()) == pytest.approx(20.0, abs=1e-9)
    assert float(s.descent.z_coefficients[:, 0].min()) == pytest.approx(-8.0, abs=1e-9)
    # at rest by t_c = 3 s (climb: 7 s_up = 2.39 s after the push; descent 2 s_dn = 1.96 s)
    assert s.climb_at_cpa_m == pytest.approx(20.0, abs=1e-9) and s.descent_at_cpa_m == pytest.approx(8.0, abs=1e-9)
    # the hold lasts past the last conflict by hold_factor x tau (tau = 3 - 0.1)
    hold_end = s.climb.breaks_s[-2]
    assert hold_end == pytest.approx(3.5 + CFG.hold_factor * 2.9, abs=1e-9)


@pytest.mark.parametrize("t_go", [0.35, 0.8, 1.5, 2.5])
@pytest.mark.parametrize("m", [3, 5, 16])
def test_the_levels_keep_their_order_their_band_and_the_rotors_at_every_instant(m, t_go):
    s = level_shapes(t_decision_s=0.0, t_cpa_s=t_go, t_last_s=t_go, config=CFG, climb_band_m=20.0)
    plans = [level_plan(k, m, s) for k in range(m)]
    t = np.linspace(0.0, max(p[0][-1] for p in plans) + 0.5, 4001)
    z = np.array([_z(b, c, t) for b, c, _, _ in plans])
    assert np.all(np.diff(z, axis=0) >= -1e-12)  # rank k + 1 is never below rank k
    assert z.max() <= 20.0 + 1e-9 and z.min() >= -8.0 - 1e-9  # 20 m above, 8 m below
    assert np.all(np.abs(z[:, -1]) < 1e-9)  # all back at cruise
    x = level_altitudes(m, s)
    at_cpa = np.array([_z(b, c, [t_go])[0] for b, c, _, _ in plans])
    assert at_cpa == pytest.approx(x, abs=1e-9)
    for (b, c, role, push), xk in zip(plans, x, strict=True):
        a = _z_dot(b, c, np.concatenate([t, b[:-1] + 1e-9]), 2)
        assert role == (1 if xk > 0 else -1 if xk < 0 else 0)
        if role > 0:  # a scaled climb: at most the top's push, braking at most 5/6 g
            assert a.max() <= UP * (1 + 1e-9) and a.min() >= -CUT * (1 + 1e-9)
            assert push == pytest.approx(UP * xk / s.climb_at_cpa_m)
        elif role < 0:
            assert a.min() >= -CUT * (1 + 1e-9) and a.max() <= CUT * (1 + 1e-9)


def test_rank_and_size_are_checked():
    s = level_shapes(t_decision_s=0.0, t_cpa_s=1.0, t_last_s=1.0, config=CFG, climb_band_m=20.0)
    with pytest.raises(ValueError, match="rank=3"):
        level_plan(3, 3, s)
    with pytest.raises(ValueError, match="m=1"):
        level_altitudes(1, s)


def test_the_escape_keeps_the_current_state_and_pushes_in_its_sense():
    # from a hold at +3 m (at rest), a descending escape against a threat whose closest approach is
    # 0.5 s away: z, vz continuous, then 0.9 g down after the reaction time, held to the approach
    alt = 10.0
    breaks = np.array([0.0, 5.0])
    coeffs = np.zeros((1, 8, 3))
    coeffs[0, 1, 0] = V * 5.0
    coeffs[0, 0, 2] = alt + 3.0
    p_oth, v_oth = np.array([1.0 * V + 2 * V * 0.5, 0.0, alt]), np.array([-V, 0.0, 0.0])
    esc, c = escape_from(t=1.0, breaks_s=breaks, coefficients=coeffs, p_line=np.array([V, 0.0]),
                         v_line=np.array([V, 0.0]), p_oth=p_oth, v_oth=v_oth, sense=-1, config=CFG,
                         altitude_m=alt, climb_band_m=20.0)
    z = evaluate(esc.breaks_s, c, [1.0, 1.0 + TR, 1.5])[:, 2]
    dz = 0.5 * CFG.descent_push_g * G * (0.5 - TR) ** 2
    assert z == pytest.approx([alt + 3.0, alt + 3.0, alt + 3.0 - dz], abs=1e-9)
    with pytest.raises(ValueError, match="sense=0"):
        escape_from(t=1.0, breaks_s=breaks, coefficients=coeffs, p_line=np.array([V, 0.0]), v_line=np.array([V, 0.0]),
                    p_oth=p_oth, v_oth=v_oth, sense=0, config=CFG, altitude_m=alt, climb_band_m=20.0)


def test_a_bounded_escape_stops_at_its_limit():
    # from rest at cruise, a climb against a threat 2 s away would go far beyond +1.5 m; bounded
    # there (limit_m), the push is cut so that braking at push / brake_ratio just reaches it
    alt = 10.0
    breaks, coeffs = np.array([0.0, 5.0]), np.zeros((1, 8, 3))
    coeffs[0, 1, 0], coeffs[0, 0, 2] = V * 5.0, alt
    p_oth, v_oth = np.array([1.0 * V + 2 * V * 2.0, 0.0, alt]), np.array([-V, 0.0, 0.0])
    kw = dict(t=1.0, breaks_s=breaks, coefficients=coeffs, p_line=np.array([V, 0.0]), v_line=np.array([V, 0.0]),
              p_oth=p_oth, v_oth=v_oth, sense=1, config=CFG, altitude_m=alt, climb_band_m=20.0)
    tt = np.linspace(1.0, 8.0, 7001)
    full = escape_from(**kw)
    bounded = escape_from(**kw, limit_m=alt + 1.5)
    assert evaluate(full[0].breaks_s, full[1], tt)[:, 2].max() > alt + 10.0
    top = evaluate(bounded[0].breaks_s, bounded[1], tt)[:, 2].max()
    assert top == pytest.approx(alt + 1.5, abs=1e-6) and top <= alt + 1.5 + 1e-9


def test_a_descent_begun_fast_near_the_bottom_brakes_to_stop_at_the_band():
    # from 5 m (3 m above the band's bottom at 2 m) descending at 7 m/s, a descending escape: after
    # the 0.1 s reaction at 4.3 m, braking at push / brake_ratio (0.15 g) would stop at
    # 4.3 - 49 / (2 x 1.47) = -12.4 m, under the ground; it brakes at 49 / (2 x 2.3) = 10.65 m/s^2
    # (below the climb's 5 g) and stops at 2.0 m
    alt = 10.0
    breaks, coeffs = np.array([0.0, 5.0]), np.zeros((1, 8, 3))
    coeffs[0, 1, 0] = V * 5.0
    coeffs[0, 0, 2], coeffs[0, 1, 2] = 12.0, -7.0 * 5.0
    p_oth, v_oth = np.array([1.0 * V + 2 * V * 0.5, 0.0, alt]), np.array([-V, 0.0, 0.0])
    esc, c = escape_from(t=1.0, breaks_s=breaks, coefficients=coeffs, p_line=np.array([V, 0.0]),
                         v_line=np.array([V, 0.0]), p_oth=p_oth, v_oth=v_oth, sense=-1, config=CFG,
                         altitude_m=alt, climb_band_m=20.0)
    tt = np.linspace(1.0, 12.0, 11001)
    z = evaluate(esc.breaks_s, c, tt)[:, 2]
    assert z.min() == pytest.approx(alt - CFG.altitude_band_m, abs=1e-6)
    brake = 49.0 / (2.0 * 2.3)
    t_stop = 1.0 + TR + 7.0 / brake
    assert evaluate(esc.breaks_s, c, [t_stop - 0.05], 2)[0, 2] == pytest.approx(brake, rel=1e-6)


def _line(t0, t1, p, v):
    c = np.zeros((1, 8, 3))
    c[0, 0], c[0, 1] = p, np.asarray(v, float) * (t1 - t0)
    return np.array([t0, t1]), c


def test_the_envelope_clearance_is_the_closed_form_distance_to_the_envelope_of_the_predictions():
    # own level at 10 m along +x; a peer head-on 40 m ahead, 1 m to the side, 2 m up and
    # climbing at 1 m/s. Its envelope is [12, 12 + s] (levelling off at 12 m, or climbing on):
    # the own plan is 2 m below it throughout, so the smallest distance is at the horizontal
    # closest approach, sqrt(1 + 2^2). With the peer's band capped at 10.5 m the climb is held
    # there and the envelope is [10.5, 12]: sqrt(1 + 0.5^2)
    t_c = 40.0 / (2 * V)
    breaks, c = _line(1.0, 9.0, [0.0, 0.0, 10.0], [V, 0.0, 0.0])
    peer_p, peer_v = [40.0, 1.0, 12.0], [-V, 0.0, 1.0]
    kw = dict(t=1.0, t_end_s=1.0 + t_c + 1.0)
    d = envelope_clearance(breaks, c, peer_p, peer_v, z_range_m=(0.0, 100.0), **kw)
    assert d == pytest.approx(math.sqrt(5.0), abs=0.01 * 2 * V)  # the 20 ms sampling: 2 V x 10 ms of path
    assert d >= math.sqrt(5.0) - 1e-12
    capped = envelope_clearance(breaks, c, peer_p, peer_v, z_range_m=(0.0, 10.5), **kw)
    assert capped == pytest.approx(math.hypot(1.0, 0.5), abs=0.01 * 2 * V)
    # a plan the peer may fly that goes down from 12 m to 8 m by the closest approach: the
    # envelope there is [8, 12 + t_c] and holds the own 10 m, so only the 1 m to the side is left
    down = _line(1.0, 1.0 + t_c, [40.0, 1.0, 12.0], [-V, 0.0, -4.0 / t_c])
    inside = envelope_clearance(breaks, c, peer_p, peer_v, z_range_m=(0.0, 100.0), peer_plans=[down], **kw)
    assert inside == pytest.approx(1.0, abs=0.01 * 2 * V)
