"""Flatness-based tracking controller: a thin Drake ``LeafSystem`` around the core law.

The law (:func:`drake_ca.core.flatness.flatness_control_floats`) gives the collective thrust
and body moment from the plant state and the extended reference ``[p, v, a, j, s]`` (15);
the rotor thrusts come from the pd controller's mixer (:func:`drake_ca.systems.controller.mix`:
roll/pitch moment first, then collective, then yaw, all rotors in ``[0, u_max]``).
Continuous, direct feedthrough, no state, same port names as :class:`PdController`.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_ca.core.config import VehicleConfig
from drake_ca.core.flatness import (
    FLAT_REFERENCE_SIZE,
    FlatnessConstants,
    FlatnessGains,
    flatness_control_floats,
)
from drake_ca.systems.controller import ControlLawConstants, ControllerGains, _mix_floats
from drake_ca.systems.plant import NUM_ROTORS, STATE_SIZE


def flatness_control_law(state, reference, constants: FlatnessConstants,
                         mixer: ControlLawConstants) -> np.ndarray:
    """Rotor thrusts [N] (4) for a plant state (12) and an extended reference (15)."""
    s = np.asarray(state, dtype=float).tolist()
    r = np.asarray(reference, dtype=float).tolist()
    return np.array(_mix_floats(*flatness_control_floats(s, r, constants), mixer))


class FlatnessController(LeafSystem):
    """Drake wrapper of the flatness law.

    Input ports: ``"state"`` (12, QuadrotorPlant state), ``"reference"`` (15: p, v, a, j, s).
    Output port: ``"propeller_force"`` (4 rotor thrusts in newtons, before saturation).
    """

    def __init__(self, *, vehicle: VehicleConfig, gains: FlatnessGains | None = None,
                 yaw_reference_rad: float) -> None:
        super().__init__()
        self._constants = FlatnessConstants.create(
            vehicle=vehicle, gains=gains or FlatnessGains(), yaw_reference_rad=yaw_reference_rad)
        # Only the mixer tables of these constants are used (one mixer for both controllers).
        self._mixer = ControlLawConstants.create(
            vehicle=vehicle, gains=ControllerGains(), yaw_reference_rad=yaw_reference_rad)
        self._state_port = self.DeclareVectorInputPort("state", STATE_SIZE)
        self._reference_port = self.DeclareVectorInputPort("reference", FLAT_REFERENCE_SIZE)
        self._output_port = self.DeclareVectorOutputPort(
            "propeller_force", NUM_ROTORS, self._calc_propeller_force,
            prerequisites_of_calc={self.input_port_ticket(self._state_port.get_index()),
                                   self.input_port_ticket(self._reference_port.get_index())},
        )
        self._last_state = self._last_reference = None
        self._last_u = None

    @property
    def constants(self) -> FlatnessConstants:
        """The precomputed constants of the law."""
        return self._constants

    def _calc_propeller_force(self, context, output) -> None:
        # Memo of the last call (a monitor re-evaluating after a step asks for the same inputs).
        state = self._state_port.Eval(context).tolist()
        reference = self._reference_port.Eval(context).tolist()
        if state != self._last_state or reference != self._last_reference:
            self._last_u = np.array(_mix_floats(
                *flatness_control_floats(state, reference, self._constants), self._mixer))
            self._last_state, self._last_reference = state, reference
        output.SetFromVector(self._last_u)
