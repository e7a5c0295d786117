"""Typed configuration: the paper's UAV table and docs/model.md's encounter quantities.

Every field carries its unit in its name. All dataclasses are frozen and keyword-only so a
configuration can be hashed, compared and passed between processes safely.

Inertia derivation (a project choice, docs/model.md): the 1 kg vehicle is split into a hub of
``hub_mass_kg`` (a solid sphere of radius ``hub_radius_m``) and four point-mass motors of
``(mass_kg - hub_mass_kg) / 4`` each at the rotor centres, a distance ``arm_length_m`` from
the centre. With the rotors on the body axes (Drake's "+" plant) two motors lie on each
horizontal axis, so::

    Ixx = Iyy = 2/5 m_hub r_hub^2 + 2 m_motor L^2
    Izz       = 2/5 m_hub r_hub^2 + 4 m_motor L^2

For the defaults (0.6 kg hub of radius 0.1 m, 0.1 kg motors, L = 0.355 m) that gives
Ixx = Iyy = 0.027605 kg m^2 and Izz = 0.052810 kg m^2. The X airframe has the same point
masses rotated by 45 degrees about z, which leaves these moments unchanged (two motors at
+-L/sqrt(2) on each axis contribute 4 m_motor L^2 / 2), so the "+" plant with its nose on a
body diagonal *is* the X airframe (see ``drake_ca.systems``). A vehicle with published moments
(a preset of :mod:`drake_ca.core.vehicles`) gives them as ``principal_inertia_kg_m2`` instead,
and the split is then unused.

Rotor lag: ``motor_time_constant_s`` > 0 puts a first-order lag on each rotor's thrust
(``u_dot = (u_cmd - u) / tau``) between the rotor limits and the plant
(:mod:`drake_ca.systems.plant`); 0, the default, is the paper's instant rotors.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from drake_ca.core.errors import InputError, check_finite, check_range

NUM_ROTORS = 4
"""Rotors of the quadcopter (inputs of Drake's QuadrotorPlant)."""


VEHICLE_FIELDS_OMITTED_AT_DEFAULT = {"motor_time_constant_s": 0.0, "principal_inertia_kg_m2": None}
"""The :class:`VehicleConfig` fields added after training runs were committed: a configuration
document (:func:`config_document`) leaves each out while it holds its default, so the provenance
of every run of the paper's vehicle is the same document as before they existed (and so is the
vehicle's ``repr``)."""


_NO_DEFAULT = object()


@dataclass(frozen=True, kw_only=True, repr=False)
class VehicleConfig:
    """The quadcopter (paper, UAV specifications table).

    Its ``repr`` is the dataclass one without the fields of
    :data:`VEHICLE_FIELDS_OMITTED_AT_DEFAULT` that hold their defaults: the repr is part of
    recorded hashes (the flat veto's, :meth:`drake_ca.flyability.spec.FlyabilitySpec.sha256`), which
    stay those of the committed runs.
    """

    mass_kg: float = 1.0
    """Total mass."""
    diameter_m: float = 0.71
    """Rotor centre to rotor centre, across the airframe."""
    cruise_speed_m_s: float = 16.67
    """Initial (cruise) speed of both UAVs."""
    thrust_to_weight: float = 8.0
    """Total thrust limit as a multiple of weight (per rotor 0 ... 2 m g)."""
    gravity_m_s2: float = 9.81
    """Gravity, as in Drake's QuadrotorPlant."""
    hub_mass_kg: float = 0.6
    """Mass of the central hub in the inertia derivation (the rest is 4 motors)."""
    hub_radius_m: float = 0.1
    """Radius of the hub, modelled as a solid sphere, in the inertia derivation."""
    yaw_moment_coefficient_m: float = 0.0245
    """Drake's kM (rotor drag torque per newton of thrust): Drake's default, stated."""
    motor_time_constant_s: float = 0.0
    """First-order rotor thrust lag, in [0, 1] s; 0: instant rotors (the paper's plant)."""
    principal_inertia_kg_m2: tuple[float, float, float] | None = None
    """Principal moments (Ixx, Iyy, Izz) as published; None: the hub-and-motors split."""

    def __post_init__(self) -> None:
        for name in ("mass_kg", "diameter_m", "cruise_speed_m_s", "gravity_m_s2", "hub_radius_m"):
            check_range(name, getattr(self, name), 0.0, math.inf, low_open=True)
        check_finite("thrust_to_weight", self.thrust_to_weight)
        if not self.thrust_to_weight > 1.0:
            raise InputError(f"thrust_to_weight={self.thrust_to_weight:g} is outside the allowed range "
                             "(1, inf): a vehicle whose total thrust is at most its weight cannot hover")
        check_finite("yaw_moment_coefficient_m", self.yaw_moment_coefficient_m)
        check_range("motor_time_constant_s", self.motor_time_constant_s, 0.0, 1.0)
        if self.principal_inertia_kg_m2 is None:
            check_range("hub_mass_kg", self.hub_mass_kg, 0.0, self.mass_kg, high_open=True)
        else:
            object.__setattr__(self, "principal_inertia_kg_m2",
                               checked_principal_inertia(self.principal_inertia_kg_m2))

    def __repr__(self) -> str:
        shown = [f"{f.name}={getattr(self, f.name)!r}" for f in fields(self)
                 if VEHICLE_FIELDS_OMITTED_AT_DEFAULT.get(f.name, _NO_DEFAULT) != getattr(self, f.name)]
        return f"{type(self).__qualname__}({', '.join(shown)})"

    @property
    def arm_length_m(self) -> float:
        """Centre to rotor centre (half the diameter): Drake's L."""
        return 0.5 * self.diameter_m

    @property
    def motor_mass_kg(self) -> float:
        """Mass of one motor (point mass at a rotor centre)."""
        return (self.mass_kg - self.hub_mass_kg) / NUM_ROTORS

    @property
    def max_rotor_thrust_n(self) -> float:
        """Per-rotor thrust limit: thrust_to_weight * m g / 4 (2 m g for the paper)."""
        return self.thrust_to_weight * self.mass_kg * self.gravity_m_s2 / NUM_ROTORS

    @property
    def inertia_kg_m2(self) -> np.ndarray:
        """Diagonal inertia matrix: the published moments, else the mass split documented in the
        module docstring."""
        if self.principal_inertia_kg_m2 is not None:
            return np.diag(np.array(self.principal_inertia_kg_m2, dtype=float))
        hub = 0.4 * self.hub_mass_kg * self.hub_radius_m**2
        arm = self.motor_mass_kg * self.arm_length_m**2
        return np.diag([hub + 2.0 * arm, hub + 2.0 * arm, hub + 4.0 * arm])

    @property
    def collision_distance_m(self) -> float:
        """d_col = 2 x diameter (1.42 m for the paper)."""
        return 2.0 * self.diameter_m


def pair_collision_distance_m(a: VehicleConfig, b: VehicleConfig) -> float:
    """d_col of an encounter between vehicles ``a`` and ``b``: the sum of their diameters.

    The paper's d_col = 2 x diameter is a twin pair's. Read as each UAV keeping a sphere of one
    diameter about itself (its half of the twin d_col: half a diameter of airframe and as much
    again of margin), two spheres touch at d_col_a / 2 + d_col_b / 2 = D_a + D_b. For twins it is
    the vehicle's own d_col, bit for bit (halving a doubled float is exact); a small UAV meeting
    a large one needs more than its own d_col and less than the large one's.
    """
    return 0.5 * (a.collision_distance_m + b.collision_distance_m)


def checked_principal_inertia(value, name: str = "principal_inertia_kg_m2") -> tuple[float, float, float]:
    """Three principal moments in (0, inf), each at most the sum of the other two (a rigid body's;
    Drake's ``RotationalInertia`` refuses others), as a tuple of floats; else one-line InputError."""
    try:
        moments = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise InputError(f"{name}={value!r} is not three numbers (Ixx, Iyy, Izz)") from None
    if len(moments) != 3:
        raise InputError(f"{name} has {len(moments)} values; three (Ixx, Iyy, Izz) are required")
    check_range(name, moments, 0.0, math.inf, low_open=True)
    # a relative 1e-9 allows a rounded planar (Izz = Ixx + Iyy) body
    for i in range(3):
        if moments[i] > (sum(moments) - moments[i]) * (1.0 + 1e-9):
            raise InputError(f"{name}={list(moments)} is not a rigid body's: each principal moment "
                             "must be at most the sum of the other two")
    return moments


def config_document(config) -> dict:
    """``dataclasses.asdict(config)`` of an encounter configuration, without the vehicle fields
    of :data:`VEHICLE_FIELDS_OMITTED_AT_DEFAULT` that hold their defaults, nor ``peer_diameter_m``
    or ``speed_order_ratio`` at 0 (a twin: training plans against one; training provenance)."""
    doc = asdict(config)
    for name in ("peer_diameter_m", "speed_order_ratio"):  # off: a twin's training provenance
        if doc.get(name) == 0.0:
            del doc[name]
    vehicle = doc.get("vehicle")
    if isinstance(vehicle, dict):
        for name, default in VEHICLE_FIELDS_OMITTED_AT_DEFAULT.items():
            if name in vehicle and vehicle[name] == default:
                del vehicle[name]
            elif isinstance(vehicle.get(name), tuple):
                vehicle[name] = list(vehicle[name])
    return doc


STRATEGIES = ("sc", "dc", "sc+dc", "vc")
"""Strategy names; index 0 is speed change, 1 direction change, 2 both together (the
``sc+dc`` maneuver family, docs/model.md "Combined maneuver"), 3 vertical change (the ``vc``
family, docs/vertical.md)."""
MANEUVER_FAMILIES = ("sc/dc", "sc+dc", "vc")
"""``sc/dc``: the paper's choice of one strategy; ``sc+dc``: speed and heading change together;
``vc``: an altitude change (geometric model only; :class:`VerticalEncounterConfig`)."""
VERTICAL_ROLES = ("climb/descend", "climb/level", "level/descend")
"""Vertical roles, reference UAV / the other (docs/vertical.md, "Roles")."""
VERTICAL_ROLE_RULES = ("reference", "course")
"""Who takes the reference role of a vertical plan: ``reference`` (the SC rule: the UAV that
sees the other on its left), ``course`` (the UAV with the larger world course angle, except
near-parallel; docs/vertical.md, "Roles under noise")."""
SPEED_ORDER_RATIO_RANGE = (1.0, 100.0)
"""``VerticalEncounterConfig.speed_order_ratio``'s range when set, (low, high] (0: off)."""
VERTICAL_PROFILES = ("bump", "step")
"""Vertical plan shapes: ``bump`` (the min-snap bump of SC and DC), ``step`` (a collective-thrust
step held through the closest approach, then braking and a slow min-snap return)."""


@dataclass(frozen=True, kw_only=True)
class EncounterConfig:
    """Encounter, detection and maneuver timing quantities (docs/model.md)."""

    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    reaction_time_s: float = 0.1
    """t2 - t1: straight flight between decision and maneuver start."""
    horizon_s: float = 10.0
    """t_H: collision prediction looks this far ahead."""
    r_max_m: float = 200.0
    """Largest detection range searched."""
    penalty_range_m: float = 400.0
    """r* reported when no range up to r_max works (2 r_max)."""
    max_speed_change_m_s: float = 5.0
    """Upper limit of the SC magnitude dV."""
    max_heading_change_deg: float = 30.0
    """Upper limit of the DC magnitude phi."""
    timing: str = "default"
    """"default": t3 = closest approach of the original paths; "paper": t3 = t_col."""
    position_bound_m: float = 200.0
    """Network input scaling: relative position components are divided by this."""
    velocity_bound_m_s: float = 40.0
    """Network input scaling: relative velocity components are divided by this."""
    separation_margin_m: float = 0.1
    """Planning margin: r* needs a planned d_min >= d_col + this. Drake's flown separation
    fell up to 0.046 m short of the planned one at r* with no margin (docs/model.md)."""
    maneuver_family: str = "sc/dc"
    """``"sc/dc"``: the network output s picks SC (s <= 0.5) or DC; ``"sc+dc"``: both
    magnitudes act together and s picks the turn side (s > 0.5 left, else right)."""
    peer_diameter_m: float = field(default=0.0, repr=False)
    """The peer's airframe diameter the UAV plans against (0: a twin, its own): d_col, and with it
    the conflict and planned separations, is then the pair's (:func:`pair_collision_distance_m`).
    Left out of the repr: the committed flyability veto's hash is taken of its configuration's repr
    (a twin's), and it is compared as any field."""

    def __post_init__(self) -> None:
        check_range("peer_diameter_m", self.peer_diameter_m, 0.0, 100.0)
        check_range("reaction_time_s", self.reaction_time_s, 0.0, math.inf, low_open=True)
        check_range("horizon_s", self.horizon_s, 0.0, math.inf, low_open=True)
        check_range("r_max_m", self.r_max_m, self.collision_distance_m, math.inf, low_open=True)
        check_range("penalty_range_m", self.penalty_range_m, self.r_max_m, math.inf)
        check_range("max_speed_change_m_s", self.max_speed_change_m_s, 0.0, math.inf, low_open=True)
        check_range("max_heading_change_deg", self.max_heading_change_deg, 0.0, 89.0, low_open=True)
        check_range("position_bound_m", self.position_bound_m, 0.0, math.inf, low_open=True)
        check_range("velocity_bound_m_s", self.velocity_bound_m_s, 0.0, math.inf, low_open=True)
        check_range("separation_margin_m", self.separation_margin_m, 0.0, self.r_max_m)
        if self.maneuver_family not in MANEUVER_FAMILIES:
            raise ValueError(f"maneuver_family={self.maneuver_family!r} is not allowed; use one of "
                             f"{', '.join(MANEUVER_FAMILIES)}")
        if self.timing not in ("default", "paper"):
            raise ValueError(f"timing={self.timing!r} is not allowed; use 'default' or 'paper'")

    @property
    def collision_distance_m(self) -> float:
        """d_col of the vehicle against a twin, or against a peer of ``peer_diameter_m`` the pair's
        (the mean of the two airframes' d_col)."""
        if not self.peer_diameter_m:
            return self.vehicle.collision_distance_m
        return 0.5 * (self.vehicle.collision_distance_m + 2.0 * self.peer_diameter_m)

    @property
    def conflict_distance_m(self) -> float:
        """Predicted miss below which a UAV decides: d_col (the vertical family adds its
        conflict_margin_m)."""
        return self.collision_distance_m

    @property
    def required_separation_m(self) -> float:
        """Planned d_min that r* requires: d_col + separation_margin_m."""
        return self.collision_distance_m + self.separation_margin_m

    @property
    def horizon_at_conflict_entry(self) -> bool:
        """The collision prediction's horizon counts to the predicted entry within the conflict
        distance (the vertical family), not to the closest approach (the paper's)."""
        return False

    @property
    def speed_m_s(self) -> float:
        """Cruise speed of the vehicle."""
        return self.vehicle.cruise_speed_m_s

    @property
    def r_min_m(self) -> float:
        """Smallest detection range searched: d_col."""
        return self.collision_distance_m


@dataclass(frozen=True, kw_only=True)
class VerticalEncounterConfig(EncounterConfig):
    """An :class:`EncounterConfig` with the settings of the vertical strategy (docs/vertical.md).

    A subclass rather than new fields of :class:`EncounterConfig`: the training provenance
    records every field of the encounter configuration, so new fields there would change the
    files of every training run even when unused. The defaults are the committed model's
    (``training/models/agent_best.json``'s ``maneuver`` section; ``tests/core/test_vertical.py``
    holds them equal): the step profile, a +-8 m band, the course rule (the reference rule below
    2 deg of course difference) and a 0.5 m conflict margin.
    """

    maneuver_family: str = "vc"
    altitude_band_m: float = 8.0
    """Half-width of the altitude band around the cruise altitude (m). The vertical magnitude
    is the largest altitude change of a UAV's plan, in [0, altitude_band_m], so no vertical
    plan leaves the band."""
    vertical_roles: str = "climb/descend"
    """Reference UAV / other: ``climb/descend`` (the default), ``climb/level``,
    ``level/descend``."""
    push_fraction: float = 1.0
    """The vertical plan passes its offset waypoint at t2 + push_fraction x tau (1: at t3, the
    paper's timing; below 1: early, and it keeps climbing through the closest approach)."""
    return_factor: float = 1.0
    """Each of the vertical plan's last two segments lasts return_factor x tau (1: the paper's
    timing; above 1: a slower return)."""
    vertical_profile: str = "step"
    """``bump``: the min-snap bump (push_fraction and return_factor apply); ``step``: constant
    push acceleration from t2 through t3, braking, then a min-snap return (docs/vertical.md)."""
    max_push_g: float = 5.0
    """``step``: largest push acceleration of the climbing UAV, in g (the magnitude's range)."""
    descent_push_g: float = 0.9
    """``step``: largest push acceleration of the descending UAV, in g (free fall is 1 g)."""
    brake_ratio: float = 6.0
    """``step``: push acceleration / braking acceleration (the climber brakes by cutting thrust,
    bounded by free fall, so its push is at most brake_ratio g)."""
    hold_factor: float = 0.5
    """``step``: the offset is held until hold_factor x tau after t3 (or after braking ends)."""
    role_rule: str = "course"
    """Who climbs: ``reference`` (the SC reference rule) or ``course`` (the larger world course
    angle in [0, 360) deg; the reference rule when the courses differ by less than
    course_rule_min_deg)."""
    course_rule_min_deg: float = 2.0
    """``course``: below this difference of the two courses (deg) the reference rule decides."""
    speed_order_ratio: float = field(default=0.0, repr=False)
    """0: off. Above 1: when one UAV's horizontal speed is at least this many times the other's,
    the faster takes the reference role (climbs) before ``role_rule`` is asked; a slow peer's
    course is the noisiest thing a UAV reads of it (docs/vehicles.md, "The speed order")."""
    conflict_margin_m: float = 0.5
    """A UAV decides when its predicted miss is below d_col + this: a noisy view of a miss just
    below d_col must not read as no conflict (docs/safety.md)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_range("altitude_band_m", self.altitude_band_m, 0.0, math.inf, low_open=True)
        check_range("push_fraction", self.push_fraction, 0.0, 1.0, low_open=True)
        check_range("return_factor", self.return_factor, 1.0, 10.0)
        check_range("max_push_g", self.max_push_g, 0.0, 20.0, low_open=True)
        check_range("descent_push_g", self.descent_push_g, 0.0, 1.0, low_open=True)
        check_range("brake_ratio", self.brake_ratio, 1.0, 20.0)
        check_range("hold_factor", self.hold_factor, 0.0, 10.0, low_open=True)
        check_range("course_rule_min_deg", self.course_rule_min_deg, 0.0, 90.0)
        if self.speed_order_ratio != 0.0:
            check_range("speed_order_ratio", self.speed_order_ratio, *SPEED_ORDER_RATIO_RANGE, low_open=True)
        check_range("conflict_margin_m", self.conflict_margin_m, 0.0, 10.0)
        if self.role_rule not in VERTICAL_ROLE_RULES:
            raise ValueError(f"role_rule={self.role_rule!r} is not allowed; use one of "
                             f"{', '.join(VERTICAL_ROLE_RULES)}")
        if self.vertical_profile not in VERTICAL_PROFILES:
            raise ValueError(f"vertical_profile={self.vertical_profile!r} is not allowed; use one of "
                             f"{', '.join(VERTICAL_PROFILES)}")
        if self.vertical_roles not in VERTICAL_ROLES:
            raise ValueError(f"vertical_roles={self.vertical_roles!r} is not allowed; use one of "
                             f"{', '.join(VERTICAL_ROLES)}")

    @property
    def horizon_at_conflict_entry(self) -> bool:
        """True: near parallel the UAVs are within the conflict distance long before the closest
        approach (docs/safety.md, "Near parallel")."""
        return True

    @property
    def conflict_distance_m(self) -> float:
        """d_col + conflict_margin_m."""
        return self.collision_distance_m + self.conflict_margin_m

    @property
    def magnitude_bound(self) -> float:
        """Upper end of the vertical magnitude: altitude_band_m (m, ``bump``) or max_push_g
        (g, ``step``)."""
        return self.altitude_band_m if self.vertical_profile == "bump" else self.max_push_g

    @property
    def paper_timing(self) -> bool:
        """True when the vertical plan has the paper's segments (t_r, tau, tau, tau)."""
        return self.vertical_profile == "bump" and self.push_fraction == 1.0 and self.return_factor == 1.0


def as_vertical_config(config: EncounterConfig) -> VerticalEncounterConfig:
    """``config`` itself when it has the vertical settings, else it with the default ones."""
    if isinstance(config, VerticalEncounterConfig):
        return config
    return VerticalEncounterConfig(**{f.name: getattr(config, f.name) for f in fields(EncounterConfig)})


TRAINING_ANGLES_DEG = np.arange(5.0, 180.0 + 1e-9, 5.0)
"""The 36 training approach angles (5, 10, ..., 180 deg)."""
TEST_ANGLES_DEG = np.arange(1.0, 180.0 + 1e-9, 1.0)
"""The 180 test approach angles (1, 2, ..., 180 deg)."""
