"""What a UAV senses of its peers and how it watches them: the settings of its pipeline.

One declaration per quantity, with one bound each (:data:`BOUNDS`, checked by
:func:`check_setting`): the Drake pipeline (:class:`SensorConfig`, :class:`MonitorConfig`,
:class:`ObservationModel`), the sensor of a population of encounters
(:class:`SensorDistribution`: the campaign's factors, :mod:`drake_ca.evaluation.campaign.factors`),
R_req's sensor distribution (:class:`drake_ca.core.required_range.SensorModel`), the
``required-range`` options and the coherence and late-recovery measurements all check their
fields here, so a value one accepts the others accept too.

* :class:`SensorConfig`: each report is a peer's position and velocity ``latency_s`` old, plus
  a per-encounter constant bias (the realised 2-vectors ``position_bias_m`` and
  ``velocity_bias_m_s``, drawn by the caller) plus white Gaussian noise of std
  ``position_noise_std_m`` / ``velocity_noise_std_m_s`` per axis, drawn from
  ``default_rng([seed, tick])``; a report is lost with probability ``dropout_probability``
  (drawn from the same generator, after the noise); a sample taken while the true horizontal
  separation exceeds ``max_range_m`` is no report. The own state is measured exactly. For the
  vertical family a report also holds the altitude and climb rate, with the same noise stds
  (drawn after the horizontal noise and the dropout draw); the bias is horizontal only.
* :class:`SensorDistribution`: the same sensor over many encounters, the biases given by their
  stds (:meth:`SensorDistribution.draw` realises one encounter's :class:`SensorConfig`).
* ``estimator`` (:mod:`drake_ca.core.estimation`): how reports become the peer's current state.
* :class:`MonitorConfig` (the vertical family; docs/safety.md, "Monitor"): after the decision,
  keep watching and escape when the predicted separation falls below d_col + ``margin_m``.
  No monitor (``None``) is the paper's decide-once.
* :class:`ProtocolConfig` (the vertical family; docs/protocol.md): how the two roles are flown
  (the ``split``: the upper climbs, the lower descends; or the ``hedge``: the lower first climbs at
  ``hedge_push_g`` and its monitor resolves once the peer's climb rate shows) and how they are
  agreed: ``observed`` (each UAV from its own view, the paper's premise) or ``broadcast_id`` (the
  larger broadcast identity is the upper; a peer whose identity has not been heard is treated as
  non-cooperating, and the own UAV flies the upper's schedule alone). The identity arrives as a
  Remote ID Basic ID message: every ``id_period_s`` from the peer's ``id_phase_s``, within
  ``id_range_m``, each lost with ``id_dropout_probability`` (:class:`SensorConfig`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

from drake_ca.core.errors import InputError, check_number, check_range
from drake_ca.core.estimation import check_estimator

BOUNDS = {
    "position_noise_std_m": (0.0, 100.0),
    "velocity_noise_std_m_s": (0.0, 100.0),
    "position_bias_std_m": (0.0, 100.0),
    "velocity_bias_std_m_s": (0.0, 100.0),
    "latency_s": (0.0, 5.0),
    "dropout_probability": (0.0, 1.0),
    "sensor_period_s": (0.0, 0.01),
    "margin_m": (0.0, 10.0),
    "period_s": (0.0, 0.5),
    "until_clear_m": (0.0, 100.0),
    "hold_clear_m": (0.0, 100.0),
    "early_vz_m_s": (0.0, 10.0),
    "hedge_push_g": (0.0, 20.0),
    "id_period_s": (0.0, 10.0),
    "id_range_m": (0.0, 10_000.0),
}
"""The allowed range of every sensing and monitor quantity: closed, except that
``sensor_period_s``, ``period_s``, ``id_period_s`` and ``id_range_m`` exclude 0 (a flight ticks at
them) and ``dropout_probability`` excludes 1 (some report must arrive)."""
_LOW_OPEN = {"sensor_period_s", "period_s", "id_period_s", "id_range_m"}
_HIGH_OPEN = {"dropout_probability"}
COORDINATION = ("observed", "broadcast_id")
"""How the roles are agreed (module docstring)."""
ALERT_REPORTS_MAX = 20
"""The largest :attr:`ProtocolConfig.alert_reports` (20 checks: 0.2 s at the 10 ms sensor period)."""


def check_setting(name: str, value, *, where: str = "", quantity: str | None = None) -> float:
    """``value`` as a float if it is a number (not a bool or a string) inside the bound of
    ``quantity`` (default ``name``) in :data:`BOUNDS`, else a one-line InputError that names the
    setting (``where`` + ``name``) and its range."""
    key = quantity or name
    lo, hi = BOUNDS[key]
    return check_number(f"{where}{name}", value, lo, hi, low_open=key in _LOW_OPEN, high_open=key in _HIGH_OPEN)


def _check_bool(name: str, value) -> None:
    if not isinstance(value, bool):
        raise InputError(f"{name}={value!r} is not allowed; use true or false")


@dataclass(frozen=True, kw_only=True)
class SensorConfig:
    """How one UAV's sensor reports a peer (module docstring); default perfect."""

    position_noise_std_m: float = 0.0
    velocity_noise_std_m_s: float = 0.0
    latency_s: float = 0.0
    dropout_probability: float = 0.0
    max_range_m: float = math.inf
    position_bias_m: tuple = (0.0, 0.0)
    velocity_bias_m_s: tuple = (0.0, 0.0)
    seed: int = 0
    id_period_s: float = 3.0
    """The Basic ID message period of Remote ID (ASTM F3411: at least once per 3 s)."""
    id_range_m: float = 300.0
    """How far a Basic ID message is received (m)."""
    id_dropout_probability: float = 0.0
    """Probability that one Basic ID message is lost."""

    def __post_init__(self) -> None:
        for name in ("position_noise_std_m", "velocity_noise_std_m_s", "latency_s", "dropout_probability",
                     "id_period_s", "id_range_m"):
            check_setting(name, getattr(self, name))
        check_range("id_dropout_probability", self.id_dropout_probability, 0.0, 1.0)
        if not (isinstance(self.max_range_m, (int, float)) and self.max_range_m > 0.0):
            raise InputError(f"max_range_m={self.max_range_m!r} is outside the allowed range (0, inf]")
        for name in ("position_bias_m", "velocity_bias_m_s"):
            value = tuple(float(x) for x in getattr(self, name))
            if len(value) != 2:
                raise ValueError(f"{name}={getattr(self, name)!r} must be a 2-vector")
            check_range(name, value, -math.inf, math.inf)
            object.__setattr__(self, name, value)

    @property
    def perfect(self) -> bool:
        """No noise, no bias, no latency and no dropout."""
        return not (self.position_noise_std_m or self.velocity_noise_std_m_s or self.latency_s
                    or self.dropout_probability or any(self.position_bias_m) or any(self.velocity_bias_m_s))


