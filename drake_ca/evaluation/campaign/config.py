"""The campaign file (TOML): typed, with units, validated before any work starts.

Layout (docs/campaign.md; every key is listed in the dataclasses below)::

    [campaign]   name, seed, controller, model, flyability, chunk_size, lead_time_s,
                 sensor_period_s, accuracy, max_time_to_closest_s
    [sampler]    angle_deg, speed_m_s, near_miss_share, near_miss_max_factor, head_on_share,
                 head_on_band_deg
    [offline]    points, angle_step_deg
    [nominal]    the factor values of the nominal case (:class:`Factors`)
    [[sweep]]    name, samples, policies, set = {factor = value}, vary = {factor = [values]}

A sweep is the cartesian product of its ``vary`` lists over the nominal factors with ``set``
applied; each point is one *case*. An unknown key, a negative noise std, a speed range outside
the vehicle's (0, cruise + max speed change], an unknown peer mode or policy raises a
one-line ValueError naming the setting and its allowed range. The campaign flies the model
file's maneuver family (:func:`model_encounter_config`; a ``vc`` band must lie below the
cruise altitude), and ``detection = "r_req"`` needs the file's ``required_range`` section
(:func:`required_range_of`).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

import numpy as np

from drake_ca.core.config import EncounterConfig, VerticalEncounterConfig
from drake_ca.core.estimation import ESTIMATORS
from drake_ca.core.family import family_of
from drake_ca.core.network_io import encounter_config_from_document, load_network
from drake_ca.core.paths import REPO_ROOT
from drake_ca.core.required_range import RequiredRange
from drake_ca.core.sensing import BOUNDS, COORDINATION
from drake_ca.evaluation.required_range import SECTION_ANY_PEER, any_peer_table
from drake_ca.flyability.spec import FlyabilitySpec
from drake_ca.sim.campaign_rows import PEERS as PEER_MODES
from drake_ca.sim.campaign_rows import POLICIES
from drake_ca.systems.uav import CONTROLLERS, DEFAULT_ALTITUDE_M, DEFAULT_CONTROLLER

DETECTION_MODES = ("multiple", "fixed", "r_req")
"""Detection range: a multiple of the model's r*(theta), a fixed range, or the model file's
R_req (its ``required_range`` section: time to go x the sampled closing speed)."""


def _fail(name: str, value, allowed: str):
    raise ValueError(f"campaign config: {name}={value!r} is not allowed; {allowed}")


def _check_number(name: str, value, lo: float, hi: float, *, low_open=False, high_open=False,
                  unit: str = "") -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        _fail(name, value, f"it must be a finite number in {_interval(lo, hi, low_open, high_open)}{unit}")
    ok = (value > lo if low_open else value >= lo) and (value < hi if high_open else value <= hi)
    if not ok:
        _fail(name, value, f"allowed range {_interval(lo, hi, low_open, high_open)}{unit}")
    return float(value)


def _interval(lo, hi, low_open, high_open) -> str:
    return f"{'(' if low_open else '['}{lo:g}, {hi:g}{')' if high_open else ']'}"


@dataclass(frozen=True, kw_only=True)
class Factors:
    """The sensing, vehicle and peer settings of one case (units in the names)."""

    position_noise_std_m: float = 0.1
    """White noise on the peer's reported position, per axis."""
    velocity_noise_std_m_s: float = 0.1
    """White noise on the peer's reported velocity, per axis."""
    latency_s: float = 0.05
    """Age of each report."""
    position_bias_std_m: float = 0.0
    """Std of the per-encounter constant position bias, per axis (drawn per UAV)."""
    velocity_bias_std_m_s: float = 0.0
    """Std of the per-encounter constant velocity bias, per axis (drawn per UAV)."""
    dropout_probability: float = 0.0
    """Probability that a report is lost."""
    speed_mismatch: bool = False
    """Each UAV's speed uniform over ``sampler.speed_m_s`` (else both fly the cruise speed)."""
    peer: str = "cooperative"
    detection: str = "multiple"
    range_multiple: float = 1.0
    """Detection range = this x the model's r*(theta) (``detection = "multiple"``)."""
    range_m: float = 50.0
    """Detection range (``detection = "fixed"``)."""
    estimator: str = "none"
    """How each UAV turns the peer's reports into its current state
    (:data:`drake_ca.core.estimation.ESTIMATORS`; "none": the latest report as if current)."""
    r_req_latency_s: float | None = None
    """``detection = "r_req"``: the latency the range adds (time to go - the table's latency +
    this); None: the table's own latency."""
    world_heading: bool = False
    """Turn each sample's encounter by a uniform world heading in [0, 360) deg."""
    world_mirror: bool = False
    """Reflect each sample's encounter about the world x-axis (y -> -y) with probability 1/2,
    before the world heading's turn: the drawn encounters all have B counter-clockwise of A,
    which the course role rule turns into a fixed climber share (docs/campaign.md)."""
    monitor: bool = False
    """Each UAV's observation model runs the monitor (``ObservationModel.monitor``)."""
    monitor_margin_m: float = 0.3
    """The monitor's margin (``ObservationModel.monitor_margin_m``)."""
    monitor_hold_clear_m: float = 0.0
    """The monitor holds an offset while the peer is this close (``ObservationModel.monitor_hold_clear_m``)."""
    monitor_early_vz_m_s: float = 0.0
    """The monitor's early trigger on incoherent roles (``ObservationModel.monitor_early_vz_m_s``)."""
    monitor_confirm_role: bool = False
    """The decision's role confirmed before its push (``ObservationModel.monitor_confirm_role``)."""
    controller: str = ""
    """The tracking controller of this case (``"pd"`` or ``"flatness"``); empty: the
    campaign's ``controller``."""
    coordination: str = "observed"
    """How the roles are agreed (:class:`drake_ca.core.sensing.ProtocolConfig`): ``observed`` or
    ``broadcast_id`` (each UAV broadcasts a random identity from a random phase)."""
    hedge_push_g: float = 0.0
    """0: the split; > 0: the hedge protocol at this level (needs the monitor; ``detection =
    "r_req"`` then detects at the model file's any-peer table for the case's coordination)."""
    sensor_range_m: float = 0.0
    """The sensor's own range (m); 0: the decision range (each encounter's detection range). Else it
    must be at least every detection range of the case: the monitor watches beyond it."""

    def validate(self, where: str) -> Factors:
        for name in ("position_noise_std_m", "velocity_noise_std_m_s", "position_bias_std_m",
                     "velocity_bias_std_m_s"):
            _check_number(f"{where}.{name}", getattr(self, name), 0.0, 100.0)
        _check_number(f"{where}.latency_s", self.latency_s, 0.0, 5.0, unit=" s")
        _check_number(f"{where}.dropout_probability", self.dropout_probability, 0.0, 1.0,
                      high_open=True)
        if not isinstance(self.speed_mismatch, bool):
            _fail(f"{where}.speed_mismatch", self.speed_mismatch, "use true or false")
        if self.peer not in PEER_MODES:
            _fail(f"{where}.peer", self.peer, f"use one of {', '.join(PEER_MODES)}")
        if self.detection not in DETECTION_MODES:
            _fail(f"{where}.detection", self.detection, f"use one of {', '.join(DETECTION_MODES)}")
        _check_number(f"{where}.range_multiple", self.range_multiple, 0.0, 100.0, low_open=True)
        _check_number(f"{where}.range_m", self.range_m, 0.0, 10_000.0, low_open=True, unit=" m")
        if self.estimator not in ESTIMATORS:
            _fail(f"{where}.estimator", self.estimator, f"use one of {', '.join(ESTIMATORS)}")
        if self.r_req_latency_s is not None:
            _check_number(f"{where}.r_req_latency_s", self.r_req_latency_s, 0.0, 5.0, unit=" s")
        for name in ("world_heading", "world_mirror", "monitor", "monitor_confirm_role"):
            if not isinstance(getattr(self, name), bool):
                _fail(f"{where}.{name}", getattr(self, name), "use true or false")
        _check_number(f"{where}.monitor_margin_m", self.monitor_margin_m, 0.0, 10.0, unit=" m")
        _check_number(f"{where}.monitor_hold_clear_m", self.monitor_hold_clear_m, 0.0, 100.0, unit=" m")
        _check_number(f"{where}.monitor_early_vz_m_s", self.monitor_early_vz_m_s, 0.0, 10.0, unit=" m/s")
        for name in ("monitor_hold_clear_m", "monitor_early_vz_m_s", "monitor_confirm_role"):
            if not self.monitor and getattr(self, name):
                _fail(f"{where}.{name}", getattr(self, name), "the monitor's options need monitor = true")
        if self.coordination not in COORDINATION:
            _fail(f"{where}.coordination", self.coordination, f"use one of {', '.join(COORDINATION)}")
        _check_number(f"{where}.hedge_push_g", self.hedge_push_g, *BOUNDS["hedge_push_g"], unit=" g")
        if self.hedge_push_g and not self.monitor:
            _fail(f"{where}.hedge_push_g", self.hedge_push_g, "the hedge needs monitor = true (it resolves the hedge)")
        _check_number(f"{where}.sensor_range_m", self.sensor_range_m, 0.0, 10_000.0, unit=" m")
        if self.controller and self.controller not in CONTROLLERS:
            _fail(f"{where}.controller", self.controller,
                  f"use one of {', '.join(CONTROLLERS)} (empty: the campaign's)")
        return self


