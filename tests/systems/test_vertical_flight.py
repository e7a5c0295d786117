"""The vertical strategy (vc) in the Drake systems: the own decision, 3-row plans, the band."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_ca.core.config import EncounterConfig
from drake_ca.core.encounter import general_encounter, standard_encounter
from drake_ca.core.family import family_of
from drake_ca.core.maneuvers import plan_own_maneuver
from drake_ca.core.minsnap import N_COEF
from drake_ca.core.policy import DC, FixedManeuver
from drake_ca.core.vertical.family import plan_own_vertical_maneuver
from drake_ca.core.vertical.plan import VerticalManeuverBatch
from drake_ca.sim.flight import fly
from drake_ca.sim.simulation import default_end_time
from drake_ca.sim.tracking import UNFLYABLE_THRESHOLD_M
from drake_ca.systems.decision import DecisionSystem
from drake_ca.systems.trajectory import straight_plan
from drake_ca.systems.uav import DEFAULT_ALTITUDE_M
from drake_ca.systems.world import MakeEncounterDiagram
from tests.legacy_vc import legacy_vc

BAND = legacy_vc(altitude_band_m=5.0)
EARLY = legacy_vc(altitude_band_m=5.0, push_fraction=0.05, return_factor=4.0)


def _z(coeffs: np.ndarray, breaks: np.ndarray, t: np.ndarray) -> np.ndarray:
    """z of normalised coefficients (4, 8, 3) at absolute times t (own Horner, no Drake)."""
    seg = np.clip(np.searchsorted(breaks, t, side="right") - 1, 0, 3)
    s = (t - breaks[seg]) / (breaks[seg + 1] - breaks[seg])
    return sum(coeffs[seg, k, 2] * s**k for k in range(N_COEF))


@pytest.mark.parametrize("config", [BAND, EARLY], ids=["paper", "early"])
def test_both_uavs_plan_complementary_vertical_maneuvers_from_their_own_views(config):
    rng = np.random.default_rng(16)
    checked = 0
    for _ in range(60):
        enc = general_encounter(rng.uniform(5.0, 180.0), rng.uniform(5.0, 40.0), speed_a_m_s=16.67,
                                speed_b_m_s=rng.uniform(8.0, 20.0), miss_distance_m=rng.uniform(0.0, 1.0),
                                miss_side=rng.choice([-1.0, 1.0]))
        m = rng.uniform(0.0, 5.0)
        t_now = rng.uniform(0.0, 5.0)
        out = [m, 0.0, 0.0]
        ra = plan_own_vertical_maneuver(enc.p_a, enc.v_a, enc.p_b, enc.v_b, t_now_s=t_now, outputs=out, config=config)
        rb = plan_own_vertical_maneuver(enc.p_b, enc.v_b, enc.p_a, enc.v_a, t_now_s=t_now, outputs=out, config=config)
        assert ra["active"] == rb["active"]
        if not ra["active"]:
            continue
        checked += 1
        assert ra["inputs"] == rb["inputs"]  # bitwise
        assert ra["magnitude"] == rb["magnitude"] == m
        assert ra["role"] == -rb["role"] and abs(ra["role"]) == 1 and ra["is_reference"] != rb["is_reference"]
        assert ra["strategy"] == rb["strategy"] == "vc"
        assert np.array_equal(ra["breaks"], rb["breaks"])
        assert np.array_equal(ra["coefficients"][..., 2], -rb["coefficients"][..., 2])
        # Definitions (docs/vertical.md): the largest altitude change is the magnitude, the
        # plan starts and ends at the cruise altitude (z = 0 here), and x-y is the own line.
        b = np.asarray(ra["breaks"])
        t = np.linspace(b[0], b[-1], 20001)
        z = _z(ra["coefficients"], b, t)
        assert np.max(np.abs(z)) == pytest.approx(m, abs=1e-6 * max(m, 1.0))
        assert np.max(np.abs(z)) <= m * (1.0 + 1e-12) + 1e-15
        assert ra["role"] * z[np.argmax(np.abs(z))] >= 0.0  # the climber climbs
        assert abs(z[0]) < 1e-12 and abs(z[-1]) < 1e-9
        end = ra["coefficients"][3].sum(axis=0)[:2]
        assert end == pytest.approx(enc.p_a + enc.v_a * (b[-1] - t_now), abs=1e-9)
    assert checked > 40


def test_the_dispatcher_keeps_the_lateral_planner_bit_for_bit():
    enc = standard_encounter(90.0, 20.0, speed_m_s=16.67)
    for out in ([1.5, 0.0, 0.0], [0.0, 20.0, 1.0]):
        a = family_of(EncounterConfig()).plan_own(enc.p_a, enc.v_a, enc.p_b, enc.v_b, t_now_s=1.0, outputs=out, config=EncounterConfig())
        b = plan_own_maneuver(enc.p_a, enc.v_a, enc.p_b, enc.v_b, t_now_s=1.0, outputs=out, config=EncounterConfig())
        assert a.keys() == b.keys() and np.array_equal(a["coefficients"], b["coefficients"])
        assert a["coefficients"].shape == (4, 8, 2)


def _fly(diagram, h, enc, r, **kw):
    simulator = Simulator(diagram)
    headings = h.SetEncounter(simulator.get_mutable_context(), encounter=enc, detection_range_m=r)
    return fly(simulator, h, headings_rad=headings, context_accuracy=1e-3, **kw)


@pytest.mark.parametrize(("angle", "r", "config", "m"), [
    (180.0, 25.70, BAND, 0.81),   # the paper-timing optimum (docs/vertical.md's table)
    (90.0, 18.18, BAND, 0.81),
    (90.0, 13.60, EARLY, 2.21),   # the early push (f 0.05, k 4)
])
def test_drake_flies_a_vertical_encounter_inside_the_band_and_returns(angle, r, config, m):
    diagram, h = MakeEncounterDiagram(policy=VerticalManeuverBatch([m], config=config), encounter_config=config,
                                      decision_trigger="witness")
    enc = standard_encounter(angle, r, speed_m_s=16.67).at(-1.0)
    t_end = default_end_time(angle, r, config, 1.0)  # the vertical timing's t5 + 3 s
    flight = _fly(diagram, h, enc, r, t_end_s=t_end)
    ra, rb = flight.decisions["a"], flight.decisions["b"]
    assert ra.active and rb.active and ra.time_s == rb.time_s
    assert ra.breaks_s[4] + 3.0 == pytest.approx(t_end, abs=1e-4) and flight.sim_time_s == t_end
    assert ra.inputs == rb.inputs and ra.breaks_s == rb.breaks_s  # bitwise, from their own views
    assert ra.role == -rb.role and abs(ra.role) == 1 and ra.magnitude == rb.magnitude == m
    assert flight.plans["a"].rows() == 3 and flight.plans["b"].rows() == 3
    assert not flight.collided
    assert flight.altitude_band_m == 5.0
    for key in ("a", "b"):
        err = flight.max_tracking_error_m[key]
        assert err <= UNFLYABLE_THRESHOLD_M
        z = flight.states[key][:, 2]
        # the band is never left; the largest excursion is the magnitude, to tracking error
        assert flight.max_altitude_excursion_m[key] == pytest.approx(np.max(np.abs(z - DEFAULT_ALTITUDE_M)))
        assert flight.max_altitude_excursion_m[key] <= config.altitude_band_m
        assert abs(flight.max_altitude_excursion_m[key] - m) <= err + 1e-6
        after = flight.times_s >= ra.breaks_s[4]
        assert np.max(np.abs(z[after] - DEFAULT_ALTITUDE_M)) < 1e-2
        assert abs(z[-1] - DEFAULT_ALTITUDE_M) < 1e-3
    climber = "a" if ra.role == 1 else "b"
    assert np.max(flight.states[climber][:, 2]) > DEFAULT_ALTITUDE_M + 0.9 * m


def test_own_frame_vertical_flight_equals_world_frame_flight():
    # The plan's x-y is rotated into each UAV's frame, z is not (a bug there would put the
    # UAVs at a garbage altitude in the own-frame diagram).
    enc = general_encounter(70.0, 20.0, speed_a_m_s=16.67, speed_b_m_s=13.0, miss_distance_m=0.4,
                            miss_side=1.0).at(-1.0)
    policy = VerticalManeuverBatch([2.2], config=EARLY)
    own = _fly(*MakeEncounterDiagram(policy=policy, decision_trigger="witness", encounter_config=EARLY),
               enc, 20.0, t_end_s=12.0)
    world = _fly(*MakeEncounterDiagram(policy=policy, decision_trigger="witness", encounter_config=EARLY,
                                       world_frame=True), enc, 20.0, t_end_s=12.0)
    assert any(abs(h) > 0.1 for h in own.headings_rad.values())
    assert own.min_separation_m == pytest.approx(world.min_separation_m, abs=1e-6)
    for key in ("a", "b"):
        assert own.states[key][-1, 0:3] == pytest.approx(world.states[key][-1, 0:3], abs=1e-6)
        assert own.max_altitude_excursion_m[key] == pytest.approx(world.max_altitude_excursion_m[key], abs=1e-6)
        assert own.max_altitude_excursion_m[key] == pytest.approx(2.2, abs=1e-3)


def test_lateral_flight_has_no_band():
    diagram, h = MakeEncounterDiagram(policy=FixedManeuver(DC, 20.0), decision_trigger="witness")
    flight = _fly(diagram, h, standard_encounter(90.0, 30.0, speed_m_s=16.67).at(-1.0), 30.0, t_end_s=3.0)
    assert flight.altitude_band_m is None and flight.plans["a"].rows() == 2
    assert flight.max_altitude_excursion_m["a"] < 0.05


@pytest.mark.parametrize("build", [
    lambda cfg, alt: MakeEncounterDiagram(policy=VerticalManeuverBatch([1.0]), encounter_config=cfg, altitude_m=alt),
    lambda cfg, alt: DecisionSystem(nominal_plan=straight_plan([0.0, 0.0], [16.67, 0.0]), detection_range_m=20.0,
                                    policy=VerticalManeuverBatch([1.0]), config=cfg, altitude_m=alt),
])
def test_a_band_reaching_the_ground_is_refused_before_any_flight(build):
    with pytest.raises(ValueError) as err:
        build(legacy_vc(), DEFAULT_ALTITUDE_M)  # the config's default band, 10 m
    assert str(err.value) == "altitude_band_m=10 is outside the allowed range (0, 10)"
    with pytest.raises(ValueError, match=r"altitude_band_m=12 is outside the allowed range \(0, 10\)"):
        build(legacy_vc(altitude_band_m=12.0), DEFAULT_ALTITUDE_M)
    build(legacy_vc(), 20.0)  # a higher cruise altitude holds the default band
    build(legacy_vc(altitude_band_m=math.nextafter(10.0, 0.0)), DEFAULT_ALTITUDE_M)


def test_a_vertical_decision_system_needs_the_cruise_altitude():
    with pytest.raises(ValueError, match="altitude_m is required with maneuver_family 'vc'"):
        DecisionSystem(nominal_plan=straight_plan([0.0, 0.0], [16.67, 0.0]), detection_range_m=20.0,
                       policy=VerticalManeuverBatch([1.0], config=BAND), config=BAND)
