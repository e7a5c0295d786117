"""Flatness-based tracking controller: a thin Drake ``LeafSystem`` around the core law.

The law (:func:`drake_ca.core.flatness.flatness_control_floats`) gives the collective thrust
and body moment from the plant state and the extended reference ``[p, v, a, j, s]`` (15);
the rotor thrusts come from the pd controller's mixer (:func:`drake_ca.systems.controller.mix`:
roll/pitch moment first, then collective, then yaw, all rotors in ``[0, u_max]``).
Continuous, direct feedthrough, no state, same port names as :class:`PdController`.
"""

from __future__ import annotations

import numpy as np

from drake_ca.core.config import VehicleConfig
from drake_ca.core.flatness import (
    FLAT_REFERENCE_SIZE,
    FlatnessConstants,
    FlatnessGains,
    flatness_control_floats,
)
from drake_ca.systems.controller import (
    ControlLawConstants,
    ControllerGains,
    MemoizedController,
    _mix_floats,
)


def flatness_control_law(state, reference, constants: FlatnessConstants,
                         mixer: ControlLawConstants) -> np.ndarray:
    """Rotor thrusts [N] (4) for a plant state (12) and an extended reference (15)."""
    s = np.asarray(state, dtype=float).tolist()
    r = np.asarray(reference, dtype=float).tolist()
    return np.array(_mix_floats(*flatness_control_floats(s, r, constants), mixer))


class FlatnessController(MemoizedController):
    """Drake wrapper of the flatness law (reference: 15, p, v, a, j, s)."""

    def __init__(self, *, vehicle: VehicleConfig, gains: FlatnessGains | None = None,
                 yaw_reference_rad: float) -> None:
        super().__init__(reference_size=FLAT_REFERENCE_SIZE)
        self._constants = FlatnessConstants.create(
            vehicle=vehicle, gains=gains or FlatnessGains(), yaw_reference_rad=yaw_reference_rad)
        # Only the mixer tables of these constants are used (one mixer for both controllers).
        self._mixer = ControlLawConstants.create(
            vehicle=vehicle, gains=ControllerGains(), yaw_reference_rad=yaw_reference_rad)

    @property
    def constants(self) -> FlatnessConstants:
        """The precomputed constants of the law."""
        return self._constants

    def _law(self, state: list, reference: list) -> tuple:
        return _mix_floats(*flatness_control_floats(state, reference, self._constants), self._mixer)