FACTOR_NAMES = tuple(f.name for f in fields(Factors))
OMITTED_AT_DEFAULT = {"coordination": "observed", "hedge_push_g": 0.0, "sensor_range_m": 0.0,
                      "estimator": "none", "r_req_latency_s": None, "world_heading": False, "world_mirror": False,
                      "monitor": False, "monitor_margin_m": 0.3, "controller": "",
                      "monitor_hold_clear_m": 0.0, "monitor_early_vz_m_s": 0.0, "monitor_confirm_role": False}
"""Factors added after campaigns were committed: left out of :meth:`CampaignConfig.to_dict`
(so of the digest) while at these values, so an existing file keeps its digest."""


@dataclass(frozen=True, kw_only=True)
class SamplerConfig:
    """How encounters are drawn (docs/campaign.md, "Sampler")."""

    angle_deg: tuple = (0.0, 180.0)
    """Approach angle uniform over (lo, hi] deg."""
    speed_m_s: tuple = (10.0, 16.67)
    """Each UAV's speed uniform over [lo, hi] m/s when the case has ``speed_mismatch``."""
    near_miss_share: float = 0.2
    """Share of non-conflicts: unmitigated miss distance uniform over (d_col, factor x d_col]."""
    near_miss_max_factor: float = 3.0
    head_on_share: float = 0.0
    """Importance sampling: this share of angles from ``head_on_band_deg`` (weights stored)."""
    head_on_band_deg: tuple = (150.0, 180.0)


