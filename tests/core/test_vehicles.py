"""The vehicle presets (drake_ca/core/vehicles.py, docs/vehicles.md): every preset validates,
its thrust-to-weight ratio and diameter follow from the constants its sources publish, the paper
preset is exactly ``VehicleConfig()``, and bad values are one-line errors.

The published constants below are typed here from the sources (not read from the module), so
that each check is an independent derivation:

* paper: the UAV table, 1 kg, 0.71 m, thrust 8 x weight (each rotor 0 ... 2 m g);
* crazyflie: rl-tools l2f crazyflie.h, 0.1302 N per rotor at full throttle, 0.027 kg, rotors at
  (+-0.028, +-0.028) m; rotorpy crazyflie_params.py, k_eta = 2.3e-8 N/(rad/s)^2 at 2500 rad/s,
  0.030 kg;
* crazyflie_brushless: rotorpy crazyfliebrushless_params.py, k_eta = 4.052e-8 at 3100 rad/s,
  0.044 kg, d = 0.043 m;
* x500: rl-tools x500_real.h, thrust 1.425 + 0 u + 15.85 u^2 N at u = 1, 2.0 kg, rotors at
  (+-0.176776695296636, +-0.176776695296636) m;
* px4_sih_quadx: PX4 sih_params.c, SIH_T_MAX = 5 N, SIH_MASS = 1 kg, SIH_L_ROLL = SIH_L_PITCH
  = 0.2 m, SIH_Q_MAX = 0.1 N m;
* racing: marl-racing kolibri.yaml, thrust_max = 3.5 N per motor (below the rotor constants'
  2.05e-7 x 4400^2 = 3.97 N), 0.220 kg, tbm (+-0.041, +-0.041) m.
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from drake_ca.core.config import VehicleConfig
from drake_ca.core.vehicles import DEFAULT_VEHICLE, PRESETS, VALUE_FIELDS, VehiclePreset, preset

G = 9.81  # m/s^2, the project's (Drake's QuadrotorPlant) gravity
TW_TOLERANCE = 1e-9
"""Relative: the module and the test do the same arithmetic on the same published constants."""
CROSS_SOURCE_TOLERANCE = 0.01
"""Relative: rotorpy's Crazyflie constants give a ratio within 1 % of rl-tools' (1.954 vs 1.966)."""

PUBLISHED_THRUST_TO_WEIGHT = {  # name -> (per-rotor thrust limit N, mass kg)
    "paper": (2.0 * 1.0 * G, 1.0),
    "crazyflie": (0.1302, 0.027),
    "crazyflie_brushless": (4.052e-8 * 3100**2, 0.044),
    "x500": (1.425 + 0.0 * 1.0 + 15.85 * 1.0**2, 2.0),
    "px4_sih_quadx": (5.0, 1.0),
    "racing": (min(3.5, 2.05e-7 * 4400**2), 0.220),
}
PUBLISHED_ROTOR_POSITION_M = {  # name -> one rotor's (x, y), for the diameter 2 |(x, y)|
    "crazyflie": (0.028, 0.028),
    "crazyflie_brushless": (0.043 * math.sqrt(0.5), 0.043 * math.sqrt(0.5)),
    "x500": (0.176776695296636, 0.176776695296636),
    "px4_sih_quadx": (0.2, 0.2),
    "racing": (0.041, 0.041),
}


def test_registry_names_every_preset_with_the_default_first():
    assert list(PRESETS) == ["paper", "crazyflie", "crazyflie_brushless", "x500", "px4_sih_quadx", "racing"]
    assert DEFAULT_VEHICLE == next(iter(PRESETS)) == "paper"
    for name, p in PRESETS.items():
        assert p.name == name and preset(name) is p


@pytest.mark.parametrize("name", list(PRESETS))
def test_every_preset_validates_again(name):
    p = PRESETS[name]
    again = dataclasses.replace(p)  # runs __post_init__ on the same values
    assert again == p and hash(again) == hash(p)
    assert 1.0 < p.thrust_to_weight and 0.0 < p.max_tilt_deg < 90.0
    assert 0.0 < p.cruise_speed_m_s <= p.max_speed_m_s


@pytest.mark.parametrize("name", list(PRESETS))
def test_every_value_is_published_or_chosen_once(name):
    p = PRESETS[name]
    assert set(p.published) | set(p.chosen) == set(VALUE_FIELDS)
    assert not set(p.published) & set(p.chosen)
    for note in [*p.published.values(), *p.chosen.values()]:
        assert note.strip() and "\n" not in note
    if name != "paper":  # every other published value names its repository (owner/name ...)
        assert all("/" in where for where in p.published.values()), p.published


@pytest.mark.parametrize("name", list(PRESETS))
def test_thrust_to_weight_follows_from_the_published_rotor_limit(name):
    rotor_max_n, mass_kg = PUBLISHED_THRUST_TO_WEIGHT[name]
    expected = 4.0 * rotor_max_n / (mass_kg * G)
    p = PRESETS[name]
    assert p.mass_kg == mass_kg
    assert p.thrust_to_weight == pytest.approx(expected, rel=TW_TOLERANCE)
    assert p.max_rotor_thrust_n == pytest.approx(rotor_max_n, rel=TW_TOLERANCE)


def test_crazyflie_thrust_to_weight_agrees_across_sources():
    rotorpy = 4.0 * 2.3e-8 * 2500**2 / (0.030 * G)
    assert rotorpy == pytest.approx(1.954, abs=1e-3)
    assert PRESETS["crazyflie"].thrust_to_weight == pytest.approx(rotorpy, rel=CROSS_SOURCE_TOLERANCE)


@pytest.mark.parametrize("name", list(PUBLISHED_ROTOR_POSITION_M))
def test_diameter_follows_from_the_published_rotor_positions(name):
    x, y = PUBLISHED_ROTOR_POSITION_M[name]
    p = PRESETS[name]
    assert p.diameter_m == pytest.approx(2.0 * math.sqrt(x * x + y * y), rel=1e-12)
    assert p.arm_length_m == pytest.approx(p.diameter_m / 2.0, rel=1e-15)


@pytest.mark.parametrize("name", list(PRESETS))
def test_collision_distance_is_twice_the_diameter(name):
    p = PRESETS[name]
    assert p.collision_distance_m == 2.0 * p.diameter_m
    assert p.as_dict()["collision_distance_m"] == p.collision_distance_m


def test_px4_sih_yaw_coefficient_is_torque_over_thrust():
    assert PRESETS["px4_sih_quadx"].yaw_moment_coefficient_m == pytest.approx(0.1 / 5.0, rel=1e-15)


def test_paper_preset_maps_to_exactly_the_default_vehicle_config():
    p = preset("paper")
    default = VehicleConfig()
    mapped = p.vehicle_config_fields()
    assert set(mapped) == {"mass_kg", "diameter_m", "cruise_speed_m_s", "thrust_to_weight",
                           "yaw_moment_coefficient_m"}
    for key, value in mapped.items():
        assert value == getattr(default, key), key  # exactly, not approximately
    assert VehicleConfig(**mapped) == default
    assert p.collision_distance_m == default.collision_distance_m
    assert p.arm_length_m == default.arm_length_m
    assert p.max_rotor_thrust_n == default.max_rotor_thrust_n
    assert list(p.inertia_kg_m2) == pytest.approx(list(default.inertia_kg_m2.diagonal()), abs=1e-15)
    assert p.motor_time_constant_s == 0.0


@pytest.mark.parametrize("name", list(PRESETS))
def test_every_preset_builds_a_vehicle_config(name):
    """The five fields build a VehicleConfig; below its 0.6 kg hub (its own inertia split, which
    a preset's published inertia replaces once wired) VehicleConfig needs a lighter hub too."""
    p = PRESETS[name]
    fields = p.vehicle_config_fields()
    if p.mass_kg <= VehicleConfig().hub_mass_kg:
        with pytest.raises(ValueError, match=r"hub_mass_kg=0\.6 is outside the allowed range"):
            VehicleConfig(**fields)
        fields["hub_mass_kg"] = 0.6 * p.mass_kg
    vehicle = VehicleConfig(**fields)
    assert vehicle.collision_distance_m == p.collision_distance_m
    assert vehicle.max_rotor_thrust_n == pytest.approx(p.max_rotor_thrust_n, rel=1e-15)


def test_presets_are_frozen():
    p = preset("x500")
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.mass_kg = 3.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        p.chosen["mass_kg"] = "edited"  # type: ignore[index]


# ---- bad input: one line naming the setting and its allowed range ------------------------

def one_line(exc: pytest.ExceptionInfo) -> str:
    text = str(exc.value)
    assert "\n" not in text and text
    return text


def test_unknown_preset_lists_the_known_names():
    with pytest.raises(ValueError) as exc:
        preset("nope")
    text = one_line(exc)
    assert "vehicle='nope'" in text
    for name in PRESETS:
        assert name in text


@pytest.mark.parametrize(
    ("change", "needles"),
    [
        ({"mass_kg": -1.0}, ["mass_kg=-1", "(0, inf)"]),
        ({"mass_kg": math.nan}, ["mass_kg=nan", "not finite"]),
        ({"diameter_m": 0.0}, ["diameter_m=0", "(0, inf)"]),
        ({"motor_time_constant_s": -0.01}, ["motor_time_constant_s=-0.01", "[0, 1]"]),
        ({"motor_time_constant_s": 2.0}, ["motor_time_constant_s=2", "[0, 1]"]),
        ({"max_tilt_deg": 90.0}, ["max_tilt_deg=90", "(0, 90)"]),
        ({"cruise_speed_m_s": 13.0}, ["cruise_speed_m_s=13", "(0, 12]"]),
        ({"max_speed_m_s": math.inf}, ["max_speed_m_s=inf", "not finite"]),
        ({"yaw_moment_coefficient_m": 0.0}, ["yaw_moment_coefficient_m=0", "(0, inf)"]),
        ({"inertia_kg_m2": (0.01, 0.01, -0.02)}, ["inertia_kg_m2=-0.02", "(0, inf)"]),
        ({"inertia_kg_m2": (0.01, 0.01, 0.03)}, ["inertia_kg_m2", "rigid body"]),
        ({"inertia_kg_m2": (0.01, 0.01)}, ["inertia_kg_m2", "three"]),
        ({"name": "X 500"}, ["name='X 500'"]),
        ({"source": ""}, ["source"]),
    ],
)
def test_a_field_out_of_range_is_one_line(change, needles):
    with pytest.raises(ValueError) as exc:
        dataclasses.replace(preset("x500"), **change)
    text = one_line(exc)
    for needle in needles:
        assert needle in text, text
    if "name" not in change:
        assert text.startswith("vehicle x500: ")


@pytest.mark.parametrize("ratio", [1.0, 0.5, 0.0, -2.0])
def test_a_vehicle_that_cannot_hover_is_refused(ratio):
    with pytest.raises(ValueError) as exc:
        dataclasses.replace(preset("crazyflie"), thrust_to_weight=ratio)
    text = one_line(exc)
    assert f"thrust_to_weight={ratio:g}" in text and "(1, inf)" in text and "cannot hover" in text


def test_every_value_must_be_named_once():
    p = preset("px4_sih_quadx")
    with pytest.raises(ValueError) as exc:  # a field neither published nor chosen
        dataclasses.replace(p, chosen={})
    assert "missing ['collision_distance_m']" in one_line(exc)
    with pytest.raises(ValueError) as exc:  # a field both published and chosen
        dataclasses.replace(p, chosen={**p.chosen, "mass_kg": "a second opinion"})
    assert "twice ['mass_kg']" in one_line(exc)
    with pytest.raises(ValueError) as exc:
        dataclasses.replace(p, chosen={**p.chosen, "colour": "red"})
    assert "unknown ['colour']" in one_line(exc)
    with pytest.raises(ValueError) as exc:
        dataclasses.replace(p, chosen={"collision_distance_m": "two\nlines"})
    assert "one-line note" in one_line(exc)


def test_the_preset_type_is_keyword_only():
    with pytest.raises(TypeError):
        VehiclePreset("paper")  # type: ignore[misc]
