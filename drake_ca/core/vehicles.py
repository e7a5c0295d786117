"""The vehicles people fly: presets with every parameter cited or stated as chosen.

A :class:`VehiclePreset` holds one quadcopter's parameters, with its unit in every field name,
and records for every value either where it is published (repository, file, parameter) or why
the project chose it (``published`` and ``chosen``: each value field in exactly one). The
registry :data:`PRESETS` maps a name to its preset; :func:`preset` looks one up. docs/vehicles.md
tabulates them with their sources and derivations.

Conventions (the project's, as :class:`~drake_ca.core.config.VehicleConfig`):

* ``diameter_m`` is rotor centre to rotor centre across the airframe, so the arm length
  (centre to rotor centre, Drake's L) is half of it. A source that gives rotor positions
  (x, y) gives the diameter 2 sqrt(x^2 + y^2).
* ``collision_distance_m`` is derived, never given: d_col = 2 x diameter, the paper's rule.
* ``thrust_to_weight`` is the total thrust limit over m g with g = 9.81 m/s^2 (Drake's
  ``QuadrotorPlant``); a source's per-rotor limit T_max gives 4 T_max / (m g).
* ``yaw_moment_coefficient_m`` is Drake's kM: rotor drag torque per newton of thrust.

:meth:`VehiclePreset.vehicle_config` maps a preset to the
:class:`~drake_ca.core.config.VehicleConfig` the commands fly (``--vehicle NAME``, docs/cli.md);
the paper's preset maps to ``VehicleConfig()`` exactly.
"""

from __future__ import annotations

import math
import re
import types
from collections.abc import Mapping
from dataclasses import dataclass, field

from drake_ca.core.config import VehicleConfig, checked_principal_inertia
from drake_ca.core.errors import InputError, check_choice, check_range, check_type, interval

GRAVITY_M_S2 = VehicleConfig().gravity_m_s2
"""g of every thrust-to-weight ratio here (9.81 m/s^2, as Drake's ``QuadrotorPlant``)."""
NUM_ROTORS = 4
"""Every preset is a quadcopter."""
DEFAULT_VEHICLE = "paper"
"""The preset of the paper's quadcopter, the project's default vehicle."""
COLLISION_DIAMETERS = 2.0
"""d_col = this x diameter (the paper's rule, kept for every preset)."""

VALUE_FIELDS = ("mass_kg", "thrust_to_weight", "motor_time_constant_s", "diameter_m",
                "collision_distance_m", "inertia_kg_m2", "cruise_speed_m_s", "max_speed_m_s",
                "max_tilt_deg", "yaw_moment_coefficient_m")
"""The fields that hold a value; each is named once in ``published`` or ``chosen``."""
_NAME = re.compile(r"[a-z][a-z0-9_]*")


