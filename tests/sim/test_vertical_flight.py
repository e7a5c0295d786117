"""The vertical strategy (vc) flown in Drake: the rotor predicate open loop, the closed loop at r*.

Issue 16: "The rotor predicate's thrusts for a vertical plan, flown open loop, reproduce it
within 1e-3 m", and the flatness controller flies vc encounters at their geometric optimum
r* without collision and within the tracking threshold.
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.polynomial import Polynomial
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drake_ca.core.config import VehicleConfig
from drake_ca.core.vertical.flyability import VerticalFlyability
from drake_ca.core.vertical.plan import VerticalManeuverBatch, single_uav_vertical_maneuver
from drake_ca.evaluation.offline import vertical_optimum
from drake_ca.sim.simulation import simulate
from drake_ca.sim.tracking import UNFLYABLE_THRESHOLD_M
from drake_ca.systems.plant import MakeQuadrotorPlant
from drake_ca.systems.uav import DEFAULT_ALTITUDE_M
from tests.legacy_vc import legacy_vc

VEHICLE = VehicleConfig()
BUMP = legacy_vc(altitude_band_m=5.0)
EARLY = legacy_vc(altitude_band_m=5.0, push_fraction=0.05, return_factor=4.0)
STEP = legacy_vc(altitude_band_m=5.0, vertical_profile="step")


def _segments(breaks, coeffs, axis: int, derivative: int = 0):
    """Physical-time ascending coefficients of one axis per segment (normalised -> physical)."""
    out = []
    for seg in range(len(breaks) - 1):
        h = breaks[seg + 1] - breaks[seg]
        c = coeffs[seg, :, axis] / h ** np.arange(coeffs.shape[1])
        for _ in range(derivative):
            c = c[1:] * np.arange(1, len(c))
        out.append(c)
    return out


def _value(breaks, segs, t):
    seg = np.clip(np.searchsorted(breaks, t, side="right") - 1, 0, len(segs) - 1)
    x = t - breaks[seg]
    return np.array([np.polynomial.polynomial.polyval(xi, segs[s]) for xi, s in zip(x, seg, strict=True)])


def _open_loop(breaks, coeffs):
    """Fly the plant on u_i = m (g + a_z(t)) / 4 (exact polynomial input) from the plan's start."""
    m, g = VEHICLE.mass_kg, VEHICLE.gravity_m_s2
    acc = _segments(breaks, coeffs, 2, derivative=2)
    thrust = []
    for c in acc:
        u = m / 4.0 * c
        u[0] += m * g / 4.0
        thrust.append(np.array([[Polynomial(u)] for _ in range(4)], dtype=object))
    # hover after t5 (a_z = 0 there): one more constant segment
    hover = np.array([[Polynomial([m * g / 4.0])] for _ in range(4)], dtype=object)
    end = breaks[-1] + 1.0
    u_pp = PiecewisePolynomial(thrust + [hover], list(breaks) + [end])
    builder = DiagramBuilder()
    plant = builder.AddSystem(MakeQuadrotorPlant(VEHICLE))
    source = builder.AddSystem(TrajectorySource(u_pp))
    builder.Connect(source.get_output_port(0), plant.get_input_port(0))
    log = LogVectorOutput(plant.get_output_port(0), builder)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    context.SetTime(breaks[0])
    x0 = np.zeros(12)
    x0[0:3] = [coeffs[0, 0, 0], coeffs[0, 0, 1], DEFAULT_ALTITUDE_M + coeffs[0, 0, 2]]
    x0[6:9] = [_segments(breaks, coeffs, ax)[0][1] for ax in range(3)]  # p'(t1)
    plant.GetMyMutableContextFromRoot(context).SetContinuousState(x0)
    integrator = simulator.get_mutable_integrator()
    integrator.set_target_accuracy(1e-10)
    integrator.set_maximum_step_size(0.01)
    simulator.AdvanceTo(end)
    data = log.FindLog(context)
    samples = np.linspace(breaks[0], end, 4001)
    return u_pp, np.asarray(data.sample_times()), np.asarray(data.data()).T, samples


