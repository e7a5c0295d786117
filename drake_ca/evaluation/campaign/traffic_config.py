"""The traffic campaign's settings (issue 26): random traffic at stated densities, flown in Drake.

A TOML file with one ``[traffic_campaign]`` table and its ``[[traffic_campaign.case]]`` list::

    [traffic_campaign]
    schema_version = 1
    name = "random-traffic"
    seed = 20261224
    model = "training/models/agent_best.json"
    uavs = 16                       # UAVs per flight
    flight_time_s = 12.0            # each UAV's nominal flight
    densities_per_km2 = [30.0, 100.0, 300.0]
    levels = true                   # the model's altitude levels (docs/traffic.md); false: decide-once
    chunk_size = 2                  # flights per task
    # detection_range_m = 13.67     # default: the model file's largest R_req

    [[traffic_campaign.case]]
    name = "model"
    driver = "model"                # or "orca": n-body ORCA on every equipped UAV, on pd
    samples = 100                   # flights per density (or a list, one per density)
    straight_share = 0.0            # the share of UAVs that fly straight (not cooperating)
    # position_noise_std_m = 0.1    # model only: every UAV's sensor (default perfect), per axis
    # velocity_noise_std_m_s = 0.1  #   (altitude and climb rate too), latency, and the track
    # latency_s = 0.05              #   estimator; a sampled sensor is checked at its 10 ms reports
    # estimator = "predict"         #   and each flight draws its noise from its scenario seed
    # protocol = "hedge"            # model only: "levels" / "decide-once" (default: levels = true / false)
    #                               # or "hedge": the pair protocol against each UAV's threat (below),
    #                               # or "hedge_traffic": the hedge with the threats after the first

A model case flies the altitude levels or decides once (``levels``), or, with ``protocol =
"hedge"``, the observed source's hedge protocol (docs/protocol.md) against its threat with the
monitor resolving, detecting at the model file's any-peer R_req (its largest entry), the
protocol that separates from a peer that does not cooperate; ``"hedge_traffic"`` adds the threats
after the first (:func:`drake_ca.evaluation.campaign.traffic.case_pipeline`). Every case is flown at every
density, as the case ``<name>@<density>``. Flight i at a density is
the same draw in every case (its seed depends on the campaign seed, the density and i only), so
the model, ORCA and mixed equipage meet the same traffic. Every check runs before any flight; a
bad value raises :class:`~drake_ca.core.errors.InputError` naming the setting and its range.
"""

from __future__ import annotations

import hashlib
import json
import math
import zlib
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import tomllib

from drake_ca.core.errors import InputError, check_choice, check_int, check_number
from drake_ca.core.estimation import ESTIMATORS
from drake_ca.core.paths import REPO_ROOT
from drake_ca.core.sensing import SensorConfig, check_setting
from drake_ca.core.traffic import MAX_UAVS

SCHEMA_VERSION = 1
DRIVERS = ("model", "orca")
PROTOCOLS = ("levels", "decide-once", "hedge", "hedge_traffic")
"""A model case's protocol (docs/traffic.md)."""
HEDGED = ("hedge", "hedge_traffic")
"""The protocols that fly the hedge, at the model file's any-peer R_req."""
TABLE = "traffic_campaign"
_TOP = {"schema_version", "name", "seed", "model", "uavs", "flight_time_s", "densities_per_km2", "levels",
        "chunk_size", "detection_range_m", "case"}
_CASE = {"name", "driver", "samples", "straight_share", "protocol", "position_noise_std_m", "velocity_noise_std_m_s",
         "latency_s", "estimator"}
SENSOR_KEYS = ("position_noise_std_m", "velocity_noise_std_m_s", "latency_s")
"""A model case's sensor settings (:class:`~drake_ca.core.sensing.SensorConfig`'s; default 0: perfect)."""


