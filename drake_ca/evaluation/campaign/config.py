"""The campaign file (TOML): typed, with units, validated once before any work starts.

Layout (docs/campaign.md; every key is listed in the dataclasses below)::

    [campaign]   schema_version, name, seed, controller, model, flyability, chunk_size,
                 lead_time_s, sensor_period_s, accuracy, max_time_to_closest_s
    [sampler]    angle_deg, speed_m_s, near_miss_share, near_miss_max_factor, head_on_share,
                 head_on_band_deg
    [offline]    points, angle_step_deg
    [nominal]    the factor values of the nominal case (flat names,
                 :mod:`drake_ca.evaluation.campaign.factors`)
    [[sweep]]    name, samples, policies, set = {factor = value}, vary = {factor = [values]}

``schema_version = 2`` is the current layout: every setting, written or at its default, is in
the digest. A file without it is version 1, read through the one reader of the old version
(:mod:`drake_ca.evaluation.campaign.schema_v1`, which keeps its defaults and digest rule).

A sweep is the cartesian product of its ``vary`` lists over the nominal factors with ``set``
applied; each point is one *case*, its :class:`~drake_ca.evaluation.campaign.factors.Factors`
typed and validated when the file is read. An unknown key, a negative noise std, a speed range
outside the vehicle's (0, cruise + max speed change], an unknown peer mode or policy raises a
one-line ValueError naming the setting and its allowed range. The model file is read once
(:attr:`CampaignConfig.model_file`: its family, policy and R_req table) and the flyability spec
parsed once (:attr:`CampaignConfig.flyability_spec`); the driver passes them down. The campaign
flies the model file's maneuver family (a ``vc`` band must lie below the cruise altitude), and
``detection = "r_req"`` needs the file's ``required_range`` section.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import asdict, dataclass, field, fields
from functools import cached_property
from pathlib import Path

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

import numpy as np

from drake_ca.core.config import EncounterConfig
from drake_ca.core.errors import check_int, check_number
from drake_ca.core.family import family_of
from drake_ca.core.network_io import encounter_config_from_document
from drake_ca.core.paths import DEFAULT_POLICY, REPO_ROOT
from drake_ca.core.required_range import RequiredRange
from drake_ca.evaluation.campaign import schema_v1
from drake_ca.evaluation.campaign.factors import (
    DETECTION_MODES,
    FACTOR_NAMES,
    Factors,
    factors_from_flat,
)
from drake_ca.evaluation.campaign.model import CampaignModel, load_campaign_model
from drake_ca.evaluation.required_range import SECTION_ANY_PEER, any_peer_at_latency, any_peer_table
from drake_ca.flyability.spec import FlyabilitySpec
from drake_ca.sim.campaign_rows import PEERS as PEER_MODES
from drake_ca.sim.campaign_rows import POLICIES, check_flight_setting
from drake_ca.systems.uav import CONTROLLERS, DEFAULT_ALTITUDE_M, DEFAULT_CONTROLLER

SCHEMA_VERSION = 2
"""The current layout of a campaign file (module docstring)."""
SCHEMA_VERSIONS = (1, 2)
"""The versions a campaign file may state (a file without ``schema_version`` is version 1)."""


def _fail(message: str):
    raise ValueError(f"campaign config: {message}")


def _checked(check, name: str, value, *args, **kw):
    """``check(name, value, ...)`` with its one-line message prefixed ``campaign config: ``."""
    try:
        return check(name, value, *args, **kw)
    except ValueError as exc:
        raise ValueError(f"campaign config: {exc}") from None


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
    """The near misses' largest miss distance, in d_col."""
    head_on_share: float = 0.0
    """Importance sampling: this share of angles from ``head_on_band_deg`` (weights stored)."""
    head_on_band_deg: tuple = (150.0, 180.0)
    """The band of the importance-sampled angles (deg, inside ``angle_deg``)."""


@dataclass(frozen=True, kw_only=True)
class OfflineConfig:
    """The per-angle offline-optimal fixed maneuver table (``grid_optimum``)."""

    points: int = 101
    """Magnitudes per strategy of the grid."""
    angle_step_deg: float = 1.0
    """Table angles step, ..., 180 deg; a sample uses the nearest table angle."""