@pytest.mark.parametrize("config", [BUMP, EARLY, STEP], ids=["bump", "early", "step"])
@pytest.mark.parametrize("role", [1.0, -1.0], ids=["climb", "descend"])
def test_rotor_predicate_thrusts_flown_open_loop_reproduce_the_plan(config, role):
    tau = 0.6
    fly = VerticalFlyability(config)
    if config.vertical_profile == "step":
        magnitude = 5.0  # the largest push, feasible: a_z in [-5/6 g, 5 g] (climber)
    else:  # 0.98 of the largest flyable magnitude (the a_z = -g edge is linear in it)
        lo, hi = fly.vertical_acceleration_range(1.0, tau, role)  # per metre of magnitude
        g = VEHICLE.gravity_m_s2
        magnitude = min(0.98 * min(g / -float(lo), 7.0 * g / float(hi)), config.altitude_band_m)
    breaks, coeffs = single_uav_vertical_maneuver(speed_m_s=16.67, magnitude=magnitude, tau_s=tau, role=role,
                                                  config=config)
    u_pp, t, x, samples = _open_loop(breaks, coeffs)
    # the predicate's thrust range is the sampled range of the thrusts flown (four equal rotors)
    u = np.array([u_pp.value(s)[:, 0] for s in samples])
    assert np.all(u == u[:, :1])
    lo_f, hi_f = fly.thrust_fractions(magnitude, tau, role)
    u_max = VEHICLE.max_rotor_thrust_n
    assert u.min() / u_max == pytest.approx(min(float(lo_f), 0.25 * VEHICLE.mass_kg * VEHICLE.gravity_m_s2 / u_max),
                                            abs=1e-6)
    assert u.max() / u_max == pytest.approx(float(hi_f), abs=1e-6)
    assert fly(3, 16.67, magnitude, tau, role) and u.min() >= 0.0 and u.max() <= u_max
    # flown open loop: the plan's z within 1e-3 m (level, on the line in x-y, no rotation)
    inside = t <= breaks[-1]
    z_plan = DEFAULT_ALTITUDE_M + _value(breaks, _segments(breaks, coeffs, 2), t[inside])
    assert np.max(np.abs(x[inside, 2] - z_plan)) < 1e-3
    assert np.max(np.abs(x[:, 0] - 16.67 * (t - breaks[0]))) < 1e-6
    assert np.max(np.abs(x[:, 1])) < 1e-9 and np.max(np.abs(x[:, 3:6])) < 1e-9
    climb = np.max(role * (x[:, 2] - DEFAULT_ALTITUDE_M))
    assert climb > 0.1  # it did move
    assert abs(x[-1, 2] - DEFAULT_ALTITUDE_M) < 1e-3 and abs(x[-1, 8]) < 1e-3  # back, at rest in z


def _fly_at_optimum(config, angles, controller):
    rows = []
    for res in vertical_optimum(angles, config=config):
        out = simulate(angle_deg=res.angle_deg, range_m=res.r_star_m, encounter_config=config, controller=controller,
                       policy=VerticalManeuverBatch([res.magnitude], config=config))
        rows.append((res, out))
    return rows


@pytest.mark.slow
@pytest.mark.parametrize("config", [BUMP, EARLY, STEP], ids=["bump", "early", "step"])
def test_flatness_flies_vertical_encounters_at_the_geometric_optimum(config):
    for res, out in _fly_at_optimum(config, [30.0, 90.0, 180.0], "flatness"):
        assert not out.collided and out.min_separation_m >= out.collision_distance_m
        assert max(out.max_tracking_error_m.values()) <= UNFLYABLE_THRESHOLD_M
        s = out.summary()
        assert s["altitude_band_m"] == 5.0
        for key in ("a", "b"):
            assert s["max_altitude_excursion_m"][key] <= 5.0 + out.max_tracking_error_m[key]
        assert {d["role"] for d in s["decisions"].values()} == {-1, 1}
        assert all(d["magnitude"] == res.magnitude for d in s["decisions"].values())


@pytest.mark.slow
@pytest.mark.parametrize("config", [BUMP, STEP], ids=["bump", "step"])
def test_pd_flies_vertical_encounters_without_crashing(config):
    for _, out in _fly_at_optimum(config, [90.0, 180.0], "pd"):
        assert not out.diverged and out.controller == "pd"
        assert max(out.max_tracking_error_m.values()) <= UNFLYABLE_THRESHOLD_M
