"""Drake's QuadrotorPlant configured for a vehicle, with per-rotor thrust limits and rotor lag.

The plant is ``pydrake.examples.QuadrotorPlant(m, L, I, kF, kM)`` with

* ``m = vehicle.mass_kg`` (1 kg), ``L = vehicle.arm_length_m`` (0.355 m),
* ``I = vehicle.inertia_kg_m2`` (derived from a stated hub + motors mass split, see
  :mod:`drake_ca.core.config`),
* ``kF = 1``, so each input is the rotor thrust in newtons,
* ``kM = vehicle.yaw_moment_coefficient_m`` (Drake's default 0.0245 m, stated in the config).

A ``Saturation`` system in front of the plant holds every rotor in
``[0, vehicle.max_rotor_thrust_n]`` (2 m g, so the total thrust is at most 8 x weight).

Rotor lag: with ``vehicle.motor_time_constant_s`` = tau > 0 a Drake
``FirstOrderLowPassFilter(tau, 4)`` sits between the saturation and the plant, so each rotor's
thrust follows its (saturated) command as ``u_dot = (u_cmd - u) / tau``, as a real rotor's does.
Its output is a weighted average of past saturated commands, so it stays in the same limits. With
tau = 0 there is no filter system at all: the diagram is the instant-rotor one, bit for bit.
:func:`MakeRotorPlant` is the same chain without the saturation (the collocation of
:mod:`drake_ca.evaluation.limit_program` bounds the inputs and rotor states itself).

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
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import FirstOrderLowPassFilter, Saturation

from drake_ca.core.airframe import yaw_reference_for_heading
from drake_ca.core.config import NUM_ROTORS, VehicleConfig

THRUST_COEFFICIENT = 1.0
"""Drake's kF: 1 makes the plant inputs rotor thrusts in newtons."""
STATE_SIZE = 12
"""QuadrotorPlant state: xyz, roll pitch yaw, and their 6 time derivatives."""
LAGGED_STATE_SIZE = STATE_SIZE + NUM_ROTORS
""":func:`MakeRotorPlant`'s state with a rotor lag: the plant's 12, then the 4 rotor thrusts."""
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


def MakeRotorLag(vehicle: VehicleConfig) -> FirstOrderLowPassFilter | None:
    """Drake's ``FirstOrderLowPassFilter(tau, 4)`` of the vehicle's rotor lag; None when tau = 0."""
    tau = vehicle.motor_time_constant_s
    return FirstOrderLowPassFilter(tau, NUM_ROTORS) if tau > 0.0 else None


def AddRotorsAndPlantToBuilder(
    builder: DiagramBuilder, *, name: str, vehicle: VehicleConfig
) -> tuple[QuadrotorPlant, Saturation, FirstOrderLowPassFilter | None]:
    """Add the plant, its rotor saturation and (tau > 0) its rotor lag: saturation -> [lag ->] plant.

    Args:
        builder: Diagram builder to add to.
        name: Prefix for the system names (``{name}_plant``, ``{name}_rotor_limits``,
            ``{name}_rotor_lag``).
        vehicle: Vehicle parameters.

    Returns:
        ``(plant, saturation, lag)``; the saturation's input port 0 takes commanded thrusts;
        ``lag`` is None for instant rotors (then nothing but the two systems is added).
    """
    plant = builder.AddNamedSystem(f"{name}_plant", MakeQuadrotorPlant(vehicle))
    saturation = builder.AddNamedSystem(f"{name}_rotor_limits", MakeRotorSaturation(vehicle))
    lag = MakeRotorLag(vehicle)
    if lag is None:
        builder.Connect(saturation.get_output_port(0), plant.get_input_port(0))
    else:
        lag = builder.AddNamedSystem(f"{name}_rotor_lag", lag)
        builder.Connect(saturation.get_output_port(0), lag.get_input_port(0))
        builder.Connect(lag.get_output_port(0), plant.get_input_port(0))
    return plant, saturation, lag


def AddSaturatedPlantToBuilder(
    builder: DiagramBuilder, *, name: str, vehicle: VehicleConfig
) -> tuple[QuadrotorPlant, Saturation]:
    """:func:`AddRotorsAndPlantToBuilder` without its lag handle: ``(plant, saturation)``."""
    plant, saturation, _ = AddRotorsAndPlantToBuilder(builder, name=name, vehicle=vehicle)
    return plant, saturation


def MakeRotorPlant(vehicle: VehicleConfig) -> QuadrotorPlant | Diagram:
    """The plant as the rotor commands drive it, with no saturation: the plant itself for instant
    rotors, else a diagram ``lag -> plant`` whose input is the 4 commands and whose state is the
    plant's 12 then the 4 rotor thrusts (:data:`LAGGED_STATE_SIZE`); its output is the plant's state."""
    lag = MakeRotorLag(vehicle)
    if lag is None:
        return MakeQuadrotorPlant(vehicle)
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", MakeQuadrotorPlant(vehicle))  # first: its state first
    lag = builder.AddNamedSystem("rotor_lag", lag)
    builder.Connect(lag.get_output_port(0), plant.get_input_port(0))
    builder.ExportInput(lag.get_input_port(0), "rotor_command")
    builder.ExportOutput(plant.get_output_port(0), "state")
    diagram = builder.Build()
    diagram.set_name("lagged_quadrotor")
    return diagram


def trim_rotor_thrusts(vehicle: VehicleConfig, acceleration_m_s2) -> np.ndarray:
    """Each rotor's thrust in trim at a world acceleration (no angular acceleration): a quarter of
    ``m |a + g e_z|``, held in ``[0, max_rotor_thrust_n]``."""
    a = np.asarray(acceleration_m_s2, dtype=float)
    force = vehicle.mass_kg * math.sqrt(a[0] ** 2 + a[1] ** 2 + (a[2] + vehicle.gravity_m_s2) ** 2)
    return np.full(NUM_ROTORS, min(max(force / NUM_ROTORS, 0.0), vehicle.max_rotor_thrust_n))


__all__ = [
    "LAGGED_STATE_SIZE",
    "NUM_ROTORS",  # re-exported from drake_ca.core.config
    "STATE_SIZE",
    "THRUST_COEFFICIENT",
    "AddRotorsAndPlantToBuilder",
    "AddSaturatedPlantToBuilder",
    "MakeQuadrotorPlant",
    "MakeRotorLag",
    "MakeRotorPlant",
    "MakeRotorSaturation",
    "hover_thrust_n",
    "trim_rotor_thrusts",
    "yaw_reference_for_heading",  # re-exported from drake_ca.core.airframe
]