@dataclass(frozen=True, kw_only=True)
class TrafficCase:
    """One case at one density: ``samples`` flights of ``uavs`` UAVs (``name`` is ``<case>@<density>``)."""

    name: str
    family: str
    """The case's name in the file (without the density)."""
    density_per_km2: float
    driver: str
    samples: int
    straight_share: float = 0.0
    protocol: str = "levels"
    """``levels``, ``decide-once`` or ``hedge`` (a model case), ``none`` (ORCA)."""
    position_noise_std_m: float = 0.0
    velocity_noise_std_m_s: float = 0.0
    latency_s: float = 0.0
    estimator: str = "none"
    """Every equipped UAV's sensor and track estimator (perfect by default: :meth:`sensor`)."""

    def sensor(self, seed: int) -> SensorConfig | None:
        """The flight's sensor, its noise drawn from ``seed`` (UAV i's from ``seed + i``); None: perfect."""
        sensor = SensorConfig(position_noise_std_m=self.position_noise_std_m, seed=int(seed),
                              velocity_noise_std_m_s=self.velocity_noise_std_m_s, latency_s=self.latency_s)
        return None if sensor.perfect else sensor

    @property
    def policies(self) -> tuple:
        """The chunk planner's policy axis: the driver (one per case)."""
        return (self.driver,)


@dataclass(frozen=True, kw_only=True)
class TrafficCampaignConfig:
    """A validated traffic campaign (module docstring)."""

    schema_version: int = SCHEMA_VERSION
    name: str
    seed: int
    model: str
    uavs: int
    flight_time_s: float
    densities_per_km2: tuple
    levels: bool = True
    chunk_size: int = 2
    detection_range_m: float | None = None
    cases_in_file: tuple = ()
    """``({name, driver, samples, straight_share}, ...)`` as given (samples a list per density)."""
    source: str = field(default="", compare=False)

    @property
    def model_path(self) -> Path:
        p = Path(self.model)
        return p if p.is_absolute() else REPO_ROOT / p

    def cases(self, samples: int | None = None) -> list[TrafficCase]:
        """Every (case, density), ``samples`` flights each if given (else the file's)."""
        out = []
        for c in self.cases_in_file:
            for d, n in zip(self.densities_per_km2, c["samples"], strict=True):
                out.append(TrafficCase(name=f"{c['name']}@{d:g}", family=c["name"], density_per_km2=d,
                                       driver=c["driver"], samples=int(samples or n),
                                       straight_share=c["straight_share"], protocol=self.protocol_of(c),
                                       **{k: c[k] for k in (*SENSOR_KEYS, "estimator") if k in c}))
        return out

    def protocol_of(self, case: dict) -> str:
        """A file case's protocol (:func:`case_protocol` with this campaign's :attr:`levels`)."""
        return case_protocol(case, levels=self.levels)

    def straight_uavs(self, case: TrafficCase) -> int:
        """How many UAVs of a flight fly straight: the share of ``uavs``, rounded."""
        return int(round(case.straight_share * self.uavs))

    def scenario_seed(self, density_per_km2: float, index: int) -> int:
        """Flight ``index``'s placement seed at a density: the same in every case."""
        key = zlib.crc32(f"{density_per_km2:g}".encode())
        return int(np.random.SeedSequence(int(self.seed), spawn_key=(key, int(index))).generate_state(1)[0])

    def to_dict(self) -> dict:
        doc = asdict(self)
        doc.pop("source")
        doc["densities_per_km2"] = list(self.densities_per_km2)
        doc["cases_in_file"] = [dict(c) for c in self.cases_in_file]
        return doc

    def digest(self) -> str:
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()


def case_protocol(case: dict, *, levels: bool) -> str:
    """A file case's protocol: its own, else ``levels`` / ``decide-once`` by the campaign's
    ``levels`` (``none``: ORCA). The report reads it from ``campaign.json`` the same way."""
    if case["driver"] == "orca":
        return "none"
    return case.get("protocol") or ("levels" if levels else "decide-once")


def _unknown(where: str, raw: dict, allowed: set) -> None:
    extra = sorted(set(raw) - allowed)
    if extra:
        raise InputError(f"{where}.{extra[0]} is not a setting; use one of {', '.join(sorted(allowed))}")


