"""The vehicle a command flies: a preset by name, or a TOML file's ``[vehicle]`` table.

``--vehicle NAME`` (docs/cli.md) names a preset of :mod:`drake_ca.core.vehicles`;
``--vehicle FILE.toml`` reads a ``[vehicle]`` table whose ``preset`` key (default ``paper``) is
the base and whose other keys replace the base's values::

    [vehicle]
    preset = "crazyflie"
    motor_time_constant_s = 0.0   # the Crazyflie with instant rotors
    cruise_speed_m_s = 0.8

The keys are the :class:`~drake_ca.core.config.VehicleConfig` fields a vehicle states
(:data:`FILE_KEYS`) and ``max_speed_m_s`` (the speed the encounter's speed change may reach).
:func:`vehicle_choice` returns a :class:`VehicleChoice`: the ``VehicleConfig`` and the
encounter fields that depend on the vehicle (:meth:`VehicleChoice.encounter_fields`: the SC speed
change is the paper's 5 m/s capped at ``max_speed_m_s - cruise_speed_m_s``, so an encounter's
speeds stay inside the vehicle's range). Every bad input is one line (an
:class:`~drake_ca.core.errors.InputError`): an unknown preset (listing the names), an unknown key
(listing the allowed), a value out of its range, a vehicle that cannot hover. A file that sets
``cruise_speed_m_s`` at or above its base's ``max_speed_m_s`` and no ``max_speed_m_s`` gets
cruise + 5 m/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import tomllib

from drake_ca.core.config import EncounterConfig, VehicleConfig, VerticalEncounterConfig
from drake_ca.core.errors import InputError, check_range
from drake_ca.core.input_bounds import MAX_INPUT_FILE_BYTES
from drake_ca.core.vehicles import DEFAULT_VEHICLE, preset

FILE_KEYS = ("mass_kg", "diameter_m", "cruise_speed_m_s", "thrust_to_weight", "yaw_moment_coefficient_m",
             "motor_time_constant_s", "principal_inertia_kg_m2", "hub_mass_kg", "hub_radius_m")
"""The ``VehicleConfig`` fields a ``[vehicle]`` table may set (besides ``preset`` and
``max_speed_m_s``)."""
TABLE = "vehicle"
TRACKING_RESERVE_FRACTION = 0.05
"""The share of the total rotor thrust a committed per-vehicle model leaves to the tracking loops
(:attr:`VehicleChoice.tracking_push_g`). A plan that climbs at ``thrust_to_weight - 1`` g holds
every rotor at its limit, so nothing is left to correct a lagging rotor's error: the Crazyflie
climber then tracks 0.082 m off its plan, 2x its 0.040 m half-diameter; with 5 % kept the error
is 0.025 m, with 3 % 0.042 m (docs/vehicles.md, "Tracking and the thrust reserve")."""
MAX_VERTICAL_PUSH_G = VerticalEncounterConfig().max_push_g
"""The vertical family's push of the paper's model (5 g): no preset model pushes harder."""


@dataclass(frozen=True)
class VehicleChoice:
    """A resolved ``--vehicle``: its name, the vehicle and its largest horizontal speed."""

    name: str
    """The preset's name, or the file's path."""
    vehicle: VehicleConfig
    max_speed_m_s: float
    """Largest horizontal speed the vehicle is flown at (the preset's, or the file's)."""

    def __post_init__(self) -> None:
        check_range(f"vehicle {self.name}: max_speed_m_s", self.max_speed_m_s,
                    self.vehicle.cruise_speed_m_s, math.inf, low_open=True)

    @property
    def is_default(self) -> bool:
        """The paper's vehicle, exactly (every command's default)."""
        return self.vehicle == VehicleConfig() and self.max_speed_m_s == preset(DEFAULT_VEHICLE).max_speed_m_s

    def encounter_fields(self) -> dict:
        """The :class:`EncounterConfig` fields of this vehicle: ``vehicle`` and the SC speed change
        (the paper's 5 m/s capped at the speed headroom; exactly 5 m/s for the paper)."""
        default = EncounterConfig().max_speed_change_m_s
        return {"vehicle": self.vehicle,
                "max_speed_change_m_s": min(default, self.max_speed_m_s - self.vehicle.cruise_speed_m_s)}

    def encounter_config(self, config: EncounterConfig | None = None) -> EncounterConfig:
        """``config`` (default ``EncounterConfig()``) flown by this vehicle; ``config`` itself for
        the default vehicle."""
        config = EncounterConfig() if config is None else config
        return config if self.is_default else replace(config, **self.encounter_fields())

    @property
    def climb_g(self) -> float:
        """The largest climbing acceleration the vehicle has, in g: ``thrust_to_weight - 1``."""
        return self.vehicle.thrust_to_weight - 1.0

    @property
    def tracking_push_g(self) -> float:
        """The push a committed model of this vehicle climbs at, in g: the thrust left after
        :data:`TRACKING_RESERVE_FRACTION`, less its weight, ``thrust_to_weight (1 - reserve) - 1``,
        at most :data:`MAX_VERTICAL_PUSH_G` and floored to 1e-6 g (0 when the reserve leaves no
        climb)."""
        push = self.vehicle.thrust_to_weight * (1.0 - TRACKING_RESERVE_FRACTION) - 1.0
        return max(0.0, min(MAX_VERTICAL_PUSH_G, math.floor(push * 1e6) / 1e6))

    def flyable_encounter(self, config: EncounterConfig, *, source: str) -> EncounterConfig:
        """:meth:`encounter_config` of ``config``, refused (one-line InputError naming ``source``)
        when its vertical push (``max_push_g``) is more than the vehicle can climb."""
        push = getattr(config, "max_push_g", None)
        if not self.is_default and push is not None and push > self.climb_g:
            bound = math.floor(self.climb_g * 1e6) / 1e6
            raise InputError(f"{source}: max_push_g={push:g} g is more than vehicle {self.name} can climb "
                             f"(thrust_to_weight - 1 = {bound:g} g); set max_push_g in (0, {bound:g}]")
        return self.encounter_config(config)


def vehicle_choice(spec: str | None, *, setting: str = "--vehicle") -> VehicleChoice:
    """The vehicle ``spec`` names: None or a preset name, or a path ending in ``.toml``."""
    if spec is None:
        spec = DEFAULT_VEHICLE
    text = str(spec)
    if not text.endswith(".toml"):
        try:
            p = preset(text)
        except ValueError as exc:
            raise InputError(f"{setting}: {exc}") from None
        return VehicleChoice(name=p.name, vehicle=p.vehicle_config(), max_speed_m_s=p.max_speed_m_s)
    return _from_file(Path(text), setting)


def _from_file(path: Path, setting: str) -> VehicleChoice:
    if not path.is_file():
        raise InputError(f"{setting}={str(path)!r} is not a file; a TOML file with a [vehicle] table is required")
    if path.stat().st_size > MAX_INPUT_FILE_BYTES:
        raise InputError(f"{setting}={str(path)!r} is larger than {MAX_INPUT_FILE_BYTES} bytes")
    try:
        table = tomllib.loads(path.read_text(encoding="utf-8")).get(TABLE)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{setting}={str(path)!r} is not valid TOML ({str(exc).splitlines()[0]})") from None
    where = f"{path}: [{TABLE}]"
    if not isinstance(table, dict):
        raise InputError(f"{where} is missing or not a table")
    allowed = ("preset", "max_speed_m_s", *FILE_KEYS)
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise InputError(f"{where} {unknown[0]!r} is not a vehicle setting; use one of {', '.join(allowed)}")
    base_name = table.get("preset", DEFAULT_VEHICLE)
    if not isinstance(base_name, str):
        raise InputError(f"{where} preset={base_name!r} must be a preset name (a string)")
    try:
        base = preset(base_name)
    except ValueError as exc:
        raise InputError(f"{where} {exc}") from None
    fields = {k: v for k, v in table.items() if k in FILE_KEYS}
    for key, value in fields.items():
        numbers = value if key == "principal_inertia_kg_m2" and isinstance(value, list) else [value]
        if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in numbers):
            raise InputError(f"{where} {key}={value!r} must be a number"
                             + (" list (Ixx, Iyy, Izz)" if key == "principal_inertia_kg_m2" else ""))
    try:
        vehicle = replace(base.vehicle_config(), **fields)
        top = base.max_speed_m_s  # the base's, unless the file's cruise speed is not below it
        if top <= vehicle.cruise_speed_m_s:
            top = vehicle.cruise_speed_m_s + EncounterConfig().max_speed_change_m_s
        top = table.get("max_speed_m_s", top)
        if not isinstance(top, (int, float)) or isinstance(top, bool):
            raise InputError(f"{where} max_speed_m_s={top!r} must be a number")
        return VehicleChoice(name=str(path), vehicle=vehicle, max_speed_m_s=float(top))
    except ValueError as exc:
        raise InputError(f"{where} {exc}") from None


__all__ = ["FILE_KEYS", "VehicleChoice", "vehicle_choice"]
