"""Airframe geometry for SceneGraph/meshcat: boxes and cylinders in the X layout.

Drake's ``QuadrotorGeometry`` downloads a mesh and fails offline, so the project draws its own
airframe: a hub box, two arms along the body x and y axes (where QuadrotorPlant's rotors
are), four rotor discs at the arm ends, and a nose marker on the body diagonal between rotor 0
(+x) and rotor 1 (+y) (see :mod:`drake_ca.core.airframe` for the X airframe convention).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    Box,
    Cylinder,
    FramePoseVector,
    GeometryFrame,
    GeometryInstance,
    MakePhongIllustrationProperties,
    SceneGraph,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import LeafSystem

from drake_ca.core.airframe import NOSE_YAW_OFFSET_RAD
from drake_ca.core.config import VehicleConfig
from drake_ca.systems.plant import STATE_SIZE


@dataclass(frozen=True, kw_only=True)
class AirframeStyle:
    """Sizes and colours of the drawn airframe (RGBA components in [0, 1])."""

    body_rgba: tuple[float, float, float, float] = (0.1, 0.3, 0.9, 1.0)
    rotor_rgba: tuple[float, float, float, float] = (0.2, 0.2, 0.2, 0.6)
    nose_rgba: tuple[float, float, float, float] = (1.0, 0.5, 0.0, 1.0)
    hub_size_m: float = 0.12
    arm_width_m: float = 0.03
    rotor_radius_m: float = 0.12
    rotor_thickness_m: float = 0.01
    nose_size_m: float = 0.06


class AirframeGeometry(LeafSystem):
    """Registers the airframe with SceneGraph; outputs its ``"geometry_pose"`` from ``"state"``.

    Args:
        scene_graph: The SceneGraph to register with (connect the output to its source pose
            port; :meth:`AddToBuilder` does this).
        name: Source and frame name (unique per UAV).
        vehicle: Vehicle (arm length).
        style: Sizes and colours.
    """

    def __init__(
        self, *, scene_graph: SceneGraph, name: str, vehicle: VehicleConfig, style: AirframeStyle
    ) -> None:
        super().__init__()
        self._source_id = scene_graph.RegisterSource(name)
        self._frame_id = scene_graph.RegisterFrame(
            self._source_id, GeometryFrame(f"{name}_body")
        )
        arm = vehicle.arm_length_m
        shapes = [
            ("hub", Box(style.hub_size_m, style.hub_size_m, style.hub_size_m / 2),
             RigidTransform(), style.body_rgba),
            ("arm_x", Box(2 * arm, style.arm_width_m, style.arm_width_m),
             RigidTransform(), style.body_rgba),
            ("arm_y", Box(style.arm_width_m, 2 * arm, style.arm_width_m),
             RigidTransform(), style.body_rgba),
        ]
        for i, (dx, dy) in enumerate(((1, 0), (0, 1), (-1, 0), (0, -1))):
            shapes.append((f"rotor_{i}", Cylinder(style.rotor_radius_m, style.rotor_thickness_m),
                           RigidTransform([dx * arm, dy * arm, style.arm_width_m]),
                           style.rotor_rgba))
        nose_at = 0.5 * arm * np.array([math.cos(NOSE_YAW_OFFSET_RAD),
                                        math.sin(NOSE_YAW_OFFSET_RAD), 0.0])
        shapes.append(("nose", Box(style.nose_size_m, style.nose_size_m, style.nose_size_m),
                       RigidTransform(nose_at), style.nose_rgba))
        for shape_name, shape, pose, rgba in shapes:
            geometry_id = scene_graph.RegisterGeometry(
                self._source_id, self._frame_id,
                GeometryInstance(pose, shape, f"{name}_{shape_name}"),
            )
            scene_graph.AssignRole(
                self._source_id, geometry_id, MakePhongIllustrationProperties(np.array(rgba))
            )
        self._state_port = self.DeclareVectorInputPort("state", STATE_SIZE)
        self._pose_port = self.DeclareAbstractOutputPort(
            "geometry_pose", lambda: AbstractValue.Make(FramePoseVector()), self._calc_pose
        )

    @property
    def source_id(self):
        """SceneGraph source id of this airframe."""
        return self._source_id

    def _calc_pose(self, context, output) -> None:
        x = self._state_port.Eval(context)
        poses = output.get_mutable_value()
        poses.clear()
        poses.set_value(self._frame_id, RigidTransform(RollPitchYaw(x[3:6]), x[0:3]))

    @staticmethod
    def AddToBuilder(builder, *, scene_graph, state_port, name, vehicle, style):
        """Add the geometry system, wiring ``state_port`` in and the poses to ``scene_graph``."""
        geometry = builder.AddNamedSystem(
            f"{name}_geometry",
            AirframeGeometry(scene_graph=scene_graph, name=name, vehicle=vehicle, style=style),
        )
        builder.Connect(state_port, geometry.get_input_port(0))
        builder.Connect(
            geometry.get_output_port(0), scene_graph.get_source_pose_port(geometry.source_id)
        )
        return geometry