@dataclass(frozen=True, kw_only=True)
class SensorDistribution:
    """One UAV's sensor over a population of encounters (module docstring); default perfect.

    The noise stds, latency and dropout are :class:`SensorConfig`'s; the biases are given by the
    stds of their per-encounter Gaussian draw, per axis.
    """

    position_noise_std_m: float = 0.0
    velocity_noise_std_m_s: float = 0.0
    latency_s: float = 0.0
    position_bias_std_m: float = 0.0
    velocity_bias_std_m_s: float = 0.0
    dropout_probability: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            check_setting(f.name, getattr(self, f.name))

    @property
    def perfect(self) -> bool:
        """Every encounter's sensor is perfect (:attr:`SensorConfig.perfect`)."""
        return not any(getattr(self, f.name) for f in fields(self))

    def draw(self, *, seed: int, position_bias_unit, velocity_bias_unit) -> SensorConfig:
        """The sensor of one encounter: the biases are the stds times the standard normal
        2-vectors ``position_bias_unit`` and ``velocity_bias_unit``; the noise is drawn from
        ``seed`` as :class:`SensorConfig` says."""
        return SensorConfig(
            position_noise_std_m=self.position_noise_std_m, velocity_noise_std_m_s=self.velocity_noise_std_m_s,
            latency_s=self.latency_s, seed=seed, dropout_probability=self.dropout_probability,
            position_bias_m=tuple((self.position_bias_std_m * position_bias_unit).tolist()),
            velocity_bias_m_s=tuple((self.velocity_bias_std_m_s * velocity_bias_unit).tolist()))


