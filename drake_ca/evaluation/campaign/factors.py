"""The factors of one campaign case, typed: its sensor, estimator, monitor, peer and detection.

A case's factors are one :class:`Factors`. Its sensing parts are the pipeline's own settings
(:mod:`drake_ca.core.sensing`): the sensor over the case's encounters
(:class:`~drake_ca.core.sensing.SensorDistribution`), the estimator, and the monitor
(:class:`~drake_ca.core.sensing.MonitorConfig`; None: decide once). Each quantity is checked by
the class that declares it, with its one bound (:data:`drake_ca.core.sensing.BOUNDS`), so the
campaign accepts exactly what the pipeline flies.

A campaign file names the factors flat (``[nominal]``, a sweep's ``set`` and ``vary``;
:data:`FACTOR_NAMES`): the sensor's fields by their own names, ``estimator``, ``monitor = true |
false`` and every monitor setting as ``monitor_<field>`` (``monitor_margin_m``, ...), then the
campaign's own factors below. :meth:`Factors.flat` and :func:`factors_from_flat` are the two
directions; case names and the config digest use the flat names. A monitor setting away from its
default needs ``monitor = true``. A new monitor or sensor setting declared in
:mod:`drake_ca.core.sensing` is a campaign factor with no edit here.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from drake_ca.core.config import SPEED_ORDER_RATIO_RANGE
from drake_ca.core.errors import InputError, check_choice, check_number
from drake_ca.core.estimation import ESTIMATORS
from drake_ca.core.sensing import (
    COORDINATION,
    MonitorConfig,
    ProtocolConfig,
    SensorDistribution,
    check_setting,
)
from drake_ca.core.vehicles import PRESETS
from drake_ca.evaluation.mixed_pairs import SHARED_RANGE_RULES
from drake_ca.sim.campaign_rows import PEERS
from drake_ca.systems.uav import CONTROLLERS

VEHICLE_CHOICES = ("", "mixed", *PRESETS)
"""A case's ``vehicle_a`` / ``vehicle_b``: none (the campaign model's), a draw over the presets,
or a preset."""
VEHICLE_RANGES = SHARED_RANGE_RULES
"""The range rules a case with vehicles may detect at (one range for both UAVs)."""
DETECTION_MODES = ("multiple", "fixed", "r_req")
"""Detection range: a multiple of the model's r*(theta), a fixed range, or the model file's
R_req (its ``required_range`` section: time to go x the sampled closing speed)."""
MONITOR_PREFIX = "monitor_"
"""A monitor setting's flat name is this + its :class:`MonitorConfig` field name."""
SENSOR_NAMES = tuple(f.name for f in fields(SensorDistribution))
"""The flat names of the sensor's settings (its :class:`SensorDistribution` fields)."""
MONITOR_NAMES = tuple(MONITOR_PREFIX + f.name for f in fields(MonitorConfig))
"""The flat names of the monitor's settings."""
DEFAULT_SENSOR = SensorDistribution(position_noise_std_m=0.1, velocity_noise_std_m_s=0.1, latency_s=0.05)
"""The nominal sensor: sigma_p 0.1 m, sigma_v 0.1 m/s, 50 ms latency, no bias, no dropout."""