@dataclass(frozen=True, kw_only=True)
class Sweep:
    """A group of cases: the product of ``vary`` over the nominal with ``set`` applied (flat
    factor names)."""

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

    schema_version: int = SCHEMA_VERSION
    """The file's layout: 2, or 1 for a file that states none (module docstring)."""
    name: str = "campaign"
    seed: int = 0
    controller: str = DEFAULT_CONTROLLER
    model: str = ""
    """Network JSON; empty: the committed model (:data:`drake_ca.core.paths.DEFAULT_POLICY`)."""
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
    monitor_watch_s: float = 1.0
    """With a monitor, reports go on at most this long past the nominal closest approach (and end
    once every monitor is done): near parallel the UAVs stay within d_col long after it, and a
    monitor that stops watching lets its hold return into the peer."""
    sampler: SamplerConfig = field(default_factory=SamplerConfig)
    offline: OfflineConfig = field(default_factory=OfflineConfig)
    nominal: Factors = field(default_factory=Factors)
    sweeps: tuple = ()
    source: str = ""
    """The campaign file (for the record)."""

    @property
    def model_path(self) -> Path:
        """The network file (absolute; a relative ``model`` is from the checkout)."""
        if not self.model:
            return Path(DEFAULT_POLICY)
        path = Path(self.model)
        return path if path.is_absolute() else REPO_ROOT / path

    @cached_property
    def model_file(self) -> CampaignModel:
        """The model file, read once (one-line ValueError naming ``campaign.model``)."""
        return load_campaign_model(self.model_path, shown=self.model or str(self.model_path))

    @cached_property
    def flyability_spec(self) -> FlyabilitySpec:
        """:attr:`flyability` parsed, once."""
        try:
            return FlyabilitySpec.parse(self.flyability, setting="campaign.flyability")
        except ValueError as exc:
            raise ValueError(f"campaign config: {exc}") from None

    def cases(self, samples: int | None = None) -> list[Case]:
        """Every case of every sweep (``samples`` overrides each sweep's count)."""
        out, names = [], set()
        for sweep in self.sweeps:
            where = f"sweep {sweep.name!r}"
            base = factors_from_flat(sweep.set, where, base=self.nominal)
            keys = list(sweep.vary)
            for values in itertools.product(*(sweep.vary[k] for k in keys)):
                varied = dict(zip(keys, values, strict=True))
                factors = factors_from_flat(varied, where, base=base)
                name = sweep.name + "".join(f",{k}={_fmt(v)}" for k, v in varied.items())
                if name in names:
                    _fail(f"case {name!r} appears twice")
                names.add(name)
                out.append(Case(name=name, sweep=sweep.name, factors=factors,
                                samples=int(samples if samples is not None else sweep.samples),
                                policies=tuple(sweep.policies), varied=varied))
        return out

    def to_dict(self) -> dict:
        """The settings as plain data (without ``source``), as the digest hashes them and
        ``campaign.json`` records them: every setting for version 2; version 1's form
        (:func:`drake_ca.evaluation.campaign.schema_v1.digest_document`) for a version-1 file."""
        doc = {f.name: getattr(self, f.name) for f in fields(self)
               if f.name not in ("source", "sampler", "offline", "nominal", "sweeps")}
        doc.update(sampler=asdict(self.sampler), offline=asdict(self.offline), nominal=self.nominal.flat(),
                   sweeps=[asdict(s) for s in self.sweeps])
        return schema_v1.digest_document(doc) if self.schema_version == 1 else doc

    def digest(self) -> str:
        """sha256 of the canonical JSON of :meth:`to_dict` (the file's comments do not count)."""
        text = json.dumps(self.to_dict(), sort_keys=True, default=list)
        return hashlib.sha256(text.encode()).hexdigest()


def _fmt(v) -> str:
    return str(v).lower() if isinstance(v, bool) else f"{v:g}" if isinstance(v, float) else str(v)


def _pair(name: str, value) -> tuple:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        _fail(f"{name}={value!r} is not allowed; give [low, high]")
    lo, hi = (_checked(check_number, name, v, -1e9, 1e9) for v in value)
    if not lo < hi:
        _fail(f"{name}={list(value)!r} is not allowed; low must be below high")
    return (lo, hi)


def validate(config: CampaignConfig) -> CampaignConfig:
    """Check every setting (one-line ValueError naming it); returns ``config``."""
    _checked(check_int, "campaign.seed", config.seed, 0, 2**63 - 1)
    if config.controller not in CONTROLLERS:
        _fail(f"campaign.controller={config.controller!r} is not allowed; use one of {', '.join(CONTROLLERS)}")
    _checked(check_int, "campaign.chunk_size", config.chunk_size, 1, 100_000)
    for name in ("lead_time_s", "sensor_period_s", "accuracy", "max_time_to_closest_s", "monitor_watch_s"):
        if getattr(config, name) is not None:
            _checked(check_flight_setting, name, getattr(config, name), where="campaign.")
    _check_sampler(config.sampler, EncounterConfig())
    _checked(check_int, "offline.points", config.offline.points, 2, 100_000)
    _checked(check_number, "offline.angle_step_deg", config.offline.angle_step_deg, 0.1, 180.0)
    if not config.sweeps:
        _fail("no [[sweep]] given; add at least one")
    for sweep in config.sweeps:
        where = f"sweep {sweep.name!r}"
        _checked(check_int, f"{where}.samples", sweep.samples, 1, 10_000_000)
        if not sweep.policies or any(p not in POLICIES for p in sweep.policies):
            _fail(f"{where}.policies={list(sweep.policies)!r} is not allowed; use some of {', '.join(POLICIES)}")
        for key, value in sweep.vary.items():
            if not isinstance(value, list) or not value:
                _fail(f"{where}.vary.{key}={value!r} is not allowed; give a non-empty list of values")
    config.flyability_spec  # noqa: B018 (parsed now: a bad name fails before any work)
    cases = config.cases()  # every case's factors typed and validated
    enc = config.model_file.encounter  # the model file's family; a band reaching the ground fails
    try:
        family_of(enc).check_altitude(enc, DEFAULT_ALTITUDE_M)
    except ValueError as exc:
        _fail(f"campaign.model's maneuver.{exc} (the cruise altitude is {DEFAULT_ALTITUDE_M:g} m)")
    for case in cases:
        if case.factors.vehicles:
            _check_vehicle_case(case)
        elif case.factors.detection == "r_req":
            _check_sensor_range(config, case, required_range_of(config, case.factors))
    return config


