"""The physical limit's layout and its solver starts (initial-guess families).

The limit program (:mod:`drake_ca.evaluation.limit`) is solved by SNOPT from several initial
guesses; this module builds them. Every family is a *guess* only: the program allows any rotor
command whatever the start, and the best verified solution wins.

* ``perpendicular``: both UAVs push apart perpendicular to the relative velocity, altitude held.
* ``braking``: A pushes along the relative velocity ``w = v_B - v_A``, B against it.
* ``vertical``: both stay level (all 4 rotors equal); A climbs on collective thrust (rotors at
  0.9 of ``2 m g``, 6.2 g up), B descends (rotors at 0.05 of ``2 m g``, 0.6 g down).
* ``vertical+lateral``: the vertical split combined with the perpendicular push: A, near full
  thrust, tilts 45 deg towards the perpendicular side (climbs and pushes); B, at hover thrust,
  tilts 80 deg the other way (falls and pushes).

Each guess is a constant specific force per UAV for ``t_push`` (long enough to open the required
separation at the guess's relative acceleration, plus 50 ms, at most 60 % of the horizon), then
level hover. With a tilt bound (``max_tilt_deg``) every guess's tilt is clipped to it; without
one the ``perpendicular`` and ``braking`` guesses are exactly those of the original two-family
solver (bit for bit).
"""

from __future__ import annotations

import math

import numpy as np

from drake_ca.core.airframe import NOSE_YAW_OFFSET_RAD
from drake_ca.core.config import EncounterConfig
from drake_ca.core.rotations import desired_roll_pitch_yaw
from drake_ca.systems.plant import hover_thrust_n

ALTITUDE_M = 10.0
"""Common cruise altitude of both UAVs (any value: there is no ground or drag in the plant)."""
START_FAMILIES = ("perpendicular", "braking", "vertical", "vertical+lateral")
"""Initial-guess families of the solver's starts (not the SC/DC maneuver strategies of the
model); see the module docstring."""
HORIZONTAL_FAMILIES = ("perpendicular", "braking")
"""The two original families: a constant horizontal push, altitude held, hover rotor guess."""


def layout(theta: float, speed: float, reaction_s: float, mirror: bool):
    """Unit headings, and the maneuver-start position as ``offset + slope * r`` for each UAV.

    ``mirror`` reflects the layout across the world x axis (B approaches from the right): the
    scenario's mirror image, used to check that the result does not depend on the side.
    """
    sgn = -1.0 if mirror else 1.0
    e_a = np.array([1.0, 0.0, 0.0])
    e_b = np.array([math.cos(theta), sgn * math.sin(theta), 0.0])
    k = 1.0 / (2.0 * math.sin(theta / 2.0))  # distance to the crossing point per metre of range
    start = []
    for e in (e_a, e_b):
        slope = -k * e
        offset = speed * reaction_s * e + np.array([0.0, 0.0, ALTITUDE_M])
        start.append((offset, slope))
    return (e_a, e_b), start


def _tilted(magnitude: float, tilt_rad: float, side_dir: np.ndarray) -> np.ndarray:
    """Specific force of ``magnitude`` tilted by ``tilt_rad`` from world z towards ``side_dir``."""
    return magnitude * (math.sin(tilt_rad) * side_dir + math.cos(tilt_rad) * np.array([0.0, 0.0, 1.0]))


def _accelerations(family, headings, config: EncounterConfig, side: float, max_tilt_deg):
    """Each UAV's constant acceleration (gravity included) during the push, and half their
    relative acceleration's magnitude."""
    veh = config.vehicle
    g = veh.gravity_m_s2
    e_a, e_b = headings
    w = config.speed_m_s * (e_b - e_a)
    w_hat = w / np.linalg.norm(w)
    perp = side * np.array([-w_hat[1], w_hat[0], 0.0])
    gz = np.array([0.0, 0.0, g])
    f_max = veh.thrust_to_weight * g  # full collective thrust per unit mass
    if family in HORIZONTAL_FAMILIES:
        a_h = 0.8 * g * math.sqrt(veh.thrust_to_weight**2 - 1.0)
        if max_tilt_deg is not None:  # altitude held at tilt <= bound: a_h <= g tan(bound)
            a_h = min(a_h, g * math.tan(math.radians(max_tilt_deg)))
        push_a = a_h * perp if family == "perpendicular" else a_h * w_hat
        return push_a, -push_a, a_h
    bound = math.pi / 2 if max_tilt_deg is None else math.radians(max_tilt_deg)
    if family == "vertical":
        f_a, f_b = _tilted(0.9 * f_max, 0.0, perp), _tilted(0.05 * f_max, 0.0, perp)
    else:  # vertical+lateral
        f_a = _tilted(0.9 * f_max, min(math.radians(45.0), bound), perp)
        f_b = _tilted(g, min(math.radians(80.0), bound), -perp)
    return f_a - gz, f_b - gz, 0.5 * float(np.linalg.norm(f_a - f_b))


def initial_guess(family, headings, start, r0, config: EncounterConfig, times, side,
                  max_tilt_deg=None):
    """Straight flight plus a constant push, level at the end.

    Args:
        family: One of :data:`START_FAMILIES`.
        headings: Unit headings of A and B (:func:`layout`).
        start: Maneuver-start ``(offset, slope)`` of A and B (:func:`layout`).
        r0: Initial guess of the detection range.
        config: Encounter configuration.
        times: Knot times from the maneuver start.
        side: +1 or -1: the side of the perpendicular push.
        max_tilt_deg: Tilt bound of the program, or None.

    Returns:
        ``(states, inputs)``: per UAV a ``(12, N)`` state guess and a ``(4, N)`` rotor guess
        (hover for the two horizontal families, the push's collective thrust for the others).
    """
    veh = config.vehicle
    g = veh.gravity_m_s2
    speed = config.speed_m_s
    acc_a, acc_b, a_half = _accelerations(family, headings, config, side, max_tilt_deg)
    # Half the relative acceleration opens the separation s in sqrt(s / a_half).
    t_push = min(0.6 * times[-1], math.sqrt(config.required_separation_m / a_half) + 0.05)
    hover = hover_thrust_n(veh)
    states, inputs = [], []
    for e, (offset, slope), acc in zip(headings, start, (acc_a, acc_b), strict=True):
        yaw = math.atan2(e[1], e[0]) - NOSE_YAW_OFFSET_RAD
        x = np.zeros((12, len(times)))
        u = np.full((4, len(times)), hover)
        for j, t in enumerate(times):
            tp = min(t, t_push)
            p = offset + slope * r0 + speed * e * t + acc * (0.5 * tp**2 + tp * (t - tp))
            v = speed * e + acc * tp
            x[0:3, j], x[6:9, j] = p, v
            a = acc if t < t_push else np.zeros(3)
            f = a + np.array([0.0, 0.0, g])
            x[3:6, j] = desired_roll_pitch_yaw(f, yaw)
            if family not in HORIZONTAL_FAMILIES:
                u[:, j] = np.linalg.norm(f) * veh.mass_kg / 4.0
        states.append(x)
        inputs.append(u)
    return states, inputs