@dataclass(frozen=True, kw_only=True)
class MonitorConfig:
    """The monitor's settings (docs/safety.md, "Monitor")."""

    margin_m: float = 0.3
    """Escape when the predicted separation is below d_col + this."""
    period_s: float = 0.03
    """After the decision the monitor takes a report every this long (a multiple of the sensor
    period, rounded; each report is a forced integrator step)."""
    until_clear_m: float = 0.0
    """0: the monitor stops once its predicted closest approach has passed. > 0: it goes on
    while the peer's horizontal distance is below d_col + margin_m + this (near parallel the
    predicted closest approach is noise), and an escape then holds at least 1 s."""
    hold_clear_m: float = 0.0
    """0: an escape's (or the decision's) hold ends when planned. > 0: while the peer's horizontal
    distance is below d_col + margin_m + this, the monitor goes on (also after its escapes) and
    keeps a held offset until the estimated relative motion has taken the peer out of that
    distance (at most ``MAX_HOLD_S``); an extension is not an escape."""
    early_vz_m_s: float = 0.0
    """0: nothing happens before the grace. > 0: a peer whose estimated climb rate is above this
    in the own plan's sense (incoherent roles) is acted on at once, without the grace: the
    tie-break's loser reverses, the winner keeps its plan."""
    confirm_role: bool = False
    """Take the decision again at the last report before its push starts (the plan is still
    level), with the peer's mean reported velocity since the decision, and adopt it if its role
    differs. Off: the decision's role stands."""
    def __post_init__(self) -> None:
        for name in ("margin_m", "period_s", "until_clear_m", "hold_clear_m", "early_vz_m_s"):
            check_setting(name, getattr(self, name), where="monitor_")
        _check_bool("monitor_confirm_role", self.confirm_role)