def _check_vehicle_case(case) -> None:
    """A case of two presets flies each preset's own model (or no avoidance), each UAV sensing at
    the decision range (one-line errors)."""
    bad = [p for p in case.policies if p not in ("model", "none")]
    if bad:
        _fail(f"sweep {case.sweep!r}.policies={list(case.policies)!r} is not allowed with vehicle_a/vehicle_b; "
              "use model and none (each preset flies its own model)")
    if case.factors.sensor_range_m:
        _fail(f"sweep {case.sweep!r}.sensor_range_m={case.factors.sensor_range_m!r} is not allowed with "
              "vehicle_a/vehicle_b; use 0 (each UAV senses at the decision range)")


def _check_sensor_range(config: CampaignConfig, case, table: RequiredRange) -> None:
    """A sensor range of its own must reach every detection range the case can draw: the largest
    R_req over the table's angles, at the corners of the speed range (one-line error)."""
    if not case.factors.sensor_range_m:
        return
    lo, hi = config.sampler.speed_m_s
    theta = np.radians(table.angles_deg)
    closing = np.max([np.sqrt(a * a + b * b - 2.0 * a * b * np.cos(theta)) for a, b in ((hi, hi), (hi, lo), (lo, lo))],
                     axis=0)
    top = float(np.max(table.r_req_m(table.angles_deg, closing, case.factors.r_req_latency_s)))
    if case.factors.sensor_range_m < top:
        _fail(f"sweep {case.sweep!r}.sensor_range_m={case.factors.sensor_range_m!r} is not allowed; it is below the "
              f"decision range (R_req up to {top:.2f} m): it must be at least that")


def _check_sampler(s: SamplerConfig, enc: EncounterConfig) -> None:
    lo, hi = _pair("sampler.angle_deg", s.angle_deg)
    if lo < 0.0 or hi > 180.0:
        _fail(f"sampler.angle_deg={list(s.angle_deg)!r} is not allowed; the range must lie in (0, 180] deg")
    lo, hi = _pair("sampler.speed_m_s", s.speed_m_s)
    v_max = enc.speed_m_s + enc.max_speed_change_m_s
    if lo <= 0.0 or hi > v_max + 1e-9:
        _fail(f"sampler.speed_m_s={list(s.speed_m_s)!r} is not allowed; the vehicle's speed range is "
              f"(0, {v_max:g}] m/s (cruise + max speed change)")
    _checked(check_number, "sampler.near_miss_share", s.near_miss_share, 0.0, 1.0, high_open=True)
    _checked(check_number, "sampler.near_miss_max_factor", s.near_miss_max_factor, 1.0, 100.0, low_open=True)
    _checked(check_number, "sampler.head_on_share", s.head_on_share, 0.0, 1.0, high_open=True)
    lo, hi = _pair("sampler.head_on_band_deg", s.head_on_band_deg)
    if lo < s.angle_deg[0] or hi > s.angle_deg[1]:
        _fail(f"sampler.head_on_band_deg={list(s.head_on_band_deg)!r} is not allowed; it must lie inside "
              "sampler.angle_deg")


def model_document(config: CampaignConfig) -> dict:
    """The campaign's network document (:attr:`CampaignConfig.model_file`)."""
    return config.model_file.document


def model_encounter_config(config: CampaignConfig) -> EncounterConfig:
    """The encounter config the campaign flies (:attr:`CampaignModel.encounter`)."""
    return config.model_file.encounter