@dataclass(frozen=True, kw_only=True)
class OfflineConfig:
    """The per-angle offline-optimal fixed maneuver table (``grid_optimum``)."""

    points: int = 101
    """Magnitudes per strategy of the grid."""
    angle_step_deg: float = 1.0
    """Table angles step, ..., 180 deg; a sample uses the nearest table angle."""


@dataclass(frozen=True, kw_only=True)
class Sweep:
    """A group of cases: the product of ``vary`` over the nominal with ``set`` applied."""

    name: str
    samples: int
    policies: tuple = ("model", "none")
    set: dict = field(default_factory=dict)
    vary: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Case:
    """One point of a sweep: its name, factors, sample count and policies."""

    name: str
    sweep: str
    factors: Factors
    samples: int
    policies: tuple
    varied: dict


@dataclass(frozen=True, kw_only=True)
class CampaignConfig:
    """A whole campaign file (see the module docstring)."""

    name: str = "campaign"
    seed: int = 0
    controller: str = DEFAULT_CONTROLLER
    model: str = ""
    """Network JSON; empty: the committed model (``evaluation.generalisation.DEFAULT_POLICY``)."""
    flyability: str = "default"
    """The veto of the r*(theta) search: a :class:`drake_ca.flyability.spec.FlyabilitySpec` name."""
    chunk_size: int = 25
    lead_time_s: float = 1.0
    sensor_period_s: float = 0.01
    accuracy: float = 0.01
    max_time_to_closest_s: float | None = None
    """A flight starts ``lead_time_s`` before the detection range is crossed, unless the nominal
    closest approach is more than this after the crossing: then it starts this + ``lead_time_s``
    before the closest approach, inside the detection range (near parallel, where the closing
    speed is small). None: the encounter's horizon + 0.5 s (the campaigns before this setting)."""
    sampler: SamplerConfig = field(default_factory=SamplerConfig)
    offline: OfflineConfig = field(default_factory=OfflineConfig)
    nominal: Factors = field(default_factory=Factors)
    sweeps: tuple = ()
    source: str = ""
    """The campaign file (for the record)."""

    @property
    def model_path(self) -> Path:
        if not self.model:
            from drake_ca.evaluation.generalisation import DEFAULT_POLICY

            return Path(DEFAULT_POLICY)
        path = Path(self.model)
        return path if path.is_absolute() else REPO_ROOT / path

    def cases(self, samples: int | None = None) -> list[Case]:
        """Every case of every sweep (``samples`` overrides each sweep's count)."""
        out, names = [], set()
        for sweep in self.sweeps:
            base = replace(self.nominal, **sweep.set)
            keys = list(sweep.vary)
            for values in itertools.product(*(sweep.vary[k] for k in keys)):
                varied = dict(zip(keys, values, strict=True))
                factors = replace(base, **varied).validate(f"sweep {sweep.name!r}")
                name = sweep.name + "".join(f",{k}={_fmt(v)}" for k, v in varied.items())
                if name in names:
                    raise ValueError(f"campaign config: case {name!r} appears twice")
                names.add(name)
                out.append(Case(name=name, sweep=sweep.name, factors=factors,
                                samples=int(samples if samples is not None else sweep.samples),
                                policies=tuple(sweep.policies), varied=varied))
        return out

    def to_dict(self) -> dict:
        """The settings as plain data (without ``source``, and without the nominal factors of
        :data:`OMITTED_AT_DEFAULT` at their default value)."""
        doc = asdict(self)
        doc.pop("source")
        if doc["max_time_to_closest_s"] is None:  # added later: the digests of older files stay
            doc.pop("max_time_to_closest_s")
        for name, default in OMITTED_AT_DEFAULT.items():
            if doc["nominal"].get(name) == default:
                doc["nominal"].pop(name)
        return doc

    def digest(self) -> str:
        """sha256 of the canonical JSON of the settings (the file's comments do not count)."""
        text = json.dumps(self.to_dict(), sort_keys=True, default=list)
        return hashlib.sha256(text.encode()).hexdigest()