@dataclass(frozen=True, kw_only=True)
class ProtocolConfig:
    """How a vertical UAV flies and agrees its role (module docstring; docs/protocol.md)."""

    hedge_push_g: float = 0.0
    """0: the split (the lower role descends). > 0: the hedge, the lower (bottom) role's first climb (g)."""
    middle_push_g: float = 0.0
    """0: two levels. > 0 (``observed`` only): three, the middle level's first climb (g), taken by
    a UAV whose own course lies within ``wrap_deg`` of the 0/360 deg wrap, where the peer may
    misread the course order: two cooperating UAVs then share a level only when both courses lie at
    the wrap (docs/protocol.md)."""
    wrap_deg: float = 2.9
    """The middle level's half-width around the wrap (5 sigma of the course noise at 10 m/s)."""
    climb_band_m: float = 0.0
    """0: every plan keeps to the config's ``altitude_band_m`` on both sides. > 0: a climb keeps to
    this above the cruise altitude (the ground bounds only a descent: docs/protocol.md)."""
    coordination: str = "observed"
    """``observed`` or ``broadcast_id`` (:data:`COORDINATION`)."""
    identity: int = 0
    """The UAV's broadcast identity (``broadcast_id``: the larger is the upper)."""
    id_phase_s: float = 0.0
    """When the UAV's first Basic ID message goes out (s of simulation time); then every period."""
    levels: bool = False
    """False: two roles per pair, decided once. True: a cluster of three or more UAVs in mutual
    predicted conflict takes ordered altitude levels, a pair keeps the two roles, and a new
    threat that the current plan does not separate is decided again (docs/traffic.md)."""
    level_climb_band_m: float = 20.0
    """The levels' band above the cruise altitude (the band below is the config's
    ``altitude_band_m``, the ground side)."""
    level_noise_std_m: float = 0.0
    """The levels' allowance for the noise of the altitudes they test (m, std; 0: perfect sensing): a
    UAV is at its cruise altitude within the larger of 0.1 m and 5 of these
    (:class:`drake_ca.systems.level_escape.CruiseTolerance`), the own UAV and its peers alike.
    :class:`ObservationModel` raises it to its sensor's (:func:`levels_for_sensor`)."""
    level_noise_std_m_s: float = 0.0
    """The same for the climb rates they test (m/s, std): at rest within the larger of 0.5 m/s
    and 5 of these, leaving the cruise altitude faster than the larger of 0.1 m/s and 5 of these."""
    alert_reports: int = 1
    """The decision's trigger holds only once a conflict (a miss below d_col + the conflict margin)
    has been predicted from this many consecutive checks of the peer's track (one per sensor tick),
    or a collision (below d_col itself) from the current one. 1: the first check in range, as
    without it. Above 1 the checks before the range count too (the sensor sees beyond it), so a
    conflict read on the reports before the range crossing is decided at the crossing, as with 1;
    a near miss whose noisy prediction dips into the margin on one report alone is not
    (docs/safety.md, "Unnecessary maneuvers"). Without a conflict margin (the lateral families)
    every conflict is a predicted collision, so the count changes nothing. It needs a sampled
    trigger (noisy sensing)."""
    displaced_m: float = 0.0
    """0: the pair protocol against one threat. > 0, the hedge in traffic (:attr:`other_threats`;
    docs/traffic.md, "A second threat"): after the decision the monitor also watches every other
    sensed peer inside the detection range, for the rest of the flight, and escapes from its current
    plan when one comes closer than d_col + its margin
    (:func:`drake_ca.core.vertical.other_threats.check_other`); and a threat more than this above or
    below the own altitude, or climbing or descending faster than 0.5 m/s (a UAV still in another
    pair's maneuver; or the own UAV so moving), is not met with the pair protocol: the decision is an
    ``"away"`` escape from it by the order of predicted altitudes
    (:func:`drake_ca.core.vertical.other_threats.escape_away`), and the monitor treats it as one of
    the other threats."""

    def __post_init__(self) -> None:
        check_setting("hedge_push_g", self.hedge_push_g)
        check_setting("middle_push_g", self.middle_push_g, quantity="hedge_push_g")
        check_range("wrap_deg", self.wrap_deg, 0.0, 45.0)
        check_range("climb_band_m", self.climb_band_m, 0.0, 1000.0)
        if self.middle_push_g and not 0.0 < self.hedge_push_g < self.middle_push_g:
            raise InputError(f"middle_push_g={self.middle_push_g:g} is not allowed; three levels need "
                             f"0 < hedge_push_g ({self.hedge_push_g:g}) < middle_push_g")
        if self.coordination not in COORDINATION:
            raise InputError(f"coordination={self.coordination!r} is not allowed; use one of {', '.join(COORDINATION)}")
        check_range("identity", self.identity, 0, 2**63 - 1)
        check_range("id_phase_s", self.id_phase_s, 0.0, 3600.0)
        _check_bool("levels", self.levels)
        check_range("level_climb_band_m", self.level_climb_band_m, 0.0, 1000.0, low_open=True)
        check_range("displaced_m", self.displaced_m, 0.0, 1000.0)
        check_range("level_noise_std_m", self.level_noise_std_m, 0.0, 100.0)
        check_range("level_noise_std_m_s", self.level_noise_std_m_s, 0.0, 100.0)
        if isinstance(self.alert_reports, bool) or not isinstance(self.alert_reports, int):
            raise InputError(f"alert_reports={self.alert_reports!r} is not allowed; use an integer in [1, {ALERT_REPORTS_MAX}]")
        check_range("alert_reports", self.alert_reports, 1, ALERT_REPORTS_MAX)
        if self.displaced_m and not self.hedges:
            raise InputError(f"displaced_m={self.displaced_m:g} is not allowed without the hedge (hedge_push_g > 0)")
        if self.levels and self.hedges:
            raise InputError(f"levels=True with hedge_push_g={self.hedge_push_g:g} is not allowed; the levels "
                             "fly the split (hedge_push_g = 0)")

    @property
    def hedges(self) -> bool:
        """The lower role hedges (climbs first)."""
        return self.hedge_push_g > 0.0

    @property
    def other_threats(self) -> bool:
        """The threats after the first are watched (``displaced_m`` > 0)."""
        return self.displaced_m > 0.0

    @property
    def three_levels(self) -> bool:
        """Three levels (the middle one for a UAV near the course wrap; ``observed`` roles only)."""
        return self.middle_push_g > 0.0 and self.coordination == "observed"


