"""The monitor flown in Drake (issue 17, item 3): a non-cooperating peer, incoherent roles, and
decide-once unchanged bit for bit."""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_ca.core.config import EncounterConfig
from drake_ca.core.encounter import Encounter, standard_encounter
from drake_ca.core.maneuvers import sees_other_on_left
from drake_ca.core.policy import DC, FixedManeuver
from drake_ca.core.sensing import MonitorConfig, ObservationModel, SensorConfig
from drake_ca.core.vertical.plan import VerticalManeuverBatch, single_uav_vertical_maneuver
from drake_ca.sim.flight import Sensing, fly
from drake_ca.systems.world import MakeEncounterDiagram
from tests.legacy_vc import legacy_vc

V = 16.67
STEP = legacy_vc(altitude_band_m=5.0, vertical_profile="step")
COURSE = legacy_vc(altitude_band_m=5.0, vertical_profile="step", role_rule="course")
D_COL = STEP.collision_distance_m


def _fly(config, policy, encounter, r, observations, drivers=("decision", "decision"), trigger="external",
         t_end_s=8.0, start_s=0.9):
    monitors = any(o.monitor is not None for o in observations.values())
    diagram, h = MakeEncounterDiagram(drivers=drivers, policy=policy, encounter_config=config,
                                      decision_trigger=trigger, monitors=monitors)
    simulator = Simulator(diagram)
    headings = h.SetEncounter(simulator.get_mutable_context(), encounter=encounter, detection_range_m=r,
                              observations=observations)
    sensing = Sensing(start_s=start_s) if trigger == "external" else None
    return fly(simulator, h, headings_rad=headings, t_end_s=t_end_s, context_accuracy=1e-3, sensing=sensing)


def _z_at(breaks, coeffs, t):
    seg = min(int(np.searchsorted(breaks, t, side="right")) - 1, len(breaks) - 2)
    s = (t - breaks[seg]) / (breaks[seg + 1] - breaks[seg])
    return float(np.polynomial.polynomial.polyval(s, coeffs[seg, :, 2]))


@pytest.mark.parametrize(("angle", "r"), [(180.0, 28.0), (90.0, 22.0)])
def test_a_straight_peer_that_should_climb_collides_decide_once_and_not_with_the_monitor(angle, r):
    # UAV A decides (the peer B flies straight) and, head-on or at 90 deg with no miss, takes the
    # descender's role (the SC reference rule: B is the reference), so it counts on B to climb.
    w = 2 * V * math.sin(math.radians(angle) / 2)
    tau = r / w - STEP.reaction_time_s  # the decision at range r, t3 at the crossing
    # Why this range. The descender alone (0.9 g; its push is cut short by the band the 5 g
    # climber would need, then it brakes at 0.15 g) is well below d_col at t3; the climber
    # alone would be well above it.
    for role, check in ((-1.0, lambda dz: abs(dz) < D_COL - 0.5), (1.0, lambda dz: dz > D_COL + 1.0)):
        b, c = single_uav_vertical_maneuver(speed_m_s=V, magnitude=5.0, tau_s=tau, role=role, config=STEP)
        assert check(_z_at(b, c, STEP.reaction_time_s + tau))
    # The monitor waits (grace) until a peer pushing even at 0.9 g would climb at 1 m/s, plus 5
    # sensor periods: t1 + 0.1 + 1 / (0.9 g) + 0.05 = t1 + 0.263 s, i.e. the tick t1 + 0.27 s. By
    # then A has descended for 0.17 s (-1.5 m/s), keeps its -0.9 g for the 0.1 s reaction
    # (-2.4 m/s), and a 5 g climb beats continuing the descent only if about 0.35 s remain:
    # t3 - t1 >= 0.27 + 0.1 + 0.35 = 0.72 s, r >= 0.72 w = 24 m head-on, 17 m at 90 deg; r is
    # taken a few metres above that.
    enc = standard_encounter(angle, r, speed_m_s=V).at(-1.0)
    policy = VerticalManeuverBatch([5.0], config=STEP)
    once = _fly(STEP, policy, enc, r, {"a": ObservationModel()}, drivers=("decision", "straight"))
    mon = _fly(STEP, policy, enc, r, {"a": ObservationModel(monitor=MonitorConfig())}, drivers=("decision", "straight"))
    assert once.decisions["a"].role == -1 and mon.decisions["a"].role == -1
    assert once.collided and once.monitor_actions == {"a": 0}
    assert not mon.collided
    escapes = mon.decision_records["a"][1:]
    assert mon.monitor_actions["a"] == len(escapes) >= 1
    first = escapes[0]
    assert first.strategy == "escape" and first.role == 1 and first.magnitude == 5.0  # climbs at 5 g
    assert first.time_s == pytest.approx(mon.decisions["a"].time_s + 0.27, abs=1e-9)
    assert mon.max_altitude_excursion_m["a"] <= 5.0 + mon.max_tracking_error_m["a"]
    assert abs(mon.states["a"][-1, 2] - 10.0) < 1e-2  # back at the cruise altitude


def _turned(angle, r, heading_deg=0.5, lead_s=1.0):
    """Zero-miss encounter at range r (equal speeds), A's course ``heading_deg`` (exact lines)."""
    h, th = math.radians(heading_deg), math.radians(heading_deg + angle)
    va, vb = V * np.array([math.cos(h), math.sin(h)]), V * np.array([math.cos(th), math.sin(th)])
    t = r / np.linalg.norm(vb - va) + lead_s
    return Encounter(-va * t, va, -vb * t, vb)