def _fmt(v) -> str:
    return str(v).lower() if isinstance(v, bool) else f"{v:g}" if isinstance(v, float) else str(v)


def _take(raw: dict, where: str, cls) -> dict:
    allowed = {f.name for f in fields(cls)} - {"source", "sweeps", "sampler", "offline", "nominal"}
    for key in raw:
        if key not in allowed:
            raise ValueError(f"campaign config: unknown key {where}.{key!s}; allowed keys: "
                             f"{', '.join(sorted(allowed))}")
    return dict(raw)


def _pair(name: str, value) -> tuple:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        _fail(name, value, "give [low, high]")
    lo, hi = (_check_number(name, v, -1e9, 1e9) for v in value)
    if not lo < hi:
        _fail(name, list(value), "low must be below high")
    return (lo, hi)


def validate(config: CampaignConfig) -> CampaignConfig:
    """Check every setting (one-line ValueError naming it); returns ``config``."""
    enc = EncounterConfig()
    if not isinstance(config.seed, int) or isinstance(config.seed, bool) or config.seed < 0:
        _fail("campaign.seed", config.seed, "use an integer >= 0")
    if config.controller not in CONTROLLERS:
        _fail("campaign.controller", config.controller, f"use one of {', '.join(CONTROLLERS)}")
    if not config.model_path.is_file():
        _fail("campaign.model", config.model or str(config.model_path), "the network file does not exist")
    # the raw text stays in the config (its digest); the spec is parsed here and by the runner
    FlyabilitySpec.parse(config.flyability, setting="campaign.flyability")
    _check_number("campaign.chunk_size", config.chunk_size, 1, 100_000)
    _check_number("campaign.lead_time_s", config.lead_time_s, 0.3, 10.0, unit=" s")
    _check_number("campaign.sensor_period_s", config.sensor_period_s, 0.0, 0.01, low_open=True, unit=" s")
    _check_number("campaign.accuracy", config.accuracy, 0.0, 0.1, low_open=True)
    if config.max_time_to_closest_s is not None:
        _check_number("campaign.max_time_to_closest_s", config.max_time_to_closest_s, 1.0, 3600.0, unit=" s")
    s = config.sampler
    lo, hi = _pair("sampler.angle_deg", s.angle_deg)
    if lo < 0.0 or hi > 180.0:
        _fail("sampler.angle_deg", list(s.angle_deg), "the range must lie in (0, 180] deg")
    lo, hi = _pair("sampler.speed_m_s", s.speed_m_s)
    v_max = enc.speed_m_s + enc.max_speed_change_m_s
    if lo <= 0.0 or hi > v_max + 1e-9:
        _fail("sampler.speed_m_s", list(s.speed_m_s),
              f"the vehicle's speed range is (0, {v_max:g}] m/s (cruise + max speed change)")
    _check_number("sampler.near_miss_share", s.near_miss_share, 0.0, 1.0, high_open=True)
    _check_number("sampler.near_miss_max_factor", s.near_miss_max_factor, 1.0, 100.0, low_open=True)
    _check_number("sampler.head_on_share", s.head_on_share, 0.0, 1.0, high_open=True)
    lo, hi = _pair("sampler.head_on_band_deg", s.head_on_band_deg)
    if lo < s.angle_deg[0] or hi > s.angle_deg[1]:
        _fail("sampler.head_on_band_deg", list(s.head_on_band_deg), "it must lie inside sampler.angle_deg")
    _check_number("offline.points", config.offline.points, 2, 100_000)
    _check_number("offline.angle_step_deg", config.offline.angle_step_deg, 0.1, 180.0, unit=" deg")
    config.nominal.validate("nominal")
    if not config.sweeps:
        raise ValueError("campaign config: no [[sweep]] given; add at least one")
    for sweep in config.sweeps:
        where = f"sweep {sweep.name!r}"
        _check_number(f"{where}.samples", sweep.samples, 1, 10_000_000)
        if not sweep.policies:
            _fail(f"{where}.policies", list(sweep.policies), f"use some of {', '.join(POLICIES)}")
        for p in sweep.policies:
            if p not in POLICIES:
                _fail(f"{where}.policies", p, f"use some of {', '.join(POLICIES)}")
        for part in ("set", "vary"):
            for key, value in getattr(sweep, part).items():
                if key not in FACTOR_NAMES:
                    raise ValueError(f"campaign config: unknown key {where}.{part}.{key}; allowed "
                                     f"factors: {', '.join(FACTOR_NAMES)}")
                if part == "vary" and (not isinstance(value, list) or not value):
                    _fail(f"{where}.vary.{key}", value, "give a non-empty list of values")
    cases = config.cases()  # every case's factors validated
    enc = model_encounter_config(config)  # the model file's family; a band reaching the ground fails
    try:
        family_of(enc).check_altitude(enc, DEFAULT_ALTITUDE_M)
    except ValueError as exc:
        raise ValueError(f"campaign config: campaign.model's maneuver.{exc} (the cruise altitude is "
                         f"{DEFAULT_ALTITUDE_M:g} m)") from None
    for case in cases:
        if case.factors.detection == "r_req":
            table = required_range_of(config, case.factors)
            if case.factors.sensor_range_m:  # the largest detection range the case can draw
                lo, hi = config.sampler.speed_m_s
                theta = np.radians(table.angles_deg)
                # the closing speed's largest value over the speed range is at a corner of it
                closing = np.max([np.sqrt(a * a + b * b - 2.0 * a * b * np.cos(theta))
                                  for a, b in ((hi, hi), (hi, lo), (lo, lo))], axis=0)
                top = float(np.max(table.r_req_m(table.angles_deg, closing, case.factors.r_req_latency_s)))
                if case.factors.sensor_range_m < top:
                    _fail(f"sweep {case.sweep!r}.sensor_range_m", case.factors.sensor_range_m,
                          f"it is below the decision range (R_req up to {top:.2f} m): it must be at least that")
    return config


