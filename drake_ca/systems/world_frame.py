"""A UAV's state in the world: :class:`FrameToWorld`, the rotation of its own frame's 12-state.

In a world diagram (:mod:`drake_ca.systems.world`) each UAV may fly in its own frame, the world
rotated about z by its heading; this system gives its state in the world, which the drivers see.
"""

from __future__ import annotations

import math

from pydrake.systems.framework import BasicVector, LeafSystem, NumericParameterIndex

from drake_ca.systems.plant import STATE_SIZE


class FrameToWorld(LeafSystem):
    """A UAV's 12-state in its own frame (the world rotated by ``heading``) -> world frame.

    Rotation about z by the numeric parameter ``heading`` (rad): x-y position and velocity
    rotate (:func:`drake_ca.core.rotations.frame_to_world_xy`, written out in plain floats for
    the hot path), z and the roll, pitch and Euler-rate components are unchanged, and the yaw
    gains the heading (Drake's R = Rz(yaw) Ry(pitch) Rx(roll), so Rz(h) R has yaw + h). A zero
    heading copies the state unchanged.
    """

    def __init__(self) -> None:
        super().__init__()
        self._heading_index = self.DeclareNumericParameter(BasicVector([0.0]))
        self._in = self.DeclareVectorInputPort("local_state", STATE_SIZE)
        self.DeclareVectorOutputPort(
            "state", STATE_SIZE, self._calc,
            prerequisites_of_calc={self.input_port_ticket(self._in.get_index()),
                                   self.numeric_parameter_ticket(NumericParameterIndex(self._heading_index))})

    def SetHeading(self, context, heading_rad: float) -> None:
        """Set the frame's heading in this system's ``context``."""
        context.get_mutable_numeric_parameter(self._heading_index).SetAtIndex(0, float(heading_rad))

    def _calc(self, context, output) -> None:
        x = self._in.Eval(context).copy()
        h = context.get_numeric_parameter(self._heading_index).GetAtIndex(0)
        if h:
            c, s = math.cos(h), math.sin(h)
            for i in (0, 6):
                x[i], x[i + 1] = c * x[i] - s * x[i + 1], s * x[i] + c * x[i + 1]
            x[5] += h
        output.SetFromVector(x)


__all__ = ["FrameToWorld"]
