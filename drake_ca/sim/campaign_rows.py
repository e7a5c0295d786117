"""The typed contract between the campaign driver and its workers (docs/campaign.md).

* :class:`CampaignSettings`: what every encounter of one task shares (the driver's settings).
* :class:`EncounterSpec`: one sampled encounter, as the sampler draws it.
* :class:`EncounterOutcome`: what flying it measured (:mod:`drake_ca.sim.campaign`).

A result row is a spec's columns (its observation models reduced to their seeds) followed by
its outcome's, and :data:`RESULT_COLUMNS`, the Parquet schema, is derived from these dataclasses'
fields, so the code that builds a row and the schema that stores it cannot drift apart.
Fields added after campaigns were committed carry the :data:`APPENDED` metadata flag: their
columns come after every older column (spec, then each UAV's decision, then outcome), so an
older file's columns keep their order.
:func:`result_row` refuses a row with a missing or unknown column (no silent None or NaN).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields

from drake_ca.core.config import EncounterConfig
from drake_ca.core.errors import check_range
from drake_ca.core.orca_rule import OrcaConfig
from drake_ca.core.sensing import ObservationModel, check_setting
from drake_ca.sim.flight import DEFAULT_ACCURACY, SENSOR_PERIOD_S
from drake_ca.systems.uav import DEFAULT_CONTROLLER, check_controller

POLICIES = ("model", "orca", "offline", "none")
"""What a campaign case flies: the network, the per-angle offline optimum, ORCA, no avoidance."""
PEERS = ("cooperative", "straight", "orca")
"""What the other UAV does."""
DEFAULT_LEAD_S = 1.0
"""Nominal flight before the separation reaches the detection range."""
APPENDED = "appended"
"""Field metadata key: the column is placed after every older column (module docstring)."""


def _appended(default, generation: int = 1):
    """A field added after campaigns were committed; ``generation`` orders the additions (a
    later one's columns come after every earlier one's)."""
    return field(default=default, metadata={APPENDED: generation})


@dataclass(frozen=True, kw_only=True)
class CampaignSettings:
    """The settings every encounter of a task shares."""

    policy: str
    config: EncounterConfig = EncounterConfig()  # noqa: RUF009 (frozen)
    controller: str = DEFAULT_CONTROLLER
    model_path: str | None = None
    """Network JSON of the ``"model"`` policy."""
    orca: OrcaConfig = OrcaConfig()  # noqa: RUF009 (frozen)
    lead_time_s: float = DEFAULT_LEAD_S
    sensor_period_s: float = SENSOR_PERIOD_S
    accuracy: float = DEFAULT_ACCURACY
    max_time_to_closest_s: float | None = None
    """:attr:`drake_ca.evaluation.campaign.config.CampaignConfig.max_time_to_closest_s` (None:
    the encounter's horizon + 0.5 s)."""

    def __post_init__(self) -> None:
        if self.policy not in POLICIES:
            raise ValueError(f"policy={self.policy!r} is not allowed; use one of {POLICIES}")
        check_controller(self.controller)
        if self.policy == "model" and not self.model_path:
            raise ValueError("model_path is required for policy='model'")
        check_range("lead_time_s", self.lead_time_s, 0.0, 60.0)
        check_setting("sensor_period_s", self.sensor_period_s)
        check_range("accuracy", self.accuracy, 0.0, 1.0, low_open=True, high_open=True)
        if self.max_time_to_closest_s is not None:
            check_range("max_time_to_closest_s", self.max_time_to_closest_s, 1.0, 3600.0)


@dataclass(frozen=True, kw_only=True)
class EncounterSpec:
    """One sampled encounter (docs/campaign.md, "Sampler"); every field but the observation
    models is a result column."""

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
    position_noise_std_m: float
    velocity_noise_std_m_s: float
    latency_s: float
    position_bias_std_m: float
    velocity_bias_std_m_s: float
    dropout_probability: float
    estimator: str = "none"
    """The peer estimator of both UAVs' observation models (``ObservationModel.estimator``)."""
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
    world_heading_deg: float = _appended(0.0)
    """The whole encounter is turned by this world heading (0: not turned)."""
    monitor: bool = _appended(False)
    """Both UAVs' observation models run the monitor (``ObservationModel.monitor``)."""
    monitor_margin_m: float = _appended(math.nan)
    """The monitor's margin (NaN without the monitor)."""
    monitor_hold_clear_m: float = _appended(math.nan, 2)
    """The monitor's hold distance (NaN without the monitor; 0: off)."""
    monitor_early_vz_m_s: float = _appended(math.nan, 2)
    """The monitor's early-trigger vertical speed (NaN without the monitor; 0: off)."""
    monitor_confirm_role: bool = _appended(False, 2)
    """The monitor confirms the decision's role before its push."""
    world_mirror: bool = _appended(False, 3)
    """The encounter is reflected about the world x-axis (y -> -y) before the world heading's turn."""
    coordination: str = _appended("observed", 4)
    """How the roles are agreed: ``observed`` or ``broadcast_id`` (docs/protocol.md)."""
    hedge_push_g: float = _appended(0.0, 4)
    """0: the split; > 0: the hedge protocol's level (g)."""
    sensor_range_m: float = _appended(0.0, 4)
    """The sensor's own range (0: the detection range)."""

    def __post_init__(self) -> None:
        check_range("world_heading_deg", self.world_heading_deg, 0.0, 360.0, high_open=True)
        if self.policy not in POLICIES:
            raise ValueError(f"policy={self.policy!r} is not allowed; use one of {POLICIES}")
        if self.peer not in PEERS:
            raise ValueError(f"peer={self.peer!r} is not allowed; use one of {PEERS}")
        for key in ("a", "b"):
            obs = getattr(self, f"observation_{key}")
            if not isinstance(obs, ObservationModel):
                raise ValueError(f"observation_{key} must be an ObservationModel")
            if obs.estimator != self.estimator:
                raise ValueError(f"observation_{key}.estimator={obs.estimator!r} must equal "
                                 f"estimator={self.estimator!r}")

    def columns(self) -> dict:
        """The spec's result columns (the observation models by their seeds)."""
        out = {f.name: getattr(self, f.name) for f in fields(self)
               if not f.name.startswith("observation_")}
        out["obs_seed_a"] = int(self.observation_a.sensor.seed)
        out["obs_seed_b"] = int(self.observation_b.sensor.seed)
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
    monitor_actions: int = _appended(0)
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
    altitude_band_m: float = _appended(math.nan)
    """The ``vc`` family's altitude band (NaN for the lateral families)."""
    max_altitude_excursion_m: float = _appended(0.0)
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


_ARROW = {"str": "string", "float": "float64", "int": "int64", "bool": "bool"}


def _columns_of(cls, *, suffix: str = "", skip=(), appended: int = 0) -> dict:
    out = {}
    for f in fields(cls):
        if f.name in skip or int(f.metadata.get(APPENDED, 0)) != appended:
            continue
        base = str(f.type).replace(" | None", "")
        out[f"{f.name}{suffix}"] = _ARROW[base]
    return out


def _result_columns() -> dict:
    cols = {}
    generations = {int(f.metadata.get(APPENDED, 0)) for c in (EncounterSpec, UavDecision, EncounterOutcome)
                   for f in fields(c)}
    for appended in sorted(generations):
        cols.update(_columns_of(EncounterSpec, skip=("observation_a", "observation_b"), appended=appended))
        if not appended:
            cols.update({"obs_seed_a": "int64", "obs_seed_b": "int64"})
        for key in ("a", "b"):
            cols.update(_columns_of(UavDecision, suffix=f"_{key}", appended=appended))
        cols.update(_columns_of(EncounterOutcome, skip=("a", "b"), appended=appended))
    return cols


RESULT_COLUMNS = _result_columns()
"""Column name -> Arrow type of every result file, derived from the dataclasses above."""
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


__all__ = ["APPENDED", "DEFAULT_LEAD_S", "PEERS", "POLICIES", "RESULT_COLUMNS", "RUN_DEPENDENT",
           "CampaignSettings", "CampaignTask", "EncounterOutcome", "EncounterSpec", "UavDecision", "check_row",
           "result_row"]