@dataclass(frozen=True, kw_only=True)
class Factors:
    """The sensing, vehicle and peer settings of one case (units in the names)."""

    sensor: SensorDistribution = DEFAULT_SENSOR
    """Both UAVs' sensor over the case's encounters (each draws its own biases and noise)."""
    estimator: str = "none"
    """How each UAV turns the peer's reports into its current state
    (:data:`drake_ca.core.estimation.ESTIMATORS`; "none": the latest report as if current)."""
    monitor: MonitorConfig | None = None
    """Both UAVs' monitor (None: decide once; ``ObservationModel.monitor``)."""
    speed_mismatch: bool = False
    """Each UAV's speed uniform over ``sampler.speed_m_s`` (else both fly the cruise speed)."""
    peer: str = "cooperative"
    """The peer: runs the same policy, flies straight, or runs ORCA."""
    detection: str = "multiple"
    """How the detection range is set (:data:`DETECTION_MODES`)."""
    range_multiple: float = 1.0
    """Detection range = this x the model's r*(theta) (``detection = "multiple"``)."""
    range_m: float = 50.0
    """Detection range (``detection = "fixed"``)."""
    r_req_latency_s: float | None = None
    """``detection = "r_req"``: the latency the range adds (time to go - the table's latency +
    this); None: the table's own latency."""
    world_heading: bool = False
    """Turn each sample's encounter by a uniform world heading in [0, 360) deg."""
    world_mirror: bool = False
    """Reflect each sample's encounter about the world x-axis (y -> -y) with probability 1/2,
    before the world heading's turn: the drawn encounters all have B counter-clockwise of A,
    which the course role rule turns into a fixed climber share (docs/campaign.md)."""
    controller: str = ""
    """The tracking controller of this case (``"pd"`` or ``"flatness"``); empty: the
    campaign's ``controller``."""
    coordination: str = "observed"
    """How the roles are agreed (:class:`drake_ca.core.sensing.ProtocolConfig`): ``observed`` or
    ``broadcast_id`` (each UAV broadcasts a random identity from a random phase)."""
    hedge_push_g: float = 0.0
    """0: the split; > 0: the hedge protocol, the lower (bottom) level's first climb (needs the
    monitor; ``detection = "r_req"`` then detects at the model file's any-peer table of the case's
    coordination, whose protocol settings must be the case's)."""
    middle_push_g: float = 0.0
    """The hedge's middle level (0: two levels; > 0: three, ``observed`` only)."""
    climb_band_m: float = 0.0
    """The hedge's band above the cruise altitude (0: the model's ``altitude_band_m``)."""
    sensor_range_m: float = 0.0
    """The sensor's own range (m); 0: the decision range (each encounter's detection range). Else it
    must be at least every detection range of the case: the monitor watches beyond it."""
    peer_controller: str = ""
    """A straight or ORCA peer's tracking controller (``"pd"`` or ``"flatness"``); empty: the
    case's. An ORCA peer is a UAV of another design: it flies ORCA on the controller that flies it
    best (docs/safety.md, "The hedge protocol")."""
    vehicle_a: str = ""
    """UAV A's vehicle preset (:data:`drake_ca.core.vehicles.PRESETS`), flying that preset's own
    committed model (:func:`drake_ca.evaluation.mixed_pairs.model_path`), or ``"mixed"``: a preset
    drawn per encounter, each equally likely. Empty: the campaign model's vehicle (both UAVs)."""
    vehicle_b: str = ""
    """UAV B's, as ``vehicle_a`` (a straight peer is that preset's airframe flying its line)."""
    vehicle_range: str = "pair_any_peer"
    """With vehicles and ``detection = "r_req"``: which tables set the range
    (:data:`VEHICLE_RANGES`, :data:`drake_ca.evaluation.mixed_pairs.RANGE_RULES`): ``pair`` the
    larger of both twin tables, ``any`` every preset's, ``pair_any_peer`` / ``any_any_peer`` the
    same on the any-peer tables (a straight peer's range). It also sets the peer airframe each UAV
    plans against: the peer's own with ``pair*`` (its class known), the largest preset's with
    ``any*`` (:func:`drake_ca.evaluation.mixed_pairs.assumed_peer_diameter_m`)."""
    vehicle_sensor: bool = False
    """With vehicles: each UAV senses with the noise its own preset's R_req table holds for (its
    position and velocity noise std; the case's latency, biases and dropout), not the case's noise
    (the Crazyflies' tables are for a sensor scaled to their size)."""
    alert_reports: int = 1
    """Both UAVs' :attr:`drake_ca.core.sensing.ProtocolConfig.alert_reports`: the consecutive
    checks that must predict a conflict before a UAV decides (1: the first in range)."""
    speed_order_ratio: float = 0.0
    """With vehicles: both UAVs' ``VerticalEncounterConfig.speed_order_ratio`` (0: their models'
    own role rule alone; above 1: the faster climbs where one is that many times the other's speed,
    docs/vehicles.md, "The speed order")."""

    def __post_init__(self) -> None:
        if not isinstance(self.sensor, SensorDistribution):
            raise InputError(f"sensor={self.sensor!r} must be a SensorDistribution")
        check_choice("estimator", self.estimator, ESTIMATORS)
        if self.monitor is not None and not isinstance(self.monitor, MonitorConfig):
            raise InputError(f"monitor={self.monitor!r} must be a MonitorConfig or None")
        for name in ("speed_mismatch", "world_heading", "world_mirror", "vehicle_sensor"):
            _check_bool(name, getattr(self, name))
        check_choice("peer", self.peer, PEERS)
        check_choice("detection", self.detection, DETECTION_MODES)
        check_number("range_multiple", self.range_multiple, 0.0, 100.0, low_open=True)
        check_number("range_m", self.range_m, 0.0, 10_000.0, low_open=True)
        if self.r_req_latency_s is not None:
            check_setting("r_req_latency_s", self.r_req_latency_s, quantity="latency_s")
        if self.controller:
            check_choice("controller", self.controller, CONTROLLERS)
        if self.peer_controller:
            check_choice("peer_controller", self.peer_controller, CONTROLLERS)
            if self.peer == "cooperative":
                raise InputError(f"peer_controller={self.peer_controller!r} is not allowed; it is only used with "
                                 "peer = straight or orca (a cooperating peer flies the case's controller)")
        check_choice("coordination", self.coordination, COORDINATION)
        check_setting("hedge_push_g", self.hedge_push_g)
        if self.hedge_push_g and self.monitor is None:
            raise InputError(f"hedge_push_g={self.hedge_push_g!r} is not allowed; the hedge needs monitor = true "
                             "(its monitor resolves it)")
        check_number("sensor_range_m", self.sensor_range_m, 0.0, 10_000.0)
        self.protocol(identity=0, id_phase_s=0.0)  # the protocol's own checks
        if self.alert_reports > 1 and self.monitor is None and self.sensor.perfect:
            raise InputError(f"alert_reports={self.alert_reports!r} is not allowed with a perfect sensor and no monitor "
                             "(a witness function checks it, which counts no reports); give alert_reports = 1")
        self._check_vehicles()

    def _check_vehicles(self) -> None:
        for name in ("vehicle_a", "vehicle_b"):
            if getattr(self, name) not in VEHICLE_CHOICES:
                raise InputError(f"{name}={getattr(self, name)!r} is not allowed; use mixed or a preset: "
                                 f"{', '.join(PRESETS)} (empty: the campaign model's vehicle)")
        check_choice("vehicle_range", self.vehicle_range, VEHICLE_RANGES)
        if bool(self.vehicle_a) != bool(self.vehicle_b):
            raise InputError(f"vehicle_a={self.vehicle_a!r}, vehicle_b={self.vehicle_b!r} is not allowed; "
                             "name both vehicles or neither")
        if self.speed_order_ratio != 0.0:
            check_number("speed_order_ratio", self.speed_order_ratio, *SPEED_ORDER_RATIO_RANGE, low_open=True)
        if not self.vehicle_a:
            if self.speed_order_ratio:
                raise InputError(f"speed_order_ratio={self.speed_order_ratio!r} is not allowed without "
                                 "vehicle_a/vehicle_b (it orders the presets' models)")
            if self.vehicle_sensor:
                raise InputError("vehicle_sensor=True is not allowed without vehicle_a/vehicle_b (it takes each "
                                 "preset's own sensor noise)")
            return
        if self.peer not in ("cooperative", "straight"):
            raise InputError(f"peer={self.peer!r} is not allowed with vehicle_a/vehicle_b; use cooperative or straight")
        if self.detection not in ("r_req", "fixed"):
            raise InputError(f"detection={self.detection!r} is not allowed with vehicle_a/vehicle_b; use r_req "
                             "(the pair's tables) or fixed")
        if self.hedge_push_g:
            raise InputError(f"hedge_push_g={self.hedge_push_g!r} is not allowed with vehicle_a/vehicle_b; the "
                             "presets' models fly the split (0)")

    @property
    def vehicles(self) -> bool:
        """The case names its two vehicles (:attr:`vehicle_a`, :attr:`vehicle_b`)."""
        return bool(self.vehicle_a)

    def protocol(self, *, identity: int, id_phase_s: float) -> ProtocolConfig:
        """A UAV's protocol settings in this case (its identity and first Basic ID message drawn)."""
        return ProtocolConfig(hedge_push_g=self.hedge_push_g, middle_push_g=self.middle_push_g,
                              climb_band_m=self.climb_band_m, coordination=self.coordination,
                              identity=identity, id_phase_s=id_phase_s, alert_reports=self.alert_reports)

    def flat(self) -> dict:
        """The factors by their flat names (module docstring), in :data:`FACTOR_NAMES` order."""
        out = {name: getattr(self.sensor, name) for name in SENSOR_NAMES}
        out["estimator"] = self.estimator
        out["monitor"] = self.monitor is not None
        monitor = self.monitor or MonitorConfig()
        out.update({MONITOR_PREFIX + f.name: getattr(monitor, f.name) for f in fields(MonitorConfig)})
        out.update({name: getattr(self, name) for name in OTHER_NAMES})
        return out