@dataclass(frozen=True, kw_only=True)
class VehiclePreset:
    """One quadcopter's parameters, each published (where) or chosen (why)."""

    name: str
    """Registry name: lower case letters, digits and underscores."""
    mass_kg: float
    """Total mass."""
    thrust_to_weight: float
    """Total thrust limit over weight (m g, g = 9.81); above 1, or the vehicle cannot hover."""
    motor_time_constant_s: float
    """First-order rotor (thrust) lag; 0 is instant rotors."""
    diameter_m: float
    """Rotor centre to rotor centre across the airframe (arm length = diameter / 2)."""
    inertia_kg_m2: tuple[float, float, float]
    """Principal moments of inertia (Ixx, Iyy, Izz) about the body axes."""
    cruise_speed_m_s: float
    """Speed of straight flight in an encounter; at most ``max_speed_m_s``."""
    max_speed_m_s: float
    """Largest horizontal speed the vehicle is flown at."""
    max_tilt_deg: float
    """Largest tilt (body z from world z) the vehicle is flown at, in (0, 90) deg."""
    yaw_moment_coefficient_m: float
    """Drake's kM: rotor drag torque per newton of thrust."""
    source: str
    """The citation of the preset as a whole (the main sources)."""
    published: Mapping[str, str] = field(hash=False)
    """Field -> where it is published (repository, file, parameter; arithmetic if derived)."""
    chosen: Mapping[str, str] = field(hash=False)
    """Field -> why the project chose it (one line each), for values no source gives."""
    collision_distance_m: float = field(init=False)
    """d_col = 2 x diameter (derived, not given)."""

    def __post_init__(self) -> None:
        check_type("name", self.name, str, "a name (lower case letters, digits, underscores)")
        if not _NAME.fullmatch(self.name):
            raise InputError(f"name={self.name!r} is not a preset name; lower case letters, "
                             "digits and underscores, starting with a letter, are required")
        where = f"vehicle {self.name}: "
        for name in ("mass_kg", "diameter_m", "max_speed_m_s", "yaw_moment_coefficient_m"):
            _check(where, name, getattr(self, name), 0.0, math.inf, low_open=True)
        _check_hover(where, self.thrust_to_weight)
        _check(where, "motor_time_constant_s", self.motor_time_constant_s, 0.0, 1.0)
        _check(where, "cruise_speed_m_s", self.cruise_speed_m_s, 0.0, self.max_speed_m_s,
               low_open=True)
        _check(where, "max_tilt_deg", self.max_tilt_deg, 0.0, 90.0, low_open=True, high_open=True)
        object.__setattr__(self, "inertia_kg_m2", _checked_inertia(where, self.inertia_kg_m2))
        object.__setattr__(self, "collision_distance_m", COLLISION_DIAMETERS * self.diameter_m)
        check_type(where + "source", self.source, str, "a citation string")
        if not self.source.strip() or "\n" in self.source:
            raise InputError(f"{where}source={self.source!r} is not a one-line citation")
        published = _checked_notes(where + "published", self.published)
        chosen = _checked_notes(where + "chosen", self.chosen)
        named = [*published, *chosen]
        twice = sorted({f for f in named if named.count(f) > 1})
        unknown = sorted(set(named) - set(VALUE_FIELDS))
        missing = [f for f in VALUE_FIELDS if f not in named]
        if twice or unknown or missing:
            raise InputError(f"{where}every value field must be named once in published or "
                             f"chosen: twice {twice}, unknown {unknown}, missing {missing}")
        object.__setattr__(self, "published", types.MappingProxyType(published))
        object.__setattr__(self, "chosen", types.MappingProxyType(chosen))

    @property
    def arm_length_m(self) -> float:
        """Centre to rotor centre (half the diameter): Drake's L."""
        return 0.5 * self.diameter_m

    @property
    def max_rotor_thrust_n(self) -> float:
        """Per-rotor thrust limit: thrust_to_weight x m g / 4."""
        return self.thrust_to_weight * self.mass_kg * GRAVITY_M_S2 / NUM_ROTORS

    def vehicle_config_fields(self) -> dict[str, float]:
        """The five scalar :class:`~drake_ca.core.config.VehicleConfig` fields this preset
        gives as they are: mass, diameter, cruise speed, thrust-to-weight and kM
        (:meth:`vehicle_config` adds the rotor lag and the inertia)."""
        return {"mass_kg": self.mass_kg, "diameter_m": self.diameter_m,
                "cruise_speed_m_s": self.cruise_speed_m_s,
                "thrust_to_weight": self.thrust_to_weight,
                "yaw_moment_coefficient_m": self.yaw_moment_coefficient_m}

    def vehicle_config(self) -> VehicleConfig:
        """The :class:`~drake_ca.core.config.VehicleConfig` of this preset.

        The five scalar fields of :meth:`vehicle_config_fields`, the rotor lag
        (``motor_time_constant_s``) and the published inertia as ``principal_inertia_kg_m2``;
        an inertia the project chose (the paper's: the hub-and-motors split) stays
        ``VehicleConfig``'s own derivation, so the paper's preset is exactly ``VehicleConfig()``.
        """
        inertia = None if "inertia_kg_m2" in self.chosen else self.inertia_kg_m2
        return VehicleConfig(**self.vehicle_config_fields(),
                             motor_time_constant_s=self.motor_time_constant_s,
                             principal_inertia_kg_m2=inertia)

    def as_dict(self) -> dict:
        """Every field and the arm length, JSON-ready (inertia as a list, notes as dicts)."""
        out = {"name": self.name, **{f: getattr(self, f) for f in VALUE_FIELDS}}
        out["inertia_kg_m2"] = list(self.inertia_kg_m2)
        out |= {"arm_length_m": self.arm_length_m, "source": self.source,
                "published": dict(self.published), "chosen": dict(self.chosen)}
        return out