def model_document(config: CampaignConfig) -> dict:
    """The campaign's network document (validated; a one-line ValueError naming campaign.model)."""
    try:
        return load_network(config.model_path)[1]
    except (OSError, ValueError) as exc:
        raise ValueError(f"campaign config: campaign.model: {str(exc).splitlines()[0]}") from None


def model_encounter_config(config: CampaignConfig) -> EncounterConfig:
    """The encounter config the campaign flies: the defaults with the model file's maneuver
    family and ``vc`` settings (:func:`drake_ca.core.network_io.encounter_config_from_document`);
    ``EncounterConfig()`` itself for a file without a ``maneuver`` section (the paper's sc/dc)."""
    doc = model_document(config)
    if doc.get("maneuver") is None:
        return EncounterConfig()
    model = encounter_config_from_document(doc)
    base = {f.name: getattr(EncounterConfig(), f.name) for f in fields(EncounterConfig)}
    base["maneuver_family"] = model.maneuver_family
    if isinstance(model, VerticalEncounterConfig):
        extra = {f.name: getattr(model, f.name) for f in fields(VerticalEncounterConfig) if f.name not in base}
        return VerticalEncounterConfig(**base, **extra)
    return EncounterConfig(**base)


def required_range_of(config: CampaignConfig, factors: Factors | None = None) -> RequiredRange:
    """The model file's ``required_range`` section (:meth:`RequiredRange.as_dict`'s form), for
    ``detection = "r_req"``; a file without it is a one-line ValueError naming ``detection``.
    For factors that hedge, the file's any-peer table of their coordination source
    (:func:`drake_ca.evaluation.required_range.any_peer_table`), whose hedge level must be theirs."""
    doc = model_document(config)
    if factors is not None and factors.hedge_push_g > 0.0:
        section = doc.get(SECTION_ANY_PEER)
        where = f"campaign.model {config.model or str(config.model_path)!r}"
        if section is None:
            raise ValueError(f"campaign config: hedge_push_g > 0 with detection='r_req' needs the model file's "
                             f"{SECTION_ANY_PEER} section; {where} has none (drake-ca required-range --protocol hedge --write)")
        if section.get("hedge_push_g") != factors.hedge_push_g:
            _fail("hedge_push_g", factors.hedge_push_g, f"the model file's any-peer tables are for "
                                                        f"hedge_push_g = {section.get('hedge_push_g')!r}")
        try:
            return any_peer_table(section, factors.coordination)
        except ValueError as exc:
            raise ValueError(f"campaign config: {where}: {str(exc).splitlines()[0]}") from None
    raw = doc.get("required_range")
    where = f"campaign.model {config.model or str(config.model_path)!r}"
    if raw is None:
        raise ValueError(f"campaign config: detection='r_req' needs the model file's required_range "
                         f"section; {where} has none (use detection = \"multiple\" or \"fixed\")")
    try:  # load_network validated it already; a document built in memory may not be
        return RequiredRange.from_dict(raw)
    except ValueError as exc:
        raise ValueError(f"campaign config: detection='r_req': {where}: {str(exc).splitlines()[0]}") from None