def _case(raw, k: int, densities: tuple, uavs: int) -> dict:
    where = f"{TABLE}.case[{k}]"
    if not isinstance(raw, dict):
        raise InputError(f"{where} must be a table")
    _unknown(where, raw, _CASE)
    name = raw.get("name")
    if not isinstance(name, str) or not name or "@" in name:
        raise InputError(f"{where}.name={name!r}; a non-empty string without '@'")
    driver = raw.get("driver", "model")
    check_choice(f"{where}.driver", driver, DRIVERS)
    samples = raw.get("samples", 10)
    samples = [samples] * len(densities) if not isinstance(samples, list) else samples
    if len(samples) != len(densities):
        raise InputError(f"{where}.samples has {len(samples)} entries; give one or one per density ({len(densities)})")
    samples = [check_int(f"{where}.samples", n, 1, 10_000_000) for n in samples]
    share = check_number(f"{where}.straight_share", raw.get("straight_share", 0.0), 0.0, 1.0)
    if round(share * uavs) >= uavs:
        raise InputError(f"{where}.straight_share={share:g} leaves no equipped UAV of {uavs}; use < {(uavs - 0.5) / uavs:.3g}")
    out = {"name": name, "driver": driver, "samples": samples, "straight_share": float(share)}
    if "protocol" in raw:  # recorded only when given: the digest of a file without it is unchanged
        check_choice(f"{where}.protocol", raw["protocol"], PROTOCOLS)
        if driver != "model":
            raise InputError(f"{where}.protocol={raw['protocol']!r} is allowed with driver = \"model\" only")
        out["protocol"] = raw["protocol"]
    for k in (*SENSOR_KEYS, "estimator"):  # recorded only when given, as the protocol
        if k in raw and driver != "model":
            raise InputError(f"{where}.{k} is allowed with driver = \"model\" only (ORCA senses exactly)")
        if k == "estimator" and k in raw:
            check_choice(f"{where}.{k}", raw[k], ESTIMATORS)
            out[k] = raw[k]
        elif k in raw:
            out[k] = check_setting(k, raw[k], where=f"{where}.")
    return out


def traffic_config_from_dict(raw: dict, *, source: str = "") -> TrafficCampaignConfig:
    """Validate the ``[traffic_campaign]`` table (module docstring).

    Raises:
        InputError: an unknown or missing setting, a value out of range, a density whose box is
            shorter than one flight, a model file that does not exist or has no R_req table
            (without ``detection_range_m``), ``levels`` with a model of another family.
    """
    if not isinstance(raw, dict):
        raise InputError(f"[{TABLE}] must be a table")
    _unknown(TABLE, raw, _TOP)
    version = raw.get("schema_version", SCHEMA_VERSION)
    if version != SCHEMA_VERSION:
        raise InputError(f"{TABLE}.schema_version={version!r}; this version reads {SCHEMA_VERSION}")
    name = raw.get("name", "traffic")
    if not isinstance(name, str) or not name:
        raise InputError(f"{TABLE}.name={name!r}; a non-empty string")
    seed = check_int(f"{TABLE}.seed", raw.get("seed", 0), 0, 2**63 - 1)
    uavs = check_int(f"{TABLE}.uavs", raw.get("uavs", 16), 2, MAX_UAVS)
    flight_time = check_number(f"{TABLE}.flight_time_s", raw.get("flight_time_s", 12.0), 0.0, 3600.0, low_open=True)
    densities = raw.get("densities_per_km2", [])
    if not isinstance(densities, list) or not densities:
        raise InputError(f"{TABLE}.densities_per_km2={densities!r}; a non-empty list of UAVs per km^2")
    densities = tuple(float(check_number(f"{TABLE}.densities_per_km2", d, 0.0, 1e6, low_open=True)) for d in densities)
    if len(set(densities)) != len(densities):
        raise InputError(f"{TABLE}.densities_per_km2={list(densities)!r} repeats a density")
    levels = raw.get("levels", True)
    if not isinstance(levels, bool):
        raise InputError(f"{TABLE}.levels={levels!r}; true or false")
    chunk = check_int(f"{TABLE}.chunk_size", raw.get("chunk_size", 2), 1, 10_000)
    model = raw.get("model", "training/models/agent_best.json")
    if not isinstance(model, str):
        raise InputError(f"{TABLE}.model={model!r}; a path to a network file")
    r = raw.get("detection_range_m")
    if r is not None:
        r = float(check_number(f"{TABLE}.detection_range_m", r, 0.0, 1000.0, low_open=True))
    cases = raw.get("case", [])
    if not isinstance(cases, list) or not cases:
        raise InputError(f"{TABLE}.case: give at least one [[{TABLE}.case]]")
    cases = tuple(_case(c, k, densities, uavs) for k, c in enumerate(cases))
    names = [c["name"] for c in cases]
    if len(set(names)) != len(names):
        raise InputError(f"{TABLE}.case names repeat: {names!r}")
    config = TrafficCampaignConfig(name=name, seed=seed, model=model, uavs=uavs, flight_time_s=float(flight_time),
                                   densities_per_km2=densities, levels=levels, chunk_size=chunk,
                                   detection_range_m=r, cases_in_file=cases, source=source)
    _check_geometry(config, _check_model(config).speed_m_s)
    return config