def test_incoherent_roles_collide_decide_once_and_not_with_the_monitor():
    # The course rule (the larger world course climbs) at its documented weak spot, the
    # 0/360 deg wrap: A flies at a course of 0.5 deg, B at 90.5 deg. B sees A's velocity with a
    # bias of -0.3 m/s across x, i.e. A's course as 0.5 - 1.03 = -0.53 = 359.47 deg > 90.5 deg:
    # from B's view A climbs, so B descends; from A's (true) view B climbs, so A descends. Both
    # descend at 0.9 g, side by side in z: decide-once collides.
    # The monitor's tie-break is the SC reference rule, which the bias does not flip at 90 deg
    # (each side is cross(v_own + v_other, p_other - p_own), far from 0 next to a 0.3 m/s bias):
    # both views agree on the reference, so the other one reverses (climbs) and the reference
    # keeps its sense.
    r = 18.0
    enc = _turned(90.0, r)
    policy = VerticalManeuverBatch([5.0], config=COURSE)

    def obs(monitor):
        mon = MonitorConfig() if monitor else None
        return {"a": ObservationModel(monitor=mon),
                "b": ObservationModel(sensor=SensorConfig(velocity_bias_m_s=(0.0, -0.3)), monitor=mon)}

    once = _fly(COURSE, policy, enc, r, obs(False))
    assert once.decisions["a"].role == once.decisions["b"].role == -1
    assert once.collided
    mon = _fly(COURSE, policy, enc, r, obs(True))
    assert mon.decisions["a"].role == mon.decisions["b"].role == -1
    assert not mon.collided
    # the SC reference rule on the true lines (A's own view: B's bias does not enter it)
    ref = "a" if sees_other_on_left(enc.p_a, enc.v_a, enc.p_b, enc.v_b) else "b"
    other = "b" if ref == "a" else "a"
    reversed_ = mon.decision_records[other][1:]
    assert reversed_ and reversed_[0].role == 1 and not reversed_[0].is_reference
    assert all(e.role == -1 and e.is_reference for e in mon.decision_records[ref][1:])
    assert max(mon.monitor_actions.values()) <= 2


# -- decide-once unchanged -------------------------------------------------------------------

def _digest(flight):
    return hashlib.sha256(b"".join(flight.states[k].tobytes() for k in "ab")).hexdigest()[:16]


def _noisy(estimator, **kw):
    return {k: ObservationModel(sensor=SensorConfig(position_noise_std_m=0.05, velocity_noise_std_m_s=0.05, seed=seed),
                                estimator=estimator, **kw) for k, seed in (("a", 7), ("b", 8))}


STEP_POLICY = VerticalManeuverBatch([5.0], config=STEP)
# Flown with the code before the monitor and the 3-D sensing existed (commit cad0eb7): min
# separation, time of the closest approach, and a digest of both UAVs' logged states.
# Re-recorded when the model's arithmetic became CPU-independent (drake_ca.core.portable): the
# separations and times moved by at most 6.0e-12 m and 1.3e-13 s, the states in their last
# bits. Compared bit for bit across machines because they are the same bits on every x86-64
# by construction (tests/test_portability.py runs this test under a second OpenBLAS kernel).
BEFORE = [
    ("vc kalman 180", STEP, STEP_POLICY, 180.0, 11.598, "kalman", "external",
     (1.4280201100999477, 1.3363903715714098, "8b2e3ba0821ed6b6")),
    ("vc none 90", STEP, STEP_POLICY, 90.0, 9.0, "none", "external",
     (1.659749316182759, 1.3563644373396704, "7282e6f17aab38c6")),
    ("dc predict 90", EncounterConfig(), FixedManeuver(DC, 20.0), 90.0, 20.0, "predict", "external",
     (5.485577998772435, 1.7204246554694904, "5ba625e8d234c8bf")),
    ("vc witness 180", STEP, STEP_POLICY, 180.0, 11.598, None, "witness",
     (1.5058908320763595, 1.3358423020153782, "c61b7ebf8a69bb0d")),
]


@pytest.mark.parametrize(("name", "config", "policy", "angle", "r", "estimator", "trigger", "expected"), BEFORE,
                         ids=[b[0] for b in BEFORE])
def test_monitor_off_is_bitwise_the_flight_before_it(name, config, policy, angle, r, estimator, trigger, expected):
    enc = standard_encounter(angle, r, speed_m_s=V).at(-1.0)
    obs = _noisy(estimator) if estimator else {"a": ObservationModel(), "b": ObservationModel(monitor=None)}
    flight = _fly(config, policy, enc, r, obs, trigger=trigger, t_end_s=6.0, start_s=1.0)
    assert (flight.min_separation_m, flight.t_closest_s, _digest(flight)) == expected
    assert flight.monitor_actions == {"a": 0, "b": 0}
    assert all(len(v) == 1 for v in flight.decision_records.values())
    if config.maneuver_family != "vc":  # the monitor has no effect on a lateral family
        on = _fly(config, policy, enc, r, _noisy(estimator, monitor=MonitorConfig()), trigger=trigger, t_end_s=6.0, start_s=1.0)
        assert (on.min_separation_m, on.t_closest_s, _digest(on)) == expected