def _check(where: str, name: str, value, low: float, high: float, **kw) -> None:
    try:
        check_range(name, value, low, high, **kw)
    except ValueError as exc:
        raise InputError(where + str(exc)) from None


def _check_hover(where: str, thrust_to_weight) -> None:
    _check(where, "thrust_to_weight", thrust_to_weight, -math.inf, math.inf)
    if not thrust_to_weight > 1.0:
        raise InputError(f"{where}thrust_to_weight={thrust_to_weight:g} is outside the allowed "
                         f"range {interval(1, math.inf, low_open=True)}: a vehicle whose total "
                         "thrust is at most its weight cannot hover")


def _checked_inertia(where: str, value) -> tuple[float, float, float]:
    return checked_principal_inertia(value, name=where + "inertia_kg_m2")


def _checked_notes(name: str, notes) -> dict[str, str]:
    check_type(name, notes, Mapping, "a mapping of field name to a one-line note")
    for key, text in notes.items():
        if not isinstance(text, str) or not text.strip() or "\n" in text:
            raise InputError(f"{name}[{key!r}] must be a non-empty one-line note")
    return dict(notes)


def _diameter(x_m: float, y_m: float) -> float:
    """Rotor centre to rotor centre across the airframe, from one rotor's (x, y) position."""
    return 2.0 * math.hypot(x_m, y_m)


def _thrust_to_weight(rotor_max_thrust_n: float, mass_kg: float) -> float:
    """4 T_max / (m g): the total thrust limit over weight."""
    return NUM_ROTORS * rotor_max_thrust_n / (mass_kg * GRAVITY_M_S2)


def _level_tilt_deg(thrust_to_weight: float) -> float:
    """arccos(1 / (T/W)): the largest tilt at which full thrust still holds altitude."""
    return math.degrees(math.acos(1.0 / thrust_to_weight))


_D_COL = "the paper's rule d_col = 2 x diameter, kept for every vehicle"
_LEVEL_TILT = "arccos(1 / (T/W)), the largest tilt at which full thrust still holds altitude"
_PX4_MPC = "PX4/PX4-Autopilot src/modules/mc_pos_control/"
_PX4_SIH = "PX4/PX4-Autopilot src/modules/simulation/simulator_sih/sih_params.c "
_RL_CF = "rl-tools/rl-tools include/rl_tools/rl/environments/l2f/parameters/dynamics/crazyflie.h "
_RL_X500 = "rl-tools/rl-tools include/rl_tools/rl/environments/l2f/parameters/dynamics/x500_real.h "
_ROTORPY_CFBL = "spencerfolk/rotorpy rotorpy/vehicles/crazyfliebrushless_params.py "
_CF_FW = "bitcraze/crazyflie-firmware src/platform/interface/platform_defaults_"
_KOLIBRI = "uzh-rpg/marl-racing params/quads/kolibri.yaml "

_PX4_LIMITS = {
    "cruise_speed_m_s": _PX4_MPC + "multicopter_autonomous_params.yaml MPC_XY_CRUISE (default)",
    "max_speed_m_s": _PX4_MPC + "multicopter_position_control_limits_params.yaml MPC_XY_VEL_MAX (default)",
    "max_tilt_deg": _PX4_MPC + "multicopter_position_control_limits_params.yaml MPC_TILTMAX_AIR (default)",
}


def _crazyflie_limits(platform: str) -> dict[str, str]:
    header = f"{_CF_FW}{platform}.h "
    return {"max_speed_m_s": header + "PID_POS_VEL_X_MAX, PID_POS_VEL_Y_MAX (position-mode cap)",
            "max_tilt_deg": header + "PID_VEL_ROLL_MAX, PID_VEL_PITCH_MAX (each axis)"}


_CF_CRUISE = "no source gives one: half the firmware's position-mode speed cap"

