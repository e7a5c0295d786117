"""The per-preset models (issue 25, item 3; docs/vehicles.md, "A model per vehicle (measured)").

Each committed ``training/models/<preset>/agent_best.json`` loads, records its own vehicle, and
advertises a head-on R_req that is at least the model's own r* there and at least an
independent closed-form lower bound: the range at which a vertical split of d_col is reached at
all, with the sensor's latency, the rotors' lag and every bit of thrust the vehicle has.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from drake_ca.core.config import EncounterConfig, VerticalEncounterConfig
from drake_ca.core.detection import SearchConfig, detection_ranges
from drake_ca.core.network import NetworkBatch, load_network
from drake_ca.core.network_io import encounter_config_from_document
from drake_ca.core.required_range import (
    RequiredRange,
    SensorModel,
    nominal_closing_speed_m_s,
    undefined_angles_check,
    vehicle_sensor,
)
from drake_ca.core.vehicle_choice import vehicle_choice
from drake_ca.core.vehicles import PRESETS
from drake_ca.flyability.spec import load_flyability

ROOT = Path(__file__).resolve().parents[2]
MODELS = ROOT / "training" / "models"
VEHICLE_MODELS = ("crazyflie", "x500", "px4_sih_quadx", "crazyflie_brushless", "racing")
"""The presets with a committed model (the paper's is ``training/models/agent_best.json``)."""
G = 9.81


def lagged_climb_m(t_s: float, accel_m_s2: float, tau_s: float) -> float:
    """Height gained t_s after a step command of ``accel_m_s2`` through a first-order lag tau_s.

    The acceleration is a (1 - exp(-t / tau)); integrated twice from rest,
    a (t^2 / 2 - tau t + tau^2 (1 - exp(-t / tau))); tau = 0 is a t^2 / 2.

    Args:
        t_s: time since the command (s, >= 0).
        accel_m_s2: the commanded acceleration (m/s^2).
        tau_s: the lag's time constant (s, >= 0).

    Returns:
        The height gained (m).
    """
    if tau_s == 0.0:
        return 0.5 * accel_m_s2 * t_s**2
    return accel_m_s2 * (0.5 * t_s**2 - tau_s * t_s + tau_s**2 * (1.0 - math.exp(-t_s / tau_s)))


def head_on_lower_bound_m(name: str, latency_s: float) -> float:
    """The smallest head-on detection range from which any vertical maneuver of the preset splits a
    pair by d_col at the closest approach.

    Both UAVs fly the preset's cruise speed V head-on (closing 2 V) with zero miss; neither can act
    before the report is ``latency_s`` old; then the upper one climbs at its whole thrust
    ((T/W - 1) g) and the lower one falls freely (1 g), both through the rotors' lag. So the
    relative acceleration is at most (T/W) g after the latency, and the split reaches d_col no
    sooner than the t with ``lagged_climb_m(t, T/W g, tau) = d_col``; the range is 2 V (latency + t).
    Any model of the vertical family needs at least this (it also pays a reaction time, a planning
    margin and a smaller push).

    Args:
        name: the preset.
        latency_s: the sensor latency (s).

    Returns:
        The lower bound (m).
    """
    p = PRESETS[name]
    accel = p.thrust_to_weight * G
    lo, hi = 0.0, 10.0
    for _ in range(100):  # bisection on a monotone function
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if lagged_climb_m(mid, accel, p.motor_time_constant_s) < p.collision_distance_m else (lo, mid)
    return 2.0 * p.cruise_speed_m_s * (latency_s + hi)


def test_lower_bound_is_the_free_split_without_lag():
    # tau = 0, zero latency: d_col = (T/W) g t^2 / 2 exactly
    p = PRESETS["paper"]
    t = math.sqrt(2.0 * p.collision_distance_m / (p.thrust_to_weight * G))
    assert head_on_lower_bound_m("paper", 0.0) == pytest.approx(2.0 * p.cruise_speed_m_s * t, rel=1e-9)
    assert lagged_climb_m(0.3, 10.0, 0.05) < lagged_climb_m(0.3, 10.0, 0.0)


def test_vehicle_sensor_scales_only_the_paper_range_of_another_vehicle():
    assert vehicle_sensor(SensorModel(), EncounterConfig()) == SensorModel()
    crazyflie = vehicle_choice("crazyflie").encounter_config(VerticalEncounterConfig(max_push_g=0.9))
    scaled = vehicle_sensor(SensorModel(), crazyflie)
    assert scaled.speed_max_m_s == crazyflie.speed_m_s == 0.5
    assert scaled.speed_min_m_s == pytest.approx(0.5 * 10.0 / 16.67)
    assert scaled.position_noise_std_m == SensorModel().position_noise_std_m  # only the speeds
    custom = SensorModel(speed_min_m_s=0.2, speed_max_m_s=0.4)
    assert vehicle_sensor(custom, crazyflie) == custom


def test_undefined_angles_are_all_named():
    undefined_angles_check([1.0, 2.0], [0.3, 0.4], SensorModel())
    with pytest.raises(ValueError, match=r"undefined at 5, 15 deg .* every one of the 200 draws"):
        undefined_angles_check([5.0, 10.0, 15.0], [-np.inf, 0.3, -np.inf], SensorModel())


def _model(name: str):
    path = MODELS / name / "agent_best.json"
    genome, doc = load_network(path)
    return genome, doc, encounter_config_from_document(doc)


@pytest.mark.parametrize("name", VEHICLE_MODELS)
def test_vehicle_model_records_its_vehicle(name):
    _, doc, config = _model(name)
    assert "vehicle" in doc
    assert config.vehicle == PRESETS[name].vehicle_config()
    assert config.maneuver_family == "vc"
    assert 0.0 < config.max_push_g <= PRESETS[name].thrust_to_weight - 1.0
    table = RequiredRange.from_dict(doc["required_range"])
    assert table.angles_deg[-1] == 180.0
    # R_req's draws fly the vehicle's own speeds: [0.6 V, V]
    assert table.sensor.speed_max_m_s == pytest.approx(config.speed_m_s)
    assert table.sensor.speed_min_m_s == pytest.approx(0.6 * config.speed_m_s, rel=1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("name", VEHICLE_MODELS)
def test_vehicle_model_r_req_covers_r_star_and_the_bound(name):
    genome, doc, config = _model(name)
    table = RequiredRange.from_dict(doc["required_range"])
    fly = load_flyability("default", encounter=config)
    r_star = float(detection_ranges(NetworkBatch([genome]), np.array([180.0]), config=config,
                                    search=SearchConfig(), flyability=fly).r_star_m[0, 0])
    r_req = float(table.r_req_m(180.0, nominal_closing_speed_m_s([180.0], config))[0])
    bound = head_on_lower_bound_m(name, table.sensor.latency_s)
    assert r_star >= bound
    assert r_req >= r_star
    assert r_req >= bound


@pytest.mark.parametrize("name", VEHICLE_MODELS)
def test_vehicle_model_keeps_the_thrust_reserve(name):
    """A committed model climbs at 95 % of its rotors' thrust less its weight (5 g at most): the
    rest is the tracking loops' (core/vehicle_choice, TRACKING_RESERVE_FRACTION)."""
    push = PRESETS[name].thrust_to_weight * 0.95 - 1.0
    assert _model(name)[2].max_push_g == pytest.approx(min(5.0, push), abs=1e-6)


TRACKING_ANGLES_DEG = (21.0, 78.0, 180.0)
"""Where the models that climbed at their whole thrust tracked worst over the 180 test angles (the
Crazyflie 0.086 m at 78 deg, the Crazyflie Brushless 0.059 m at 21 deg), and head-on."""


@pytest.mark.slow
@pytest.mark.parametrize("name", VEHICLE_MODELS)
def test_vehicle_model_tracks_within_half_its_diameter_at_r_star(name):
    """Issue 25's "tracking within the preset's own bound", with the paper's bound (half the
    diameter, tests/evaluation/test_headline.py) from each preset's cited diameter: flown in Drake
    at its r* with its rotor lag, no UAV leaves its plan by more (and none collides)."""
    import drake_ca as dc

    genome, _, config = _model(name)
    fly = load_flyability("default", encounter=config)
    res = detection_ranges(NetworkBatch([genome]), np.array(TRACKING_ANGLES_DEG), config=config,
                           search=SearchConfig(), flyability=fly)
    for k, angle in enumerate(TRACKING_ANGLES_DEG):
        enc = dc.simulate(angle_deg=angle, range_m=float(res.r_star_m[0, k]), policy=NetworkBatch([genome]),
                          encounter_config=config)
        assert not enc.collided, (name, angle)
        assert max(enc.max_tracking_error_m.values()) <= PRESETS[name].diameter_m / 2, (name, angle)


@pytest.mark.parametrize("name", VEHICLE_MODELS)
def test_the_readme_row_is_the_files_r_req(name):
    """README, "Other vehicles": the R_req cell at 90 / 180 deg is what the committed file advertises
    at the vehicle's nominal closing speed (3 decimals), and R_req / limit is that over the limit cell."""
    _, doc, config = _model(name)
    table = RequiredRange.from_dict(doc["required_range"])
    angles = [90.0, 180.0]
    r_req = table.r_req_m(angles, nominal_closing_speed_m_s(angles, config))
    row = next(line for line in (ROOT / "README.md").read_text().splitlines() if line.startswith(f"| `{name}` "))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[2] == " / ".join(f"{r:.3f}" for r in r_req)
    limit = [float(x) for x in cells[3].split(" / ")]
    assert cells[4] == " / ".join(f"{r / lim:.2f}" for r, lim in zip(r_req, limit, strict=True))


@pytest.mark.parametrize("name", VEHICLE_MODELS)
def test_no_angle_of_a_committed_table_is_a_role_flip(name):
    """Away from parallel a time to go changes smoothly with the angle: between neighbouring angles
    of the table (5 deg apart from 10 deg) the closed-form twin's time to go changes by less than
    15 % (docs/protocol.md's tables), so no entry may exceed 1.5 x the larger of its neighbours. A
    draw whose roles flip at the range found once set single entries 7 to 180 x their neighbours
    (the X500 at 35 deg: 21.0 s between 0.91 and 0.77 s; core/required_range, "Excluded draws")."""
    doc = load_network(MODELS / name / "agent_best.json")[1]
    table = RequiredRange.from_dict(doc["required_range"])
    t, angles = table.time_to_go_s, table.angles_deg
    for i in range(1, angles.size - 1):
        if angles[i] >= 10.0:
            assert t[i] <= 1.5 * max(t[i - 1], t[i + 1]), (name, angles[i], t[i - 1:i + 2])


@pytest.mark.slow
def test_a_role_flip_at_the_range_found_is_excluded():
    """The Crazyflie at 85 deg: one of its 200 draws takes the same role as its peer at every range
    below 59.4 m and the complementary one from there (the noisy views happen to agree); it is
    excluded, so the time to go is the others' (0.86 s between 0.88 s at 80 and 0.82 s at 90 deg),
    not that draw's 59.4 m / 0.574 m/s = 103.5 s."""
    from drake_ca.core.required_range import required_ranges

    doc = load_network(MODELS / "crazyflie" / "agent_best.json")[1]
    config = encounter_config_from_document(doc)
    table = RequiredRange.from_dict(doc["required_range"])
    policy = NetworkBatch([load_network(MODELS / "crazyflie" / "agent_best.json")[0]])
    rr = required_ranges(policy, [85.0], config=config, sensor=table.sensor)
    assert 0.82 < rr.time_to_go_s[0] < 0.88
    assert rr.excluded[0] == 2  # the draw incoherent at its range, and the flipped one
