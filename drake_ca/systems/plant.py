"""Drake's QuadrotorPlant configured for the paper's vehicle, with per-rotor thrust limits.

The plant is ``pydrake.examples.QuadrotorPlant(m, L, I, kF, kM)`` with

* ``m = vehicle.mass_kg`` (1 kg), ``L = vehicle.arm_length_m`` (0.355 m),
* ``I = vehicle.inertia_kg_m2`` (derived from a stated hub + motors mass split, see
  :mod:`drake_ca.core.config`),
* ``kF = 1``, so each input is the rotor thrust in newtons,
* ``kM = vehicle.yaw_moment_coefficient_m`` (Drake's default 0.0245 m, stated in the config).

A ``Saturation`` system in front of the plant holds every rotor in
``[0, vehicle.max_rotor_thrust_n]`` (2 m g, so the total thrust is at most 8 x weight).

X airframe convention (:mod:`drake_ca.core.airframe`): Drake's plant has its rotors in a "+"
on the body axes (rotor 0 at +x, 1 at +y, 2 at -x, 3 at -y); the project's X airframe *is*
that plant, with its nose on the body diagonal between rotor 0 and rotor 1 (+45 deg about body
z), and each UAV holds the yaw ``heading - 45 deg`` (:func:`yaw_reference_for_heading`, defined
there with the nose offset and the mixer). The plant's gravity is fixed at 9.81 m/s^2 by
Drake; ``vehicle.gravity_m_s2`` must match it (checked).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.examples import QuadrotorPlant
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Saturation

from drake_ca.core.airframe import yaw_reference_for_heading
from drake_ca.core.config import NUM_ROTORS, VehicleConfig

THRUST_COEFFICIENT = 1.0
"""Drake's kF: 1 makes the plant inputs rotor thrusts in newtons."""
STATE_SIZE = 12
"""QuadrotorPlant state: xyz, roll pitch yaw, and their 6 time derivatives."""
_DRAKE_GRAVITY_M_S2 = 9.81
"""Gravity hard-coded in Drake's QuadrotorPlant."""


def hover_thrust_n(vehicle: VehicleConfig) -> float:
    """Per-rotor thrust that holds the vehicle in hover: m g / 4."""
    return vehicle.mass_kg * vehicle.gravity_m_s2 / NUM_ROTORS


def MakeQuadrotorPlant(vehicle: VehicleConfig) -> QuadrotorPlant:
    """Return Drake's QuadrotorPlant with the vehicle's parameters (kF = 1).

    Raises:
        ValueError: ``vehicle.gravity_m_s2`` differs from the plant's fixed 9.81 m/s^2.
    """
    if not math.isclose(vehicle.gravity_m_s2, _DRAKE_GRAVITY_M_S2):
        raise ValueError(
            f"vehicle.gravity_m_s2={vehicle.gravity_m_s2:g} is not allowed; QuadrotorPlant "
            f"uses {_DRAKE_GRAVITY_M_S2:g}"
        )
    return QuadrotorPlant(
        vehicle.mass_kg,
        vehicle.arm_length_m,
        np.asarray(vehicle.inertia_kg_m2, dtype=float),
        THRUST_COEFFICIENT,
        vehicle.yaw_moment_coefficient_m,
    )


def MakeRotorSaturation(vehicle: VehicleConfig) -> Saturation:
    """Return a Saturation holding each of the 4 rotor thrusts in [0, max_rotor_thrust_n]."""
    return Saturation(
        np.zeros(NUM_ROTORS), np.full(NUM_ROTORS, vehicle.max_rotor_thrust_n)
    )


def AddSaturatedPlantToBuilder(
    builder: DiagramBuilder, *, name: str, vehicle: VehicleConfig
) -> tuple[QuadrotorPlant, Saturation]:
    """Add the plant and its rotor saturation, wired saturation -> plant.

    Args:
        builder: Diagram builder to add to.
        name: Prefix for the system names (``{name}_plant``, ``{name}_rotor_limits``).
        vehicle: Vehicle parameters.

    Returns:
        ``(plant, saturation)``; the saturation's input port 0 takes commanded thrusts.
    """
    plant = builder.AddNamedSystem(f"{name}_plant", MakeQuadrotorPlant(vehicle))
    saturation = builder.AddNamedSystem(f"{name}_rotor_limits", MakeRotorSaturation(vehicle))
    builder.Connect(saturation.get_output_port(0), plant.get_input_port(0))
    return plant, saturation


__all__ = [
    "NUM_ROTORS",  # re-exported from drake_ca.core.config
    "STATE_SIZE",
    "THRUST_COEFFICIENT",
    "AddSaturatedPlantToBuilder",
    "MakeQuadrotorPlant",
    "MakeRotorSaturation",
    "hover_thrust_n",
    "yaw_reference_for_heading",  # re-exported from drake_ca.core.airframe
]