@dataclass(frozen=True, kw_only=True)
class ObservationModel:
    """One UAV's pipeline settings: its sensor, its estimator, its monitor (None: decide once) and
    its protocol (the split by default; the hedge needs the monitor, which resolves it). With the
    levels, the protocol kept is the one given with its noise allowance raised to this sensor's
    (:func:`levels_for_sensor`)."""

    sensor: SensorConfig = field(default_factory=SensorConfig)
    estimator: str = "none"
    monitor: MonitorConfig | None = None
    protocol: ProtocolConfig = field(default_factory=ProtocolConfig)

    def __post_init__(self) -> None:
        if not isinstance(self.sensor, SensorConfig):
            raise InputError(f"sensor={self.sensor!r} must be a SensorConfig")
        check_estimator(self.estimator)
        if self.monitor is not None and not isinstance(self.monitor, MonitorConfig):
            raise InputError(f"monitor={self.monitor!r} must be a MonitorConfig or None")
        if not isinstance(self.protocol, ProtocolConfig):
            raise InputError(f"protocol={self.protocol!r} must be a ProtocolConfig")
        if self.protocol.levels and self.monitor is not None:
            raise InputError("levels=True is flown without the monitor (it watches one threat); give monitor = None")
        if self.protocol.alert_reports > 1 and self.monitor is None and self.perfect:
            raise InputError(f"alert_reports={self.protocol.alert_reports} needs a noisy sensor or the monitor (a perfect "
                             "sensor is checked by a witness function, which counts no reports); give alert_reports = 1")
        if self.protocol.hedges and self.monitor is None:
            raise InputError(f"hedge_push_g={self.protocol.hedge_push_g:g} needs the monitor (it resolves the hedge); "
                             "give monitor = MonitorConfig() or hedge_push_g = 0")
        if self.protocol.levels:  # the levels' tests of vertical states allow for this sensor's noise
            object.__setattr__(self, "protocol", levels_for_sensor(self.protocol, self.sensor, self.estimator))

    @property
    def perfect(self) -> bool:
        """The sensor is perfect (:attr:`SensorConfig.perfect`)."""
        return self.sensor.perfect


def levels_for_sensor(protocol: ProtocolConfig, sensor: SensorConfig, estimator: str) -> ProtocolConfig:
    """``protocol`` with its levels' noise allowance at least that of the tracks ``sensor`` and
    ``estimator`` give (:attr:`ProtocolConfig.level_noise_std_m`): the altitude's std, with
    ``predict`` the report's noise carried over the latency by the noisy climb rate too, and the
    climb rate's std. A perfect sensor leaves ``protocol`` as it is."""
    z = sensor.position_noise_std_m
    if estimator == "predict":
        z = math.hypot(z, sensor.velocity_noise_std_m_s * sensor.latency_s)
    if z <= protocol.level_noise_std_m and sensor.velocity_noise_std_m_s <= protocol.level_noise_std_m_s:
        return protocol
    return replace(protocol, level_noise_std_m=max(protocol.level_noise_std_m, z),
                   level_noise_std_m_s=max(protocol.level_noise_std_m_s, sensor.velocity_noise_std_m_s))


__all__ = ["ALERT_REPORTS_MAX", "BOUNDS", "COORDINATION", "MonitorConfig", "ObservationModel", "ProtocolConfig", "SensorConfig",
           "SensorDistribution", "check_setting", "levels_for_sensor"]