def _check_geometry(config: TrafficCampaignConfig, speed_m_s: float) -> None:
    """Every density's box (side sqrt(n / density)) holds one flight V T (as ``random_traffic``)."""
    length = speed_m_s * config.flight_time_s
    for d in config.densities_per_km2:
        side = 1000.0 * math.sqrt(config.uavs / d)
        if length > side:
            most = config.uavs / (length / 1000.0) ** 2
            raise InputError(f"{TABLE}.densities_per_km2={d:g}: {config.uavs} UAVs fill a box of side {side:.4g} m, "
                             f"shorter than one flight ({length:.4g} m); use densities <= {most:.4g} or more uavs")


def _check_model(config: TrafficCampaignConfig):
    """The model file's encounter configuration, once it is checked."""
    from drake_ca.core.family import family_of
    from drake_ca.evaluation.generalisation import load_policy
    from drake_ca.evaluation.required_range import load_required_range

    if not config.model_path.is_file():
        raise InputError(f"{TABLE}.model={config.model!r} is not a file")
    _, _, _, enc, path = load_policy(config.model_path)
    protocols = {config.protocol_of(c) for c in config.cases_in_file}
    if protocols & {"levels", *HEDGED} and family_of(enc).dimensions != 3:
        raise InputError(f"{TABLE}: the levels and the hedge need a vertical model; {config.model!r} is "
                         f"{enc.maneuver_family!r}")
    if config.detection_range_m is None and load_required_range(path) is None:
        raise InputError(f"{TABLE}.detection_range_m is required: {config.model!r} records no R_req table")
    hedged = sorted(protocols & set(HEDGED))
    if hedged and load_required_range(path, peers="any") is None:
        raise InputError(f"{TABLE}.case.protocol={hedged[0]!r} needs the model file's any-peer R_req; {config.model!r} has none")
    return enc


def is_traffic_config(path) -> bool:
    """Whether a TOML campaign file is a traffic campaign (has a ``[traffic_campaign]`` table)."""
    try:
        with open(path, "rb") as fh:
            return TABLE in tomllib.load(fh)
    except (OSError, tomllib.TOMLDecodeError):
        return False


def load_traffic_config(path) -> TrafficCampaignConfig:
    """Read and validate a traffic campaign TOML file (one line naming the setting otherwise)."""
    try:
        with open(path, "rb") as fh:
            doc = tomllib.load(fh)
    except OSError as exc:
        raise InputError(f"--config={str(path)!r} cannot be read: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"--config={str(path)!r} is not TOML: {exc}") from None
    extra = sorted(set(doc) - {TABLE})
    if extra:
        raise InputError(f"--config={str(path)!r}: [{extra[0]}] is not a traffic campaign table; use [{TABLE}]")
    return traffic_config_from_dict(doc.get(TABLE), source=str(path))


__all__ = ["DRIVERS", "HEDGED", "PROTOCOLS", "SCHEMA_VERSION", "SENSOR_KEYS", "TrafficCampaignConfig", "TrafficCase", "case_protocol", "is_traffic_config",
           "load_traffic_config", "traffic_config_from_dict"]
