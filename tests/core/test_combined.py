"""The combined sc+dc maneuver family and the closed-form flatness flyability predicate."""

import numpy as np
import pytest

from drake_ca.core.config import EncounterConfig
from drake_ca.core.detection import detection_ranges
from drake_ca.core.flat_inverse import plan_rotor_thrusts
from drake_ca.core.lateral.flyability import PLANT_YAW_ALONG_X_RAD, FlatFlyability
from drake_ca.core.maneuvers import combined_offset, maneuver_offset, single_uav_maneuver
from drake_ca.core.policy import DC, SC, SCDC, CombinedManeuverBatch, FixedManeuver, decode_maneuver

CFG = EncounterConfig()
COMBINED = EncounterConfig(maneuver_family="sc+dc")


def test_combined_offset_reduces_to_sc_and_dc_to_the_bit():
    rng = np.random.default_rng(3)
    v = rng.normal(size=(50, 2)) * 10
    tau, mag = rng.uniform(0.2, 5, 50), rng.uniform(0, 5, 50)
    role = rng.choice([-1.0, 1.0], 50)
    sc = maneuver_offset(v, np.full(50, SC), mag, tau, role)
    dc = maneuver_offset(v, np.full(50, DC), 6 * mag, tau, np.zeros(50))
    assert np.array_equal(combined_offset(v, mag, np.zeros(50), tau, role), sc)
    assert np.array_equal(combined_offset(v, np.zeros(50), 6 * mag, tau, np.zeros(50)), dc)


def test_combined_offset_is_the_vector_sum():
    """Independent: along-track role*dV*tau plus across-track tau*V*tan(phi) (left normal)."""
    off = combined_offset(np.array([[0.0, 10.0]]), np.array([2.0]), np.array([-30.0]), np.array([1.5]),
                          np.array([-1.0]))
    # u = +y, left normal n = -x; phi = -30 turns right (toward +x).
    assert np.allclose(off, [[1.5 * 10.0 * np.tan(np.radians(30.0)), -2.0 * 1.5]])


def test_decode_maneuver_families():
    out = np.array([[3.0, 20.0, 0.9], [3.0, 20.0, 0.1], [9.0, 99.0, 0.9]])
    s, dv, phi = decode_maneuver(out, CFG)
    assert s.tolist() == [DC, SC, DC] and dv.tolist() == [0.0, 3.0, 0.0] and phi.tolist() == [20.0, 0.0, 30.0]
    s, dv, phi = decode_maneuver(out, COMBINED, combined=True)
    assert s.tolist() == [SCDC] * 3 and dv.tolist() == [3.0, 3.0, 5.0] and phi.tolist() == [20.0, -20.0, 30.0]


@pytest.mark.parametrize("angle", [10.0, 90.0, 180.0])
def test_combined_family_with_one_magnitude_is_the_paper_maneuver(angle):
    """r* of sc+dc (dV, 0) equals SC dV's; (0, +phi) equals DC phi's (geometry, no veto)."""
    r_sc = detection_ranges(FixedManeuver(SC, 3.0), [angle], config=CFG).r_star_m
    r_dc = detection_ranges(FixedManeuver(DC, 20.0), [angle], config=CFG).r_star_m
    r_c = detection_ranges(CombinedManeuverBatch([3.0, 0.0], [0.0, 20.0]), [angle], config=COMBINED).r_star_m
    assert r_c[0, 0] == r_sc[0, 0] and r_c[1, 0] == r_dc[0, 0]


@pytest.mark.parametrize(("strategy", "mag", "tau", "role", "heading"), [
    (DC, 30.0, 1.5, 0, None), (DC, 30.0, 1.2, 0, None), (SC, 4.0, 0.8, 1, None), (SC, 4.0, 0.8, -1, None),
    (SCDC, 3.0, 0.8, 1, -20.0), (SCDC, 2.0, 2.0, -1, 25.0),
])
def test_flat_predicate_matches_the_flat_inverse_of_the_time_domain_plan(strategy, mag, tau, role, heading):
    """The batched bump-derivative path against plan_rotor_thrusts on the min-snap plan
    itself (4000 uniform samples): extreme thrust fractions agree to the sampling error."""
    ff = FlatFlyability(CFG, margin_fraction=0.0, points_per_segment=200)
    br, co = single_uav_maneuver(speed_m_s=16.67, strategy=DC if strategy == DC else SC, magnitude=mag, tau_s=tau,
                                 role=role, reaction_time_s=CFG.reaction_time_s, heading_change_deg=heading)
    u = plan_rotor_thrusts(br, co, vehicle=CFG.vehicle, yaw_rad=PLANT_YAW_ALONG_X_RAD, num_samples=4000)
    u = u / CFG.vehicle.max_rotor_thrust_n
    lo, hi = ff.peak_thrust_fractions(strategy, 16.67, mag, tau, role, heading)
    assert lo[0] == pytest.approx(u.min(), abs=0.01) and hi[0] == pytest.approx(u.max(), abs=0.01)
    assert bool(ff(strategy, 16.67, mag, tau, role, heading)[()]) == bool(u.min() >= 0 and u.max() <= 1)


def test_flat_predicate_straight_flight_is_hover_thrust():
    """No maneuver: every rotor carries m g / 4 (independent: the vehicle table)."""
    ff = FlatFlyability(CFG, margin_fraction=0.0)
    lo, hi = ff.peak_thrust_fractions(DC, 16.67, 0.0, 2.0, 0)
    hover = CFG.vehicle.mass_kg * CFG.vehicle.gravity_m_s2 / 4 / CFG.vehicle.max_rotor_thrust_n
    assert lo[0] == pytest.approx(hover) and hi[0] == pytest.approx(hover)
