"""Presets wired into VehicleConfig (issue 25, items 1, 2 and 5): the mapping, the new fields,
what provenance records, ``--vehicle`` names and files, and the vertical predicate's lag rule."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from drake_ca.core.config import (
    EncounterConfig,
    VehicleConfig,
    VerticalEncounterConfig,
    config_document,
)
from drake_ca.core.policy import VC
from drake_ca.core.vehicle_choice import vehicle_choice
from drake_ca.core.vehicles import PRESETS
from drake_ca.core.vertical.flyability import VerticalFlyability

ROOT = Path(__file__).resolve().parents[2]


def test_paper_preset_is_the_default_vehicle_exactly():
    assert PRESETS["paper"].vehicle_config() == VehicleConfig()
    choice = vehicle_choice(None)
    assert choice.is_default and choice.encounter_config() == EncounterConfig()
    assert choice.encounter_fields()["max_speed_change_m_s"] == 5.0  # not 21.67 - 16.67


@pytest.mark.parametrize("name", [n for n in PRESETS if n != "paper"])
def test_every_preset_maps_to_its_vehicle(name):
    p = PRESETS[name]
    vehicle = p.vehicle_config()
    np.testing.assert_array_equal(vehicle.inertia_kg_m2, np.diag(p.inertia_kg_m2))
    assert vehicle.motor_time_constant_s == p.motor_time_constant_s
    assert vehicle.cruise_speed_m_s == p.cruise_speed_m_s
    assert vehicle.collision_distance_m == p.collision_distance_m
    assert vehicle.max_rotor_thrust_n == pytest.approx(p.max_rotor_thrust_n, rel=1e-15)
    fields = vehicle_choice(name).encounter_fields()
    assert fields["max_speed_change_m_s"] == min(5.0, p.max_speed_m_s - p.cruise_speed_m_s)
    EncounterConfig(**fields)  # a valid encounter


def test_crazyflie_encounter_speeds_stay_inside_its_range():
    config = vehicle_choice("crazyflie").encounter_config()
    assert config.speed_m_s == 0.5
    assert config.speed_m_s + config.max_speed_change_m_s == PRESETS["crazyflie"].max_speed_m_s


def test_new_fields_are_checked_in_one_line():
    with pytest.raises(ValueError, match=r"^motor_time_constant_s=-0\.1 is outside the allowed range \[0, 1\]$"):
        VehicleConfig(motor_time_constant_s=-0.1)
    with pytest.raises(ValueError, match=r"each principal moment must be at most the sum of the other two"):
        VehicleConfig(principal_inertia_kg_m2=(1.0, 1.0, 3.0))
    with pytest.raises(ValueError, match=r"three \(Ixx, Iyy, Izz\) are required"):
        VehicleConfig(principal_inertia_kg_m2=(1.0, 1.0))
    with pytest.raises(ValueError, match=r"hub_mass_kg=0\.6 is outside the allowed range"):
        VehicleConfig(mass_kg=0.027)  # the split needs a hub below the mass ...
    light = VehicleConfig(mass_kg=0.027, principal_inertia_kg_m2=[1e-5, 1e-5, 2e-5])  # ... published moments do not
    assert light.principal_inertia_kg_m2 == (1e-5, 1e-5, 2e-5)
    with pytest.raises(ValueError, match=r"^thrust_to_weight=1 is outside the allowed range \(1, inf\): .*cannot hover$"):
        VehicleConfig(thrust_to_weight=1.0)


def test_provenance_of_the_paper_vehicle_is_the_committed_runs():
    run = json.loads((ROOT / "training/models/agent_run.json").read_text())
    recorded = run["provenance"]["objective"]["encounter"]
    model = VerticalEncounterConfig(**{k: v for k, v in recorded.items() if k != "vehicle"})
    assert config_document(model) == recorded
    assert repr(VehicleConfig()) == ("VehicleConfig(mass_kg=1.0, diameter_m=0.71, cruise_speed_m_s=16.67, "
                                     "thrust_to_weight=8.0, gravity_m_s2=9.81, hub_mass_kg=0.6, hub_radius_m=0.1, "
                                     "yaw_moment_coefficient_m=0.0245)")
    lagged = EncounterConfig(vehicle=vehicle_choice("crazyflie").vehicle)
    doc = config_document(lagged)["vehicle"]
    assert doc["motor_time_constant_s"] == 0.072 and doc["principal_inertia_kg_m2"] == [1.029e-5, 1.105e-5, 2.005e-5]
    json.dumps(doc)
    assert "motor_time_constant_s=0.072" in repr(lagged.vehicle)


def _toml(tmp_path, text):
    path = tmp_path / "vehicle.toml"
    path.write_text(text)
    return str(path)


def test_a_vehicle_file_overrides_its_preset(tmp_path):
    choice = vehicle_choice(_toml(tmp_path, '[vehicle]\npreset = "crazyflie"\nmotor_time_constant_s = 0.0\n'
                                            "cruise_speed_m_s = 0.8\n"))
    assert choice.vehicle == dataclasses.replace(PRESETS["crazyflie"].vehicle_config(), motor_time_constant_s=0.0,
                                                 cruise_speed_m_s=0.8)
    assert choice.encounter_fields()["max_speed_change_m_s"] == pytest.approx(0.2)
    fast = vehicle_choice(_toml(tmp_path, "[vehicle]\ncruise_speed_m_s = 30.0\n"))
    assert fast.max_speed_m_s == 35.0  # above the paper's 21.67: cruise + 5 m/s


@pytest.mark.parametrize(("spec", "needle"), [
    ("nope", "vehicle='nope' is not allowed; use one of paper, crazyflie, crazyflie_brushless, x500, px4_sih_quadx, racing"),
    ("[vehicle]\nthrust_to_weight = 0.9\n", "thrust_to_weight=0.9 is outside the allowed range (1, inf): a vehicle "
                                          "whose total thrust is at most its weight cannot hover"),
    ("[vehicle]\nmass_kg = -1\n", "mass_kg=-1 is outside the allowed range (0, inf)"),
    ("[vehicle]\nmotor_time_constant_s = 2\n", "motor_time_constant_s=2 is outside the allowed range [0, 1]"),
    ("[vehicle]\nwings = 2\n", "'wings' is not a vehicle setting; use one of preset, max_speed_m_s, mass_kg"),
    ("[vehicle]\nmass_kg = \"x\"\n", "mass_kg='x' must be a number"),
    ("[vehicle]\npreset = \"nope\"\n", "vehicle='nope' is not allowed; use one of paper"),
    ("[vehicle]\nmax_speed_m_s = 10.0\n", "max_speed_m_s=10 is outside the allowed range (16.67, inf)"),
    ("[other]\n", "[vehicle] is missing or not a table"),
    ("[vehicle\n", "is not valid TOML"),
])
def test_bad_vehicles_are_one_line(tmp_path, spec, needle):
    if spec.startswith("["):
        spec = _toml(tmp_path, spec)
    with pytest.raises(ValueError) as info:
        vehicle_choice(spec)
    assert needle in str(info.value) and "\n" not in str(info.value)


def test_vertical_predicate_refuses_a_lag_it_cannot_lead():
    args = (np.full(2, VC), np.full(2, 16.67), np.array([0.5, 2.0]), np.full(2, 1.0), np.array([1.0, -1.0]))
    for tau, expected in ((0.0, True), (0.1, True), (0.10001, False)):  # reaction time 0.1 s
        config = VerticalEncounterConfig(vehicle=VehicleConfig(motor_time_constant_s=tau), vertical_profile="step")
        veto = VerticalFlyability(config)
        assert veto.lag_led is expected
        assert veto(*args).tolist() == [expected, expected]
    too_hard = VerticalFlyability(VerticalEncounterConfig(vertical_profile="step"))(
        np.array([VC]), np.array([16.67]), np.array([7.5]), np.array([1.0]), np.array([1.0]))
    assert too_hard.tolist() == [False]  # the thrust limit itself still holds
