"""Flatness-based tracking controller: a thin Drake ``LeafSystem`` around the core law.

The law (:func:`drake_ca.core.flatness_law.flatness_control_floats`) gives the collective
thrust and body moment from the plant state and the extended reference ``[p, v, a, j, s]``
(15); the rotor thrusts come from the vehicle's mixer
(:meth:`drake_ca.core.airframe.RotorMixer.allocate`, the pd controller's too: roll/pitch
moment first, then collective, then yaw, all rotors in ``[0, u_max]``). Continuous, direct
feedthrough, no state, same port names as :class:`drake_ca.systems.controller.PdController`.
With ``lead=True`` (a UAV whose rotors lag) it has a third input, ``"feedforward"`` (9: the plan's
acceleration, jerk and snap tau ahead), and flies :func:`drake_ca.core.flatness_lead.flatness_lead_floats`;
built ``planned`` (in a UAV diagram) it reads both from its ``"plan"`` input instead
(:class:`drake_ca.systems.controller.MemoizedController`).
"""

from __future__ import annotations

from functools import partial

import numpy as np

from drake_ca.core.airframe import RotorMixer
from drake_ca.core.config import VehicleConfig
from drake_ca.core.flatness_law import (
    FLAT_REFERENCE_SIZE,
    FlatnessConstants,
    FlatnessGains,
    flatness_control_floats,
)
from drake_ca.core.flatness_lead import FEEDFORWARD_SIZE, flatness_lead_floats
from drake_ca.systems.controller import MemoizedController


def flatness_control_law(state, reference, constants: FlatnessConstants,
                         mixer: RotorMixer) -> np.ndarray:
    """Rotor thrusts [N] (4) for a plant state (12) and an extended reference (15)."""
    s = np.asarray(state, dtype=float).tolist()
    r = np.asarray(reference, dtype=float).tolist()
    return np.array(mixer.allocate(*flatness_control_floats(s, r, constants)))


class FlatnessController(MemoizedController):
    """Drake wrapper of the flatness law (reference: 15, p, v, a, j, s)."""

    def __init__(self, *, vehicle: VehicleConfig, gains: FlatnessGains | None = None,
                 yaw_reference_rad: float, lead: bool = False, planned: bool = False) -> None:
        super().__init__(reference_size=FLAT_REFERENCE_SIZE, feedforward_size=FEEDFORWARD_SIZE if lead else 0,
                         planned=planned, yaw_reference_rad=yaw_reference_rad,
                         make_constants=partial(FlatnessConstants.create, vehicle=vehicle,
                                                gains=gains or FlatnessGains()))
        self._mixer = RotorMixer.from_vehicle(vehicle)

    @property
    def mixer(self) -> RotorMixer:
        """The mixer that turns the law's thrust and moment into rotor thrusts."""
        return self._mixer

    def _law(self, state: list, reference: list, constants: FlatnessConstants) -> tuple:
        return self._mixer.allocate(*flatness_control_floats(state, reference, constants))

    def _led_law(self, state: list, reference: list, feedforward: list, constants: FlatnessConstants) -> tuple:
        return self._mixer.allocate(*flatness_lead_floats(state, reference, feedforward, constants))