OTHER_NAMES = tuple(f.name for f in fields(Factors) if f.name not in ("sensor", "estimator", "monitor"))
"""The flat names of the campaign's own factors (the fields of :class:`Factors` but its sensing)."""
FACTOR_NAMES = (*SENSOR_NAMES, "estimator", "monitor", *MONITOR_NAMES, *OTHER_NAMES)
"""Every flat factor name a campaign file may give (module docstring)."""


def _check_bool(name: str, value) -> None:
    if not isinstance(value, bool):
        raise InputError(f"{name}={value!r} is not allowed; use true or false")


def factors_from_flat(values: dict, where: str, *, base: Factors | None = None) -> Factors:
    """The :class:`Factors` of ``base`` (default: the defaults) with the flat ``values`` applied;
    a bad value is a one-line ValueError ``campaign config: {where}.{name}=...`` naming its range.

    Raises:
        ValueError: an unknown name, a bad value, or a monitor setting away from its default
            without ``monitor = true``.
    """
    for name in values:
        if name not in FACTOR_NAMES:
            raise ValueError(f"campaign config: unknown key {where}.{name}; allowed factors: "
                             f"{', '.join(FACTOR_NAMES)}")
    flat = {**(base or Factors()).flat(), **values}
    try:
        _check_bool("monitor", flat["monitor"])
        monitor = MonitorConfig(**{f.name: flat[MONITOR_PREFIX + f.name] for f in fields(MonitorConfig)})
        if not flat["monitor"]:
            for f in fields(MonitorConfig):
                if getattr(monitor, f.name) != f.default:
                    value = flat[MONITOR_PREFIX + f.name]
                    raise InputError(f"{MONITOR_PREFIX}{f.name}={value!r} is not allowed; the monitor's "
                                     "options need monitor = true")
        sensor = SensorDistribution(**{name: flat[name] for name in SENSOR_NAMES})
        return Factors(sensor=sensor, estimator=flat["estimator"], monitor=monitor if flat["monitor"] else None,
                       **{name: flat[name] for name in OTHER_NAMES})
    except ValueError as exc:
        raise ValueError(f"campaign config: {where}.{str(exc).splitlines()[0]}") from None


__all__ = ["DEFAULT_SENSOR", "DETECTION_MODES", "FACTOR_NAMES", "MONITOR_NAMES", "MONITOR_PREFIX",
           "OTHER_NAMES", "SENSOR_NAMES", "VEHICLE_CHOICES", "VEHICLE_RANGES", "Factors", "factors_from_flat"]
