"""The typed contract between the campaign driver and its workers (docs/campaign.md).

* :class:`CampaignSettings`: what every encounter of one task shares (the driver's settings).
* :class:`EncounterSpec`: one sampled encounter, as the sampler draws it: the geometry, the
  case's sensor distribution and each UAV's drawn observation model.
* :class:`EncounterOutcome`: what flying it measured (:mod:`drake_ca.sim.campaign`).

A result row is a spec's columns (its sensor distribution, and its observation models reduced
to their seeds, estimator and monitor settings) followed by its outcome's. :data:`RESULT_COLUMNS`
is the Parquet schema, stated once in its order: a new column goes at its end (the files of a
campaign folder then keep one schema), and :func:`result_row` refuses a row with a missing or
unknown column (no silent None or NaN).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

from drake_ca.core.config import EncounterConfig
from drake_ca.core.errors import check_number, check_range
from drake_ca.core.orca_rule import OrcaConfig
from drake_ca.core.sensing import ObservationModel, SensorDistribution, check_setting
from drake_ca.sim.flight import DEFAULT_ACCURACY, SENSOR_PERIOD_S
from drake_ca.systems.uav import DEFAULT_CONTROLLER, check_controller

POLICIES = ("model", "orca", "offline", "none")
"""What a campaign case flies: the network, the per-angle offline optimum, ORCA, no avoidance."""
PEERS = ("cooperative", "straight", "orca")
"""What the other UAV does."""
DEFAULT_LEAD_S = 1.0
"""Nominal flight before the separation reaches the detection range."""
FLIGHT_BOUNDS = {"lead_time_s": (0.3, 10.0), "accuracy": (0.0, 0.1), "max_time_to_closest_s": (1.0, 3600.0),
                 "monitor_watch_s": (0.0, 3600.0)}
"""The allowed range of each flight setting of a task (``accuracy`` excludes 0); the sensor
period's is :data:`drake_ca.core.sensing.BOUNDS`'s."""


def check_flight_setting(name: str, value, *, where: str = "") -> float:
    """``value`` if it is inside the bound of the flight setting ``name`` (:data:`FLIGHT_BOUNDS`,
    or the sensor period's), else a one-line ValueError naming ``where`` + ``name``."""
    if name == "sensor_period_s":
        return check_setting(name, value, where=where)
    lo, hi = FLIGHT_BOUNDS[name]
    return check_number(f"{where}{name}", value, lo, hi, low_open=name == "accuracy")


@dataclass(frozen=True)
class ModelPolicy:
    """The ``"model"`` policy as the driver read it from its file: the batch policy and the
    encounter configuration it decides in (the file's input scaling)."""

    policy: object
    config: EncounterConfig


@dataclass(frozen=True, kw_only=True)
class CampaignSettings:
    """The settings every encounter of a task shares."""

    policy: str
    config: EncounterConfig = EncounterConfig()  # noqa: RUF009 (frozen)
    controller: str = DEFAULT_CONTROLLER
    model_path: str | None = None
    """Network JSON of the ``"model"`` policy (the worker's cache key; the file is read, once per
    process, only when ``model`` is not given)."""
    model: ModelPolicy | None = None
    """The ``"model"`` policy, read by the driver: a worker then reads no file."""
    orca: OrcaConfig = OrcaConfig()  # noqa: RUF009 (frozen)
    lead_time_s: float = DEFAULT_LEAD_S
    sensor_period_s: float = SENSOR_PERIOD_S
    accuracy: float = DEFAULT_ACCURACY
    max_time_to_closest_s: float | None = None
    """A flight starts ``lead_time_s`` before the range crossing unless the nominal closest
    approach is more than this after it (the campaign file's setting; None: the encounter's
    horizon + 0.5 s)."""
    monitor_watch_s: float = 1.0
    """With a monitor, reports go on at most this long past the nominal closest approach, and
    end sooner when every monitor is done (near parallel the UAVs stay close long after it)."""
    vehicle_models: tuple = ()
    """``((preset name, ModelPolicy), ...)``: each preset's own model, read by the driver, for the
    specs that name their vehicles (``EncounterSpec.vehicle_a`` / ``vehicle_b``)."""

    def __post_init__(self) -> None:
        if self.policy not in POLICIES:
            raise ValueError(f"policy={self.policy!r} is not allowed; use one of {POLICIES}")
        check_controller(self.controller)
        if self.policy == "model" and not self.model_path:
            raise ValueError("model_path is required for policy='model'")
        if self.model is not None and not isinstance(self.model, ModelPolicy):
            raise ValueError(f"model={self.model!r} must be a ModelPolicy or None")
        for name in ("lead_time_s", "sensor_period_s", "accuracy", "max_time_to_closest_s", "monitor_watch_s"):
            if getattr(self, name) is not None:
                check_flight_setting(name, getattr(self, name))
        for entry in self.vehicle_models:
            if not (isinstance(entry, tuple) and len(entry) == 2 and isinstance(entry[1], ModelPolicy)):
                raise ValueError(f"vehicle_models entry {entry!r} must be (preset name, ModelPolicy)")

    def vehicle_model(self, name: str) -> ModelPolicy:
        """Preset ``name``'s model (ValueError if the driver did not read it)."""
        for key, model in self.vehicle_models:
            if key == name:
                return model
        raise ValueError(f"vehicle {name!r} has no model in this task's settings")


MONITOR_COLUMNS = ("margin_m", "hold_clear_m", "early_vz_m_s", "confirm_role")
"""The monitor settings with a column ``monitor_<name>`` (NaN, or false, without a monitor)."""


@dataclass(frozen=True, kw_only=True)
class EncounterSpec:
    """One sampled encounter (docs/campaign.md, "Sampler"); its result columns are
    :meth:`columns`."""

    case: str
    sweep: str
    policy: str
    sample: int
    seed: str
    """``"campaign seed:case key:sample"``: what reproduces the draw."""
    angle_deg: float
    weight: float
    """Importance weight (1 without importance sampling)."""
    conflict: bool
    miss_distance_m: float
    miss_side: float
    speed_a_m_s: float
    speed_b_m_s: float
    peer: str
    sensor: SensorDistribution = SensorDistribution()  # noqa: RUF009 (frozen)
    """The case's sensor (columns by its field names); each UAV's drawn sensor is its observation's."""
    speed_mismatch: bool
    detection: str
    range_multiple: float
    r_star_m: float
    detection_range_m: float
    offline_angle_deg: float = math.nan
    offline_strategy: str | None = None
    offline_magnitude: float = math.nan
    observation_a: ObservationModel = ObservationModel()  # noqa: RUF009 (frozen)
    observation_b: ObservationModel = ObservationModel()  # noqa: RUF009 (frozen)
    """Each UAV's sensor, estimator and monitor (both the same estimator and monitor: the row
    records them once)."""
    world_heading_deg: float = 0.0
    """The whole encounter is turned by this world heading (0: not turned)."""
    world_mirror: bool = False
    """The encounter is reflected about the world x-axis (y -> -y) before the world heading's turn."""
    coordination: str = "observed"
    """How the roles are agreed: ``observed`` or ``broadcast_id`` (docs/protocol.md)."""
    hedge_push_g: float = 0.0
    """0: the split; > 0: the hedge protocol's level (g)."""
    sensor_range_m: float = 0.0
    """The sensor's own range (0: the detection range)."""
    middle_push_g: float = 0.0
    """The hedge's middle level (0: two levels)."""
    climb_band_m: float = 0.0
    """The hedge's band above the cruise altitude (0: the model's)."""
    peer_controller: str = ""
    """A straight or ORCA peer's tracking controller (empty: the case's)."""
    vehicle_a: str = ""
    """UAV A's preset, flying its own model (empty: the campaign model's vehicle, as every UAV)."""
    vehicle_b: str = ""
    """UAV B's preset (empty with ``vehicle_a`` only)."""
    collision_distance_m: float = math.nan
    """The pair's d_col (both airframes; NaN: the campaign configuration's)."""
    peer_diameter_a_m: float = 0.0
    """The peer airframe UAV A plans against (its configuration's ``peer_diameter_m``; 0: a twin)."""
    peer_diameter_b_m: float = 0.0
    """The peer airframe UAV B plans against."""
    vehicle_range: str = ""
    """With vehicles and R_req detection, the tables the range came from (empty otherwise)."""
    vehicle_sensor: bool = False
    """Each UAV sensed with its own preset's noise (its observation's sensor), not the case's."""
    speed_order_ratio: float = 0.0
    """Both vehicles' models' ``speed_order_ratio`` (0: their own role rule alone)."""
    alert_reports: int = 1
    """Both UAVs' ``ProtocolConfig.alert_reports`` (their observations hold it; 1: the first check in range)."""

    def __post_init__(self) -> None:
        check_range("world_heading_deg", self.world_heading_deg, 0.0, 360.0, high_open=True)
        if bool(self.vehicle_a) != bool(self.vehicle_b):
            raise ValueError(f"vehicle_a={self.vehicle_a!r}, vehicle_b={self.vehicle_b!r}: give both or neither")
        if self.policy not in POLICIES:
            raise ValueError(f"policy={self.policy!r} is not allowed; use one of {POLICIES}")
        if self.peer not in PEERS:
            raise ValueError(f"peer={self.peer!r} is not allowed; use one of {PEERS}")
        if self.peer_controller:
            check_controller(self.peer_controller)
        if not isinstance(self.sensor, SensorDistribution):
            raise ValueError("sensor must be a SensorDistribution")
        for key in ("a", "b"):
            if not isinstance(getattr(self, f"observation_{key}"), ObservationModel):
                raise ValueError(f"observation_{key} must be an ObservationModel")
        a, b = self.observation_a, self.observation_b
        if (a.estimator, a.monitor) != (b.estimator, b.monitor):
            raise ValueError("observation_a and observation_b must have the same estimator and monitor")

    @property
    def estimator(self) -> str:
        """Both UAVs' estimator."""
        return self.observation_a.estimator

    @property
    def monitor(self) -> bool:
        """Both UAVs run the monitor."""
        return self.observation_a.monitor is not None

    def columns(self) -> dict:
        """The spec's result columns."""
        out = {f.name: getattr(self, f.name) for f in fields(self)
               if f.name not in ("sensor", "observation_a", "observation_b")}
        out.update(asdict(self.sensor))
        out["estimator"] = self.estimator
        out["obs_seed_a"] = int(self.observation_a.sensor.seed)
        out["obs_seed_b"] = int(self.observation_b.sensor.seed)
        monitor = self.observation_a.monitor
        out["monitor"] = monitor is not None
        for name in MONITOR_COLUMNS:
            off = False if name == "confirm_role" else math.nan
            out[f"monitor_{name}"] = off if monitor is None else getattr(monitor, name)
        return out


@dataclass(frozen=True, kw_only=True)
class UavDecision:
    """What one UAV decided (columns ``{name}_a`` / ``{name}_b``)."""

    decided: bool = False
    time_s: float = math.nan
    active: bool = False
    strategy: str | None = None
    magnitude: float = math.nan
    role: int = 0
    """+1 speeds up first, -1 slows down, 0 DC (or no decision)."""
    is_reference: bool | None = None
    t5_s: float = math.nan
    monitor_actions: int = 0
    """Escape maneuvers the UAV's monitor commanded (0 without the monitor)."""

    @classmethod
    def of(cls, record, *, monitor_actions: int = 0) -> UavDecision:
        """From a :class:`drake_ca.systems.decision.DecisionRecord` (None: no decision)."""
        if record is None:
            return cls(monitor_actions=int(monitor_actions))
        return cls(decided=True, monitor_actions=int(monitor_actions), time_s=float(record.time_s), active=bool(record.active),
                   strategy=record.strategy, magnitude=float(record.magnitude),
                   role=int(record.role), is_reference=bool(record.is_reference),
                   t5_s=float(record.breaks_s[-1]) if record.breaks_s else math.nan)

    def coherent_with(self, other: UavDecision) -> bool:
        """Both decided, same strategy and activity, and: SC, complementary reference roles
        and roles {+1, -1}; DC, complementary reference roles and both role 0; ``vc``, different
        vertical roles (who climbs is the vertical role rule's, e.g. the course rule, so
        ``is_reference``, the SC reference rule's, is not compared)."""
        if not (self.decided and other.decided):
            return False
        if self.strategy == "vc" and other.strategy == "vc":
            return self.active == other.active and self.role != other.role
        if self.is_reference == other.is_reference or self.strategy != other.strategy:
            return False
        if self.active != other.active:
            return False
        if self.strategy == "sc":
            return {self.role, other.role} == {1, -1}
        return self.role == other.role == 0


@dataclass(frozen=True, kw_only=True)
class EncounterOutcome:
    """What flying one spec measured (:func:`drake_ca.sim.flight.fly`'s definitions)."""

    a: UavDecision
    b: UavDecision
    coherent: bool | None
    """Coherent decisions (None unless both UAVs decide by the same policy)."""
    maneuvered: bool | None
    """Either UAV maneuvered (None for ORCA and no avoidance)."""
    min_separation_m: float
    t_closest_s: float
    collided: bool
    max_tracking_error_a_m: float
    max_tracking_error_b_m: float
    sim_time_s: float
    controller: str
    """The tracking controller that flew."""
    wall_time_s: float
    worker_pid: int
    altitude_band_m: float = math.nan
    """The ``vc`` family's altitude band (NaN for the lateral families)."""
    max_altitude_excursion_m: float = 0.0
    """The largest |z - cruise altitude| of either UAV (0 when not flown)."""

    def columns(self) -> dict:
        out = {}
        for key in ("a", "b"):
            for name, value in asdict(getattr(self, key)).items():
                out[f"{name}_{key}"] = value
        out.update({f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("a", "b")})
        return out


@dataclass(frozen=True, kw_only=True)
class CampaignTask:
    """One chunk of encounters, as the driver hands it to a worker."""

    settings: CampaignSettings
    specs: tuple
    """:class:`EncounterSpec` s of the chunk, each with ``policy == settings.policy``."""

    def __post_init__(self) -> None:
        for spec in self.specs:
            if not isinstance(spec, EncounterSpec) or spec.policy != self.settings.policy:
                raise ValueError(f"task specs must be EncounterSpecs of policy "
                                 f"{self.settings.policy!r}")


def _schema(text: str) -> dict:
    types = {"str": "string", "float": "float64", "int": "int64", "bool": "bool"}
    return {name: types[kind] for name, kind in (token.split(":") for token in text.split())}


RESULT_COLUMNS = _schema("""
    case:str sweep:str policy:str sample:int seed:str angle_deg:float weight:float conflict:bool
    miss_distance_m:float miss_side:float speed_a_m_s:float speed_b_m_s:float peer:str
    position_noise_std_m:float velocity_noise_std_m_s:float latency_s:float position_bias_std_m:float
    velocity_bias_std_m_s:float dropout_probability:float estimator:str speed_mismatch:bool detection:str
    range_multiple:float r_star_m:float detection_range_m:float offline_angle_deg:float
    offline_strategy:str offline_magnitude:float obs_seed_a:int obs_seed_b:int
    decided_a:bool time_s_a:float active_a:bool strategy_a:str magnitude_a:float role_a:int
    is_reference_a:bool t5_s_a:float
    decided_b:bool time_s_b:float active_b:bool strategy_b:str magnitude_b:float role_b:int
    is_reference_b:bool t5_s_b:float
    coherent:bool maneuvered:bool min_separation_m:float t_closest_s:float collided:bool
    max_tracking_error_a_m:float max_tracking_error_b_m:float sim_time_s:float controller:str
    wall_time_s:float worker_pid:int
    world_heading_deg:float monitor:bool monitor_margin_m:float monitor_actions_a:int monitor_actions_b:int
    altitude_band_m:float max_altitude_excursion_m:float monitor_hold_clear_m:float
    monitor_early_vz_m_s:float monitor_confirm_role:bool world_mirror:bool
    coordination:str hedge_push_g:float sensor_range_m:float middle_push_g:float climb_band_m:float
    peer_controller:str vehicle_a:str vehicle_b:str collision_distance_m:float peer_diameter_a_m:float
    peer_diameter_b_m:float vehicle_range:str vehicle_sensor:bool speed_order_ratio:float
    alert_reports:int
""")
"""Column name -> Arrow type of every result file, in the files' order (the module docstring:
a new column goes at the end)."""
RUN_DEPENDENT = ("wall_time_s", "worker_pid")
"""The only columns that depend on the run, not on the sample."""


def result_row(spec: EncounterSpec, outcome: EncounterOutcome) -> dict:
    """One result row: the spec's columns, then the outcome's."""
    row = spec.columns()
    row.update(outcome.columns())
    check_row(row)
    return {k: row[k] for k in RESULT_COLUMNS}


def check_row(row: dict) -> None:
    """Raise ValueError unless ``row`` has exactly the :data:`RESULT_COLUMNS`."""
    missing = [k for k in RESULT_COLUMNS if k not in row]
    unknown = [k for k in row if k not in RESULT_COLUMNS]
    if missing or unknown:
        raise ValueError(f"result row: missing columns {missing}, unknown columns {unknown}")


__all__ = ["DEFAULT_LEAD_S", "FLIGHT_BOUNDS", "MONITOR_COLUMNS", "PEERS", "POLICIES", "RESULT_COLUMNS", "RUN_DEPENDENT",
           "CampaignSettings", "CampaignTask", "EncounterOutcome", "EncounterSpec", "ModelPolicy", "UavDecision", "check_flight_setting",
           "check_row", "result_row"]