def config_from_dict(raw: dict, *, source: str = "") -> CampaignConfig:
    """Build and validate a :class:`CampaignConfig` from the parsed TOML document."""
    top = {"campaign", "sampler", "offline", "nominal", "sweep"}
    for key in raw:
        if key not in top:
            raise ValueError(f"campaign config: unknown key {key}; allowed sections: "
                             f"{', '.join(sorted(top))}")
    camp = _take(raw.get("campaign", {}), "campaign", CampaignConfig)
    sampler = _take(raw.get("sampler", {}), "sampler", SamplerConfig)
    for key in ("angle_deg", "speed_m_s", "head_on_band_deg"):
        if key in sampler:
            sampler[key] = _pair(f"sampler.{key}", sampler[key])
    offline = _take(raw.get("offline", {}), "offline", OfflineConfig)
    nominal = _take(raw.get("nominal", {}), "nominal", Factors)
    sweeps = []
    for i, sw in enumerate(raw.get("sweep", [])):
        sw = _take(sw, f"sweep[{i}]", Sweep)
        if "name" not in sw or "samples" not in sw:
            raise ValueError(f"campaign config: sweep[{i}] needs a name and samples")
        sw["policies"] = tuple(sw.get("policies", Sweep.__dataclass_fields__["policies"].default))
        sweeps.append(Sweep(**sw))
    config = CampaignConfig(**camp, sampler=SamplerConfig(**sampler), offline=OfflineConfig(**offline),
                            nominal=Factors(**nominal), sweeps=tuple(sweeps), source=source)
    return validate(config)


def load_campaign_config(path) -> CampaignConfig:
    """Read and validate a campaign TOML file."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"campaign config: file {str(path)!r} does not exist")
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"campaign config: {path}: {str(exc).splitlines()[0]}") from None
    return config_from_dict(raw, source=str(path))


__all__ = ["DETECTION_MODES", "FACTOR_NAMES", "PEER_MODES", "POLICIES", "CampaignConfig", "Case",
           "Factors", "OfflineConfig", "SamplerConfig", "Sweep", "config_from_dict",
           "load_campaign_config", "model_document", "model_encounter_config", "required_range_of",
           "validate"]
