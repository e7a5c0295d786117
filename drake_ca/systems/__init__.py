"""Drake systems; the names of one UAV (plant, controller, reference source, geometry,
diagram) are re-exported here."""

from drake_ca.systems.controller import (
    ControlLawConstants,
    ControllerGains,
    PdController,
    pd_control_law,
)
from drake_ca.systems.geometry import AirframeGeometry, AirframeStyle
from drake_ca.systems.plant import (
    AddSaturatedPlantToBuilder,
    MakeQuadrotorPlant,
    MakeRotorSaturation,
    hover_thrust_n,
    yaw_reference_for_heading,
)
from drake_ca.systems.trajectory import Plan, PlanTrajectorySource, reference_from_trajectory
from drake_ca.systems.uav import AddUavToBuilder, MakeUavDiagram, UavHandles, trim_state

__all__ = [
    "AddSaturatedPlantToBuilder",
    "AddUavToBuilder",
    "AirframeGeometry",
    "AirframeStyle",
    "ControlLawConstants",
    "ControllerGains",
    "MakeQuadrotorPlant",
    "MakeRotorSaturation",
    "MakeUavDiagram",
    "PdController",
    "Plan",
    "PlanTrajectorySource",
    "UavHandles",
    "hover_thrust_n",
    "pd_control_law",
    "reference_from_trajectory",
    "trim_state",
    "yaw_reference_for_heading",
]
