"""Decision systems: coherent decisions on both UAVs, once, at the first trigger instant."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drake_ca.core.config import EncounterConfig
from drake_ca.core.network import NetworkBatch, random_initial_genome
from drake_ca.core.policy import DC, SC, FixedManeuver
from drake_ca.core.sensing import ObservationModel, SensorConfig
from drake_ca.sim.simulation import simulate
from drake_ca.systems.decision import DecisionSystem
from drake_ca.systems.trajectory import straight_plan

SHORT = 3.0


def _coherent(dec):
    a, b = dec["a"], dec["b"]
    assert a is not None and b is not None
    assert a.time_s == b.time_s
    assert a.strategy == b.strategy and a.magnitude == b.magnitude
    assert a.inputs == b.inputs  # bitwise identical canonical inputs
    assert a.is_reference != b.is_reference
    if a.strategy == "sc":
        assert {a.role, b.role} == {1, -1}
    else:
        assert a.role == b.role == 0


@pytest.mark.parametrize("swap", [False, True])
@pytest.mark.parametrize("angle", [30.0, 90.0, 180.0])
def test_sc_decisions_are_coherent_in_either_order(angle, swap):
    r = simulate(angle_deg=angle, range_m=50.0, policy=FixedManeuver(SC, 3.0), t_end_s=SHORT,
                 swap=swap)
    _coherent(r.decisions)
    # t1 = 0 of the standard encounter = the lead time (witness isolated to ~1e-5 s)
    assert r.decisions["a"].time_s == pytest.approx(1.0, abs=1e-4)


def test_swapping_the_labels_swaps_the_records():
    kw = dict(angle_deg=60.0, range_m=40.0, policy=FixedManeuver(SC, 2.0), t_end_s=SHORT)
    plain, swapped = simulate(**kw), simulate(**kw, swap=True)
    for key, other in (("a", "b"), ("b", "a")):
        assert plain.decisions[key].role == swapped.decisions[other].role
        assert plain.decisions[key].inputs == swapped.decisions[other].inputs


def test_network_policy_decisions_are_coherent():
    policy = NetworkBatch([random_initial_genome(3)])
    r = simulate(angle_deg=120.0, range_m=45.0, policy=policy, t_end_s=SHORT)
    _coherent(r.decisions)


@pytest.mark.slow
def test_horizon_delays_the_decision_at_small_angles():
    # 5 deg, r = 60 m: the pair is within range long before t_min - t_H.
    config = EncounterConfig()
    r = simulate(angle_deg=5.0, range_m=60.0, policy=FixedManeuver(DC, 10.0), t_end_s=5.0)
    dec = r.decisions["a"]
    assert dec is None or dec.time_s > 1.0 + 1e-3
    r = simulate(angle_deg=5.0, range_m=60.0, policy=FixedManeuver(DC, 10.0))
    dec = r.decisions["a"]
    w = 2 * config.speed_m_s * math.sin(math.radians(2.5))
    t_min = 60.0 / w
    assert dec.time_s == pytest.approx(1.0 + t_min - config.horizon_s, abs=1e-4)
    _coherent(r.decisions)


def test_decides_once_and_keeps_the_record():
    r = simulate(angle_deg=90.0, range_m=30.0, policy=FixedManeuver(DC, 20.0))
    assert r.decisions["a"].active and len(r.decisions["a"].breaks_s) == 5
    # After the maneuver the UAVs are back on their lines and no collision is predicted.
    assert r.sim_time_s > r.decisions["a"].breaks_s[-1]


def test_noisy_observation_uses_sampled_checks():
    obs = ObservationModel(sensor=SensorConfig(position_noise_std_m=0.05, velocity_noise_std_m_s=0.01, seed=7))
    r = simulate(angle_deg=90.0, range_m=40.0, policy=FixedManeuver(SC, 3.0), observation=obs,
                 t_end_s=SHORT)
    for key in ("a", "b"):
        t = r.decisions[key].time_s
        assert t == pytest.approx(round(t / 0.01) * 0.01, abs=1e-9)
        assert 1.0 - 1e-9 <= t <= 1.2


def test_latency_delays_the_decision():
    obs = ObservationModel(sensor=SensorConfig(latency_s=0.1))
    r = simulate(angle_deg=90.0, range_m=40.0, policy=FixedManeuver(SC, 3.0), observation=obs,
                 t_end_s=SHORT)
    for key in ("a", "b"):  # sampled at 100 Hz, nothing observed before t = latency
        t = r.decisions[key].time_s
        assert t >= 0.1 and t == pytest.approx(round(t / 0.01) * 0.01, abs=1e-9)
    perfect = simulate(angle_deg=90.0, range_m=40.0, policy=FixedManeuver(SC, 3.0), t_end_s=SHORT)
    assert r.decisions["a"].inputs != perfect.decisions["a"].inputs


def test_tiny_tau_gives_an_inactive_decision():
    r = simulate(angle_deg=90.0, range_m=2.0, policy=FixedManeuver(DC, 30.0))
    assert r.decisions["a"] is not None and not r.decisions["a"].active


def test_bad_arguments():
    plan = straight_plan(np.zeros(2), np.array([16.67, 0.0]))
    with pytest.raises(ValueError, match="detection_range_m"):
        DecisionSystem(nominal_plan=plan, detection_range_m=0.0, policy=FixedManeuver(SC, 1.0),
                       config=EncounterConfig())
    with pytest.raises(ValueError, match="policy"):
        DecisionSystem(nominal_plan=plan, detection_range_m=10.0, policy=3,
                       config=EncounterConfig())
    with pytest.raises(ValueError, match="latency_s"):
        SensorConfig(latency_s=-1.0)


def test_witness_is_retired_after_the_decision(monkeypatch):
    # The witness costs a Python call per step and system until the decision, none after.
    events = []
    margin, update = DecisionSystem._margin, DecisionSystem._update
    monkeypatch.setattr(DecisionSystem, "_margin",
                        lambda self, context: events.append("margin") or margin(self, context))
    monkeypatch.setattr(DecisionSystem, "_update", lambda self, context, state: (
        events.append("update") or update(self, context, state)))
    r = simulate(angle_deg=90.0, range_m=40.0, policy=FixedManeuver(SC, 3.0), t_end_s=SHORT)
    _coherent(r.decisions)
    # initialization updates (t = 0), witness calls, the two decision updates, then nothing
    last_update = len(events) - 1 - events[::-1].index("update")
    assert "margin" in events[:last_update]
    assert events[last_update - 1:] == ["update", "update"]
