"""ORCA against many neighbours (core/orca_rule): RVO2's linear program, checked against pyrvo."""

from __future__ import annotations

import numpy as np
import pytest

from drake_ca.core import orca_rule
from drake_ca.core.orca_rule import orca_velocity, orca_velocity_many

R, TAU, VMAX = 1.562, 10.0, 21.67
KW = dict(radius_m=R, time_horizon_s=TAU, max_speed_m_s=VMAX)


def test_one_neighbour_is_the_two_agent_rule():
    rng = np.random.default_rng(0)
    for _ in range(500):
        pa, va, pb, vb, pref = rng.normal(size=(5, 2)) * 10
        np.testing.assert_allclose(orca_velocity_many(pa, va, [(pb, vb)], pref, **KW),
                                   orca_velocity(pa, va, pb, vb, pref, **KW), atol=1e-12)


def test_no_neighbour_is_the_preferred_velocity_within_the_speed_disc():
    np.testing.assert_allclose(orca_velocity_many([0, 0], [1, 0], [], [3.0, 4.0], **KW), [3.0, 4.0])
    out = orca_velocity_many([0, 0], [1, 0], [], [30.0, 40.0], **KW)
    assert np.linalg.norm(out) == pytest.approx(VMAX)


def test_the_result_satisfies_every_half_plane_when_it_can():
    p = np.array([[0.0, 0.0], [20.0, 0.0], [0.0, 20.0], [-20.0, 5.0]])
    v = np.array([[16.67, 0.0], [-16.67, 0.0], [0.0, -16.67], [16.67, 0.0]])
    lines = [orca_rule.orca_half_plane(p[0], v[0], p[j], v[j], radius_m=R, time_horizon_s=TAU, time_step_s=0.05)
             for j in (1, 2, 3)]
    out = orca_velocity_many(p[0], v[0], [(p[j], v[j]) for j in (1, 2, 3)], v[0], **KW)
    for point, direction in lines:  # permitted: left of each line (det <= 0)
        assert direction[0] * (point[1] - out[1]) - direction[1] * (point[0] - out[0]) <= 1e-9
    assert np.linalg.norm(out) <= VMAX + 1e-9
    assert np.linalg.norm(out - v[0]) > 0.1  # it had to change


def _pyrvo_step(pyrvo, p, v, pref):
    sim = pyrvo.RVOSimulator()
    sim.set_time_step(0.05)
    for i in range(len(p)):
        sim.add_agent(tuple(p[i]), 100.0, 20, TAU, TAU, R / 2, VMAX, tuple(v[i]))
        sim.set_agent_pref_velocity(i, tuple(pref[i]))
    sim.do_step()
    out = []
    for i in range(len(p)):
        w = sim.get_agent_velocity(i)
        out.append([w.x, w.y] if hasattr(w, "x") else list(w))
    return np.array(out)


def _ours(p, v, pref):
    n = len(p)
    return np.array([orca_velocity_many(p[i], v[i], [(p[j], v[j]) for j in range(n) if j != i], pref[i], **KW)
                     for i in range(n)])


def test_against_rvo2_many_agents():
    pyrvo = pytest.importorskip("pyrvo")
    rng = np.random.default_rng(1)
    for _ in range(40):
        n = int(rng.integers(3, 13))
        p, v, pref = rng.uniform(-15, 15, (n, 2)), rng.normal(size=(n, 2)) * 12, rng.normal(size=(n, 2)) * 12
        np.testing.assert_allclose(_ours(p, v, pref), _pyrvo_step(pyrvo, p, v, pref), atol=1e-4)


def test_against_rvo2_when_no_velocity_is_safe(monkeypatch):
    # crowded, fast agents: the half-planes have no common point, RVO2's linearProgram3 decides
    # (float32 in RVO2 against float64 here: within 1e-2 m/s, nearly all within 1e-4)
    pyrvo = pytest.importorskip("pyrvo")
    calls = []
    lp3 = orca_rule._lp3
    monkeypatch.setattr(orca_rule, "_lp3", lambda *a: calls.append(1) or lp3(*a))
    rng = np.random.default_rng(5)
    errors = []
    for _ in range(100):
        n = int(rng.integers(3, 9))
        p, v = rng.uniform(-3, 3, (n, 2)), rng.normal(size=(n, 2)) * 15
        errors += list(np.abs(_ours(p, v, v) - _pyrvo_step(pyrvo, p, v, v)).max(axis=1))
    assert len(calls) > 100
    assert max(errors) < 1e-2 and np.mean(np.array(errors) < 1e-4) > 0.98
