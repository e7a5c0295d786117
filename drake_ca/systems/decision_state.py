"""The values a UAV's pipeline keeps: the decision's per-encounter setup (an abstract parameter),
its records, the sensor's buffered samples (abstract state), and the conversion of a plan's
normalised coefficients into a Drake trajectory.

All are immutable by convention and share themselves on copy: Drake deep-copies abstract
values at every state copy (:mod:`drake_ca.systems.decision`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.polynomial import Polynomial
from pydrake.trajectories import PiecewisePolynomial

from drake_ca.core.portable import powers
from drake_ca.core.sensing import ProtocolConfig
from drake_ca.systems.min_snap import to_piecewise_polynomial
from drake_ca.systems.trajectory import Plan


@dataclass(frozen=True)
class DecisionSetup:
    """The per-encounter settings of a :class:`DecisionSystem` (its abstract parameter)."""

    nominal_plan: Plan
    """World-frame nominal straight plan (the anchor of the maneuver's line part)."""
    detection_range_m: float
    policy: object
    """Batch policy (:func:`drake_ca.core.policy.as_batch_policy` applied)."""
    frame_heading_rad: float = 0.0
    """The own UAV's frame is the world rotated by this heading; the output plan is in it."""
    protocol: ProtocolConfig = ProtocolConfig()  # noqa: RUF009 (frozen)
    """How the roles are flown and agreed (the split, observed, by default)."""

    def __deepcopy__(self, memo) -> DecisionSetup:
        return self  # immutable


@dataclass(frozen=True)
class DecisionRecord:
    """What one UAV decided, and when (``role``: +1 speeds up first, -1 slows down, 0 DC;
    for ``vc``: +1 climbs, -1 descends, 0 stays level)."""

    time_s: float
    active: bool
    strategy: str
    magnitude: float
    role: int
    is_reference: bool
    inputs: tuple
    separation_m: float
    breaks_s: tuple = ()

    def __deepcopy__(self, memo) -> DecisionRecord:
        return self  # immutable (Drake deep-copies abstract state at every state copy)


class Shared(tuple):
    """A tuple of immutable values held as abstract state: Drake deep-copies every abstract
    state value several times per event (the state clone, each leaf's copy, the apply), and a
    plain tuple is copied element by element; this one shares itself (same values, no walk)."""

    __slots__ = ()

    def __copy__(self) -> Shared:
        return self

    def __deepcopy__(self, memo) -> Shared:
        return self


class Reports(Shared):
    """The buffered sensor reports ``((time, peer state), ...)``: immutable, so the state
    copies Drake makes at every event share it instead of deep-copying 12 floats per report."""

    __slots__ = ()


MIN_SEGMENT_S = 1e-9
"""Shortest plan segment kept (s); Drake's trajectories need breaks at least 1e-10 s apart."""


def plan_trajectory(breaks: np.ndarray, coeffs: np.ndarray) -> PiecewisePolynomial:
    """The plan from normalised coefficients ``(S, 8, d)``: 4 min-snap segments
    (:func:`drake_ca.systems.min_snap.to_piecewise_polynomial`), or any other count (the
    vertical ``step`` profile's 5), converted with the same arithmetic. A segment shorter than
    :data:`MIN_SEGMENT_S` (an escape planned with nothing left of a phase) is dropped: it holds
    no motion, and Drake refuses breaks closer than its epsilon (an abort, not an exception)."""
    breaks, coeffs = np.asarray(breaks, dtype=float), np.asarray(coeffs, dtype=float)
    keep = np.diff(breaks) > MIN_SEGMENT_S
    if not np.all(keep):
        breaks, coeffs = np.concatenate([breaks[:1], breaks[1:][keep]]), coeffs[keep]
    if coeffs.shape[0] == 4:
        return to_piecewise_polynomial(breaks, coeffs)
    h = np.diff(breaks)
    segments = []
    for seg in range(coeffs.shape[0]):
        raw = coeffs[seg] / powers(h[seg], coeffs.shape[1])[:, None]
        segments.append(np.array([[Polynomial(raw[:, ax])] for ax in range(coeffs.shape[-1])], dtype=object))
    return PiecewisePolynomial(segments, list(breaks))


__all__ = ["MIN_SEGMENT_S", "DecisionRecord", "DecisionSetup", "Reports", "Shared", "plan_trajectory"]