PAPER = VehiclePreset(
    name="paper", mass_kg=1.0, thrust_to_weight=8.0, motor_time_constant_s=0.0, diameter_m=0.71,
    inertia_kg_m2=(0.027605, 0.027605, 0.052810), cruise_speed_m_s=16.67, max_speed_m_s=16.67 + 5.0,
    max_tilt_deg=_level_tilt_deg(8.0), yaw_moment_coefficient_m=0.0245,
    source="Behjat, Gabani and Chowdhury, Training Detection-Range-Frugal Cooperative Collision "
           "Avoidance Models for Quadcopters via Neuroevolution: the UAV specifications table",
    published={f: "the paper's UAV specifications table" for f in
               ("mass_kg", "thrust_to_weight", "diameter_m", "collision_distance_m", "cruise_speed_m_s")},
    chosen={"motor_time_constant_s": "the paper gives none: instant rotors, as the project's plant",
            "inertia_kg_m2": "the paper gives none: the project's hub-and-motors split (docs/model.md)",
            "max_speed_m_s": "the paper gives none: cruise + the largest speed change dV = 5 m/s",
            "max_tilt_deg": "the paper gives none: " + _LEVEL_TILT,
            "yaw_moment_coefficient_m": "the paper gives none: Drake's QuadrotorPlant default kM"})

CRAZYFLIE = VehiclePreset(
    name="crazyflie", mass_kg=0.027, thrust_to_weight=_thrust_to_weight(0.1302, 0.027),
    motor_time_constant_s=0.072, diameter_m=_diameter(0.028, 0.028),
    inertia_kg_m2=(1.029e-5, 1.105e-5, 2.005e-5), cruise_speed_m_s=0.5, max_speed_m_s=1.0,
    max_tilt_deg=20.0, yaw_moment_coefficient_m=4.665e-3,
    source="Crazyflie 2.x: rl-tools/rl-tools l2f crazyflie.h (dynamics); "
           "bitcraze/crazyflie-firmware platform_defaults_cf2.h (limits)",
    published={"mass_kg": _RL_CF + "mass vehicle",
               "thrust_to_weight": _RL_CF + "thrust constants: 0.1302 N per rotor at full throttle",
               "motor_time_constant_s": _RL_CF + "T, RPM time constant (rising and falling)",
               "diameter_m": _RL_CF + "rotor positions (+-0.028, +-0.028) m",
               "inertia_kg_m2": _RL_CF + "J (diagonal)",
               "yaw_moment_coefficient_m": _RL_CF + "torque constant (torque per newton of thrust)",
               **_crazyflie_limits("cf2")},
    chosen={"collision_distance_m": _D_COL, "cruise_speed_m_s": _CF_CRUISE})

CRAZYFLIE_BRUSHLESS = VehiclePreset(
    name="crazyflie_brushless", mass_kg=0.044, thrust_to_weight=_thrust_to_weight(4.052e-8 * 3100.0**2, 0.044),
    motor_time_constant_s=0.050, diameter_m=2.0 * 0.043, inertia_kg_m2=(3.3e-5, 3.6e-5, 5.9e-5),
    cruise_speed_m_s=0.5, max_speed_m_s=1.0, max_tilt_deg=20.0,
    yaw_moment_coefficient_m=0.00569278844371417,
    source="Crazyflie 2.1 Brushless: spencerfolk/rotorpy crazyfliebrushless_params.py (dynamics); "
           "bitcraze/crazyflie-firmware platform_defaults_cf21bl.h (limits, kM)",
    published={"mass_kg": _ROTORPY_CFBL + "mass (with propeller guards)",
               "thrust_to_weight": _ROTORPY_CFBL + "k_eta x rotor_speed_max^2 per rotor",
               "motor_time_constant_s": _ROTORPY_CFBL + "tau_m",
               "diameter_m": _ROTORPY_CFBL + "d (arm length 0.043 m)",
               "inertia_kg_m2": _ROTORPY_CFBL + "Ixx, Iyy, Izz",
               "yaw_moment_coefficient_m": _CF_FW + "cf21bl.h THRUST2TORQUE",
               **_crazyflie_limits("cf21bl")},
    chosen={"collision_distance_m": _D_COL, "cruise_speed_m_s": _CF_CRUISE})

