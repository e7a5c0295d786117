"""ORCA baseline: the two-agent rule (against RVO2 when pyrvo is installed) and in Drake."""

import math

import numpy as np
import pytest

from drake_ca.core.orca_rule import OrcaConfig, closest_permitted, orca_half_plane, orca_velocity
from drake_ca.evaluation.orca import simulate_orca

R, TAU, VMAX = 1.562, 10.0, 21.67


def kinematic(p_a, v_a, p_b, v_b, *, steps=200, dt=0.05):
    """Two ORCA agents with perfect kinematics (RVO2's model); returns the closest approach."""
    p, v, pref = [np.array(p_a, float), np.array(p_b, float)], [np.array(v_a, float), np.array(v_b, float)], None
    pref = [v[0].copy(), v[1].copy()]
    d = math.inf
    for _ in range(steps):
        new = [orca_velocity(p[0], v[0], p[1], v[1], pref[0], radius_m=R, time_horizon_s=TAU, max_speed_m_s=VMAX),
               orca_velocity(p[1], v[1], p[0], v[0], pref[1], radius_m=R, time_horizon_s=TAU, max_speed_m_s=VMAX)]
        v = new
        p = [p[i] + dt * v[i] for i in range(2)]
        d = min(d, float(np.linalg.norm(p[1] - p[0])))
    return d, v


def test_head_on_is_reciprocal_and_resolved():
    d, v = kinematic([-15.0, 0.0], [16.67, 0.0], [15.0, 0.0], [-16.67, 0.0])
    assert d >= R - 1e-6
    np.testing.assert_allclose(v[0], -v[1], atol=1e-9)  # each takes half


def test_permitted_velocity_is_unchanged_and_speed_is_capped():
    # far apart, diverging: v_pref permitted
    point, direction = orca_half_plane([0, 0], [1, 0], [50, 50], [1, 0], radius_m=R, time_horizon_s=TAU, time_step_s=0.05)
    np.testing.assert_allclose(closest_permitted(point, direction, [1.0, 0.0], VMAX), [1.0, 0.0])
    out = closest_permitted(np.array([0.0, -100.0]), np.array([1.0, 0.0]), [30.0, 0.0], 20.0)
    assert np.linalg.norm(out) <= 20.0 + 1e-9


def test_against_rvo2():
    pyrvo = pytest.importorskip("pyrvo")
    sim = pyrvo.RVOSimulator()
    sim.set_time_step(0.05)
    pa, pb, va, vb = (-20.0, 0.0), (0.0, -20.0), (16.67, 0.0), (0.0, 16.67)
    for p, v in ((pa, va), (pb, vb)):
        sim.add_agent(p, 40.0, 10, TAU, TAU, R / 2, VMAX, v)
    sim.set_agent_pref_velocity(0, va)
    sim.set_agent_pref_velocity(1, vb)
    sim.do_step()
    w = sim.get_agent_velocity(0)
    ours = orca_velocity(pa, va, pb, vb, va, radius_m=R, time_horizon_s=TAU, max_speed_m_s=VMAX)
    np.testing.assert_allclose([w.x, w.y] if hasattr(w, "x") else list(w), ours, atol=1e-4)


@pytest.mark.slow
def test_drake_generous_range_avoids_tiny_range_collides():
    # ORCA's baseline is flown on pd: its piecewise-constant-jerk reference makes the flatness
    # controller diverge (docs/agile.md, "Targets").
    ok = simulate_orca(angle_deg=90.0, neighbor_distance_m=40.0, controller="pd")
    bad = simulate_orca(angle_deg=90.0, neighbor_distance_m=1.5, controller="pd")
    assert not ok.collided and ok.min_separation_m >= 1.42
    assert bad.collided


def test_bad_config():
    with pytest.raises(ValueError, match="radius_scale"):
        OrcaConfig(radius_scale=0.0)
    with pytest.raises(ValueError, match="neighbor_distance_m"):
        simulate_orca(angle_deg=90.0, neighbor_distance_m=-1.0)
