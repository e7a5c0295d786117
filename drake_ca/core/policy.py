"""The policy and flyability interfaces shared by the geometric search, Drake and training.

A *policy* maps the 4 canonical inputs (relative position and velocity of the other UAV in
the reference UAV's velocity-aligned frame, each scaled to [-1, 1]) to the decision
``(dV [m/s], phi [deg], s)``; ``s <= 0.5`` picks speed change, otherwise direction change.

A *batch policy* evaluates ``P`` policies at once: inputs of shape ``(P, K, 4)`` give outputs
of shape ``(P, K, 3)``. Any single-policy callable ``(K, 4) -> (K, 3)`` becomes a batch of one
with :func:`as_batch_policy`.

A *flyability predicate* answers, vectorised over arrays of equal shape::

    is_flyable(strategy, v1_m_s, magnitude, tau_s, role) -> bool array

with ``strategy`` 0 (SC) or 1 (DC), ``magnitude`` in m/s (SC) or degrees (DC), ``tau_s`` the
maneuver half-length t3 - t2, and ``role`` +1 for the SC UAV that speeds up first, -1 for the
one that slows down first, 0 for DC.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from drake_ca.core.config import STRATEGIES, EncounterConfig
from drake_ca.core.errors import check_range

SC, DC, SCDC, VC = 0, 1, 2, 3
"""Strategy codes used in arrays (SCDC: speed and heading change together; VC: vertical
change, the ``vc`` family of :mod:`drake_ca.core.vertical.plan`)."""


class BatchPolicy(Protocol):
    """``P`` policies evaluated together: ``(P, K, 4) -> (P, K, 3)``."""

    n_policies: int

    def __call__(self, inputs: np.ndarray) -> np.ndarray: ...


FlyabilityPredicate = Callable[..., np.ndarray]


def strategy_code(name: str) -> int:
    """Return 0 for 'sc' and 1 for 'dc'; raise ValueError otherwise."""
    key = str(name).lower()
    if key not in STRATEGIES[:2]:
        raise ValueError(f"strategy={name!r} is not allowed; use 'sc' or 'dc'")
    return STRATEGIES.index(key)


def parse_strategy(name: str) -> int:
    """The code of any strategy name ('sc', 'dc', 'sc+dc', 'vc'); raise ValueError otherwise."""
    key = str(name).lower()
    if key not in STRATEGIES:
        raise ValueError(f"strategy={name!r} is not allowed; use one of {', '.join(STRATEGIES)}")
    return STRATEGIES.index(key)


def check_magnitude(strategy: int, magnitude: float, config: EncounterConfig) -> None:
    """Raise ValueError when a maneuver magnitude is outside its limit."""
    if strategy == SC:
        check_range("magnitude (dV, m/s)", magnitude, 0.0, config.max_speed_change_m_s)
    else:
        check_range("magnitude (phi, deg)", magnitude, 0.0, config.max_heading_change_deg)


def maneuver_outputs(strategy, magnitude, batch_shape) -> np.ndarray:
    """Raw policy outputs ``batch_shape + (3,)`` that pick ``strategy`` with ``magnitude``."""
    out = np.zeros(tuple(batch_shape) + (3,))
    sc = np.asarray(strategy) == SC
    mag = np.asarray(magnitude, dtype=float)
    out[..., 0] = np.where(sc, mag, 0.0)
    out[..., 1] = np.where(sc, 0.0, mag)
    out[..., 2] = np.where(sc, 0.0, 1.0)
    return out


class ManeuverBatch:
    """A batch of ``P`` fixed maneuvers (a :class:`BatchPolicy`).

    Args:
        strategy: codes, 0 SC or 1 DC, ``(P,)`` or ``(P, A)``.
        magnitude: dV (m/s) for SC, phi (deg) for DC, ``(P,)`` or ``(P, A)``. With ``(P, A)``
            policy ``p`` flies ``magnitude[p, k]`` at the ``k``-th angle of the search (the
            batch is then only valid for searches over exactly ``A`` angles).
    """

    def __init__(self, strategy, magnitude) -> None:
        strategy, magnitude = np.broadcast_arrays(np.asarray(strategy, dtype=int),
                                                  np.asarray(magnitude, dtype=float))
        if strategy.ndim == 0 or strategy.ndim > 2 or strategy.size == 0:
            raise ValueError("strategy and magnitude must be (P,) or (P, A) arrays, P > 0")
        self.strategy = strategy if strategy.ndim == 2 else strategy[:, None]
        self.magnitude = magnitude if magnitude.ndim == 2 else magnitude[:, None]
        self.n_policies = self.strategy.shape[0]

    def __call__(self, inputs: np.ndarray) -> np.ndarray:
        inputs = np.asarray(inputs, dtype=float)
        return maneuver_outputs(self.strategy, self.magnitude, inputs.shape[:-1])


class CombinedManeuverBatch:
    """A batch of ``P`` fixed combined maneuvers for the ``sc+dc`` family (a :class:`BatchPolicy`).

    Args:
        speed_change_m_s: dV per policy, ``(P,)`` or ``(P, A)`` (as :class:`ManeuverBatch`).
        heading_change_deg: signed phi per policy (> 0 turns left), same shape.
    """

    def __init__(self, speed_change_m_s, heading_change_deg) -> None:
        dv, phi = np.broadcast_arrays(np.asarray(speed_change_m_s, dtype=float),
                                      np.asarray(heading_change_deg, dtype=float))
        if dv.ndim == 0 or dv.ndim > 2 or dv.size == 0:
            raise ValueError("speed and heading changes must be (P,) or (P, A) arrays, P > 0")
        self.speed_change = dv if dv.ndim == 2 else dv[:, None]
        self.heading_change = phi if phi.ndim == 2 else phi[:, None]
        self.n_policies = self.speed_change.shape[0]

    def __call__(self, inputs: np.ndarray) -> np.ndarray:
        shape = np.asarray(inputs).shape[:-1]
        out = np.zeros(tuple(shape) + (3,))
        out[..., 0] = self.speed_change
        out[..., 1] = np.abs(self.heading_change)
        out[..., 2] = np.where(self.heading_change >= 0.0, 1.0, 0.0)
        return out


@dataclass(frozen=True)
class FixedManeuver:
    """A policy that always picks the same strategy and magnitude."""

    strategy: int
    magnitude: float
    n_policies: int = 1

    def __call__(self, inputs: np.ndarray) -> np.ndarray:
        inputs = np.asarray(inputs, dtype=float)
        return maneuver_outputs(self.strategy, self.magnitude, inputs.shape[:-1])


@dataclass(frozen=True)
class _SingleAsBatch:
    policy: Callable[[np.ndarray], np.ndarray]
    n_policies: int = 1

    def __call__(self, inputs: np.ndarray) -> np.ndarray:
        inputs = np.asarray(inputs, dtype=float)
        flat = inputs.reshape(-1, inputs.shape[-1])
        return np.asarray(self.policy(flat), dtype=float).reshape(inputs.shape[:-1] + (3,))


def as_batch_policy(policy) -> BatchPolicy:
    """Wrap a single-policy callable ``(K, 4) -> (K, 3)`` as a batch of one."""
    if hasattr(policy, "n_policies"):
        return policy
    return _SingleAsBatch(policy)


def decode_lateral(outputs: np.ndarray, config: EncounterConfig, *, combined: bool = False):
    """Clip raw policy outputs of a lateral family to their ranges and split them.

    Returns:
        ``(strategy, magnitude)``: int array (0 SC, 1 DC) and the magnitude of the chosen
        strategy (m/s for SC, degrees for DC), each of shape ``outputs.shape[:-1]``; with
        ``combined`` (the ``sc+dc`` family) SCDC and dV. The vertical family's is
        :meth:`drake_ca.core.vertical.family.VerticalFamily.decode`.
    """
    outputs = np.asarray(outputs, dtype=float)
    dv = np.clip(np.nan_to_num(outputs[..., 0]), 0.0, config.max_speed_change_m_s)
    phi = np.clip(np.nan_to_num(outputs[..., 1]), 0.0, config.max_heading_change_deg)
    if combined:
        return np.full(dv.shape, SCDC), dv
    strategy = np.where(np.nan_to_num(outputs[..., 2]) > 0.5, DC, SC)
    return strategy, np.where(strategy == DC, phi, dv)


def decode_maneuver(outputs: np.ndarray, config: EncounterConfig, *, combined: bool = False):
    """Clip raw policy outputs and split them into both magnitudes of the maneuver.

    Returns:
        ``(strategy, speed_change_m_s, heading_change_deg)``. For the ``sc/dc`` family the
        unchosen magnitude is 0 and the heading change is to the left (>= 0). With ``combined``
        (``sc+dc``) both act, and the heading change is signed: to the left when s > 0.5, else right.
    """
    outputs = np.asarray(outputs, dtype=float)
    dv = np.clip(np.nan_to_num(outputs[..., 0]), 0.0, config.max_speed_change_m_s)
    phi = np.clip(np.nan_to_num(outputs[..., 1]), 0.0, config.max_heading_change_deg)
    left = np.nan_to_num(outputs[..., 2]) > 0.5
    if combined:
        return np.full(dv.shape, SCDC), dv, np.where(left, phi, -phi)
    strategy = np.where(left, DC, SC)
    return strategy, np.where(left, 0.0, dv), np.where(left, phi, 0.0)