X500 = VehiclePreset(
    name="x500", mass_kg=2.0, thrust_to_weight=_thrust_to_weight(1.425 + 15.85, 2.0),
    motor_time_constant_s=0.03, diameter_m=_diameter(0.176776695296636, 0.176776695296636),
    inertia_kg_m2=(0.0619, 0.0694, 0.11104), cruise_speed_m_s=5.0, max_speed_m_s=12.0,
    max_tilt_deg=45.0, yaw_moment_coefficient_m=0.05,
    source="Holybro X500 (500 mm class): rl-tools/rl-tools l2f x500_real.h (dynamics); "
           "PX4/PX4-Autopilot 4001_gz_x500 (kM) and mc_pos_control defaults (limits)",
    published={"mass_kg": _RL_X500 + "mass vehicle",
               "thrust_to_weight": _RL_X500 + "thrust constants 1.425 + 15.85 u^2 N at u = 1",
               "motor_time_constant_s": _RL_X500 + "T, RPM time constant",
               "diameter_m": _RL_X500 + "rotor positions (+-0.1768, +-0.1768) m",
               "inertia_kg_m2": _RL_X500 + "J (diagonal)",
               "yaw_moment_coefficient_m": "PX4/PX4-Autopilot ROMFS/px4fmu_common/init.d-posix/"
                                           "airframes/4001_gz_x500 CA_ROTOR0_KM",
               **_PX4_LIMITS},
    chosen={"collision_distance_m": _D_COL})

PX4_SIH_QUADX = VehiclePreset(
    name="px4_sih_quadx", mass_kg=1.0, thrust_to_weight=_thrust_to_weight(5.0, 1.0),
    motor_time_constant_s=0.05, diameter_m=_diameter(0.2, 0.2), inertia_kg_m2=(0.025, 0.025, 0.030),
    cruise_speed_m_s=5.0, max_speed_m_s=12.0, max_tilt_deg=45.0,
    yaw_moment_coefficient_m=0.1 / 5.0,
    source="PX4 SIH quadrotor X (airframe 10040_sihsim_quadx, which sets no SIH_* parameter): "
           "PX4/PX4-Autopilot sih_params.c defaults and mc_pos_control defaults",
    published={"mass_kg": _PX4_SIH + "SIH_MASS",
               "thrust_to_weight": _PX4_SIH + "SIH_T_MAX per rotor",
               "motor_time_constant_s": _PX4_SIH + "SIH_T_TAU",
               "diameter_m": _PX4_SIH + "SIH_L_ROLL, SIH_L_PITCH (rotors at (+-0.2, +-0.2) m)",
               "inertia_kg_m2": _PX4_SIH + "SIH_IXX, SIH_IYY, SIH_IZZ",
               "yaw_moment_coefficient_m": _PX4_SIH + "SIH_Q_MAX / SIH_T_MAX",
               **_PX4_LIMITS},
    chosen={"collision_distance_m": _D_COL})

_RACING_TW = _thrust_to_weight(3.5, 0.220)
RACING = VehiclePreset(
    name="racing", mass_kg=0.220, thrust_to_weight=_RACING_TW, motor_time_constant_s=0.033,
    diameter_m=_diameter(0.041, 0.041), inertia_kg_m2=(0.000142, 0.000165, 0.000213),
    cruise_speed_m_s=10.0, max_speed_m_s=20.0, max_tilt_deg=_level_tilt_deg(_RACING_TW),
    yaw_moment_coefficient_m=0.00804,
    source="UZH Kolibri racing quadrotor, an Agilicious parameter set: "
           "uzh-rpg/marl-racing params/quads/kolibri.yaml",
    published={"mass_kg": _KOLIBRI + "mass",
               "thrust_to_weight": _KOLIBRI + "thrust_max per motor (3.5 N)",
               "motor_time_constant_s": _KOLIBRI + "motor_tau",
               "diameter_m": _KOLIBRI + "tbm_fr, tbm_bl, tbm_br, tbm_fl (+-0.041, +-0.041) m",
               "inertia_kg_m2": _KOLIBRI + "inertia",
               "yaw_moment_coefficient_m": _KOLIBRI + "kappa"},
    chosen={"collision_distance_m": _D_COL,
            "cruise_speed_m_s": "no source gives one: half the chosen top speed",
            "max_speed_m_s": "no source gives one: about the 70 km/h the uzh-rpg/agilicious "
                             "README reports for Agilicious-class racing flight",
            "max_tilt_deg": "no source gives one: " + _LEVEL_TILT})

PRESETS: Mapping[str, VehiclePreset] = types.MappingProxyType(
    {p.name: p for p in (PAPER, CRAZYFLIE, CRAZYFLIE_BRUSHLESS, X500, PX4_SIH_QUADX, RACING)})
"""Every preset by name, the default (``paper``) first."""


def preset(name: str) -> VehiclePreset:
    """The preset called ``name``; an unknown name is a one-line error listing the known ones."""
    check_choice("vehicle", name, PRESETS)
    return PRESETS[name]