def required_range_of(config: CampaignConfig, factors: Factors | None = None) -> RequiredRange:
    """The model file's ``required_range`` table, for ``detection = "r_req"``; a file without it
    is a one-line ValueError naming ``detection``. For factors that hedge, the file's any-peer
    table of their coordination source (:func:`drake_ca.evaluation.required_range.any_peer_table`),
    whose hedge level must be theirs, and with ``r_req_latency_s`` held at that latency
    (:func:`~drake_ca.evaluation.required_range.any_peer_at_latency`: the levels learn late too)."""
    where = f"campaign.model {config.model or str(config.model_path)!r}"
    if factors is not None and factors.hedge_push_g > 0.0:
        section = config.model_file.document.get(SECTION_ANY_PEER)
        if section is None:
            _fail(f"hedge_push_g > 0 with detection='r_req' needs the model file's {SECTION_ANY_PEER} section; "
                  f"{where} has none (drake-ca required-range --protocol hedge --write)")
        protocol = factors.protocol(identity=0, id_phase_s=0.0)
        try:
            table = any_peer_table(section, factors.coordination, protocol)
            if factors.r_req_latency_s is None:
                return table
            return any_peer_at_latency(table, encounter_config_from_document(config.model_file.document),
                                       protocol, factors.r_req_latency_s)
        except ValueError as exc:
            _fail(f"{where}: {str(exc).splitlines()[0]}")
    table = config.model_file.required_range
    if table is None:
        _fail(f"detection='r_req' needs the model file's required_range section; campaign.model "
              f"{config.model or str(config.model_path)!r} has none (use detection = \"multiple\" or \"fixed\")")
    return table


def _section(raw: dict, where: str, cls, skip=()) -> dict:
    allowed = {f.name for f in fields(cls)} - {"source", "sweeps", "sampler", "offline", "nominal", *skip}
    for key in raw:
        if key not in allowed:
            _fail(f"unknown key {where}.{key!s}; allowed keys: {', '.join(sorted(allowed))}")
    return dict(raw)


def config_from_dict(raw: dict, *, source: str = "") -> CampaignConfig:
    """Build and validate a :class:`CampaignConfig` from the parsed TOML document (version 1
    when it states no ``campaign.schema_version``)."""
    camp = raw.get("campaign", {})
    version = camp.get("schema_version") if isinstance(camp, dict) else None
    if isinstance(version, bool) or version not in (None, *SCHEMA_VERSIONS):
        _fail(f"campaign.schema_version={version!r} is not supported; use one of "
              f"{', '.join(map(str, SCHEMA_VERSIONS))} (none: 1)")
    if version in (None, 1):  # the one reader of the old version
        raw = schema_v1.upgrade({**raw, "campaign": {k: v for k, v in camp.items() if k != "schema_version"}})
    top = {"campaign", "sampler", "offline", "nominal", "sweep"}
    for key in raw:
        if key not in top:
            _fail(f"unknown key {key}; allowed sections: {', '.join(sorted(top))}")
    camp = _section(raw.get("campaign", {}), "campaign", CampaignConfig)
    sampler = _section(raw.get("sampler", {}), "sampler", SamplerConfig)
    for key in ("angle_deg", "speed_m_s", "head_on_band_deg"):
        if key in sampler:
            sampler[key] = _pair(f"sampler.{key}", sampler[key])
    offline = _section(raw.get("offline", {}), "offline", OfflineConfig)
    nominal = factors_from_flat(dict(raw.get("nominal", {})), "nominal")
    sweeps = []
    for i, sw in enumerate(raw.get("sweep", [])):
        sw = _section(sw, f"sweep[{i}]", Sweep)
        if "name" not in sw or "samples" not in sw:
            _fail(f"sweep[{i}] needs a name and samples")
        for part in ("set", "vary"):
            for key in sw.get(part, {}):
                if key not in FACTOR_NAMES:
                    _fail(f"unknown key sweep {sw['name']!r}.{part}.{key}; allowed factors: {', '.join(FACTOR_NAMES)}")
        sw["policies"] = tuple(sw.get("policies", Sweep.__dataclass_fields__["policies"].default))
        sweeps.append(Sweep(**sw))
    config = CampaignConfig(**camp, sampler=SamplerConfig(**sampler), offline=OfflineConfig(**offline),
                            nominal=nominal, sweeps=tuple(sweeps), source=source)
    return validate(config)


def load_campaign_config(path) -> CampaignConfig:
    """Read and validate a campaign TOML file."""
    path = Path(path)
    if not path.is_file():
        _fail(f"file {str(path)!r} does not exist")
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        _fail(f"{path}: {str(exc).splitlines()[0]}")
    return config_from_dict(raw, source=str(path))


__all__ = ["DETECTION_MODES", "FACTOR_NAMES", "PEER_MODES", "POLICIES", "SCHEMA_VERSION", "SCHEMA_VERSIONS",
           "CampaignConfig", "Case", "Factors", "OfflineConfig", "SamplerConfig", "Sweep", "config_from_dict",
           "load_campaign_config", "model_document", "model_encounter_config", "required_range_of", "validate"]
