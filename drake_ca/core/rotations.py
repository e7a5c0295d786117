"""Frames and rotations, in one place (numpy only).

Horizontal frames: a UAV may fly in its own frame, the world rotated about z by its heading
(its yaw-aligned frame, :mod:`drake_ca.systems.encounter_diagram`). Gravity is along z, so the
physics in that frame is the physics in the world; only x-y vectors rotate.

* :func:`frame_to_world_xy`: x-y components expressed in the frame, rotated into the world.
* :func:`world_to_frame_xy`: the inverse, bitwise equal to ``frame_to_world_xy(x, -heading)``
  (``sin`` is odd and negation is exact).

Both take x-y on the *last* axis, ``(..., 2)``, so rows of states, polynomial coefficients
``(segments, order, 2)`` and single vectors all pass unchanged.
"""

from __future__ import annotations

import math

import numpy as np


def frame_to_world_xy(x, heading_rad: float) -> np.ndarray:
    """``(..., 2)`` x-y components in a frame rotated by ``heading_rad``, in the world."""
    x = np.asarray(x, dtype=float)
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    out = np.empty_like(x)
    out[..., 0] = c * x[..., 0] - s * x[..., 1]
    out[..., 1] = s * x[..., 0] + c * x[..., 1]
    return out


def world_to_frame_xy(x, heading_rad: float) -> np.ndarray:
    """``(..., 2)`` world x-y components, expressed in a frame rotated by ``heading_rad``."""
    x = np.asarray(x, dtype=float)
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    out = np.empty_like(x)
    out[..., 0] = c * x[..., 0] + s * x[..., 1]
    out[..., 1] = -s * x[..., 0] + c * x[..., 1]
    return out


__all__ = ["frame_to_world_xy", "world_to_frame_xy"]
