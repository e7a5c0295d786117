"""Versioned JSON network documents: build, validate, save and load them.

A network file is one JSON object: the schema name and version, the input count, ids and
scaling, the outputs with their ranges and scaling, the activation formulas, the genome's
nodes and edges (:func:`drake_ca.core.network_genome.genome_to_dict`) and free metadata (see
docs/agent.md); beyond the paper's family its maneuver settings (``maneuver``), and beyond the
paper's vehicle the vehicle it was trained for (``vehicle``), so a network of the paper's vehicle
is the same document as before vehicles existed. Loading checks every field and the genome, and
raises ValueError naming what is wrong. :mod:`drake_ca.core.network` re-exports everything defined here.
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
from collections.abc import Mapping
from dataclasses import fields
from pathlib import Path

from drake_ca.core.atomic import write_json_atomic
from drake_ca.core.config import EncounterConfig, VehicleConfig, VerticalEncounterConfig
from drake_ca.core.errors import check_range, interval
from drake_ca.core.family import family_named
from drake_ca.core.input_bounds import MAX_INPUT_FILE_BYTES
from drake_ca.core.network_genome import (
    ACTIVATION_FORMULAS,
    ACTIVATIONS,
    BIAS_ID,
    INPUT_IDS,
    N_INPUTS,
    OUTPUT_IDS,
    OUTPUT_NAMES,
    OUTPUT_RANGES,
    OUTPUT_SCALING,
    Genome,
    genome_from_dict,
    genome_to_dict,
    validate_genome,
)
from drake_ca.core.required_range import RequiredRange

SCHEMA = "drake-ca/network"
SCHEMA_VERSION = 1
MAX_INPUT_SCALING = 1.0e6
"""Largest input_scaling bound (m or m/s) a network file may give."""


def network_document(
    genome: Genome, metadata: Mapping | None = None, encounter: EncounterConfig | None = None
) -> dict:
    """The versioned JSON document of a network (see docs/agent.md)."""
    enc = encounter or EncounterConfig()
    return {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "n_inputs": N_INPUTS,
        "input_ids": list(INPUT_IDS),
        "bias_id": BIAS_ID,
        "input_scaling": {
            "position_bound_m": enc.position_bound_m,
            "velocity_bound_m_s": enc.velocity_bound_m_s,
        },
        "outputs": [
            {"id": i, "name": name, "range": list(rng)}
            for i, name, rng in zip(OUTPUT_IDS, OUTPUT_NAMES, OUTPUT_RANGES, strict=True)
        ],
        "output_scaling": OUTPUT_SCALING,
        "activations": dict(ACTIVATION_FORMULAS),
        **genome_to_dict(genome),
        "metadata": dict(metadata or {}),
        **({"maneuver": maneuver_settings(enc)} if enc.maneuver_family != EncounterConfig().maneuver_family else {}),
        **({"vehicle": vehicle_settings(enc)} if enc.vehicle != VehicleConfig() else {}),
    }


VEHICLE_KEYS = tuple(f.name for f in fields(VehicleConfig)) + ("max_speed_change_m_s",)
"""The keys of a network file's ``vehicle`` section: every VehicleConfig field, and the encounter's
SC speed change (which the vehicle's speed headroom caps)."""


def vehicle_settings(encounter: EncounterConfig) -> dict:
    """The vehicle a network was trained for, as a network file records it (key ``vehicle``;
    absent for the paper's vehicle): every :class:`~drake_ca.core.config.VehicleConfig` field and
    the encounter's ``max_speed_change_m_s``."""
    vehicle = encounter.vehicle
    out = {}
    for f in fields(VehicleConfig):
        value = getattr(vehicle, f.name)
        out[f.name] = list(value) if isinstance(value, tuple) else value
    out["max_speed_change_m_s"] = encounter.max_speed_change_m_s
    return out


def _vehicle_fields(doc: Mapping) -> dict:
    """The encounter fields a document's ``vehicle`` section gives (none when it has none)."""
    if "vehicle" not in doc:
        return {}
    section = doc["vehicle"]
    if not isinstance(section, dict):
        raise ValueError("vehicle must be a JSON object of VehicleConfig fields and max_speed_change_m_s")
    unknown = sorted(set(section) - set(VEHICLE_KEYS))
    if unknown:
        raise ValueError(f"vehicle.{_short(unknown[0])} is not a vehicle setting; use {', '.join(VEHICLE_KEYS)}")
    missing = [k for k in VEHICLE_KEYS if k not in section]
    if missing:
        raise ValueError(f"vehicle.{missing[0]} is missing; the section records every one of {', '.join(VEHICLE_KEYS)}")
    for key, value in section.items():
        numbers = value if key == "principal_inertia_kg_m2" and isinstance(value, list) else [value]
        if key == "principal_inertia_kg_m2" and value is None:
            continue
        if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in numbers):
            raise ValueError(f"vehicle.{key}={_short(value)} is not a number")
    settings = {k: v for k, v in section.items() if k != "max_speed_change_m_s"}
    try:
        vehicle = VehicleConfig(**settings)
    except ValueError as exc:
        raise ValueError(f"vehicle: {exc}") from None
    return {"vehicle": vehicle, "max_speed_change_m_s": float(section["max_speed_change_m_s"])}


def maneuver_settings(encounter: EncounterConfig) -> dict:
    """The maneuver family a network was trained for, as a network file records it (key
    ``maneuver``; absent for the paper's ``sc/dc`` family): the family and, for ``vc``, every
    setting of :class:`~drake_ca.core.config.VerticalEncounterConfig` beyond EncounterConfig's."""
    out = {"maneuver_family": encounter.maneuver_family}
    if isinstance(encounter, VerticalEncounterConfig):
        base = {f.name for f in fields(EncounterConfig)}
        out.update({f.name: getattr(encounter, f.name) for f in fields(VerticalEncounterConfig) if f.name not in base})
        if not out["speed_order_ratio"]:  # off: the files written before it stay the same
            del out["speed_order_ratio"]
    return out


def encounter_config_from_document(doc: Mapping) -> EncounterConfig:
    """The encounter configuration a validated network document implies: its input scaling, when
    it has a ``maneuver`` key its maneuver family, and when it has a ``vehicle`` key its vehicle
    (ValueError names a bad setting)."""
    scaling = doc["input_scaling"]
    kwargs = {"position_bound_m": float(scaling["position_bound_m"]),
              "velocity_bound_m_s": float(scaling["velocity_bound_m_s"]), **_vehicle_fields(doc)}
    settings = doc.get("maneuver")
    if settings is None:
        return EncounterConfig(**kwargs)
    if not isinstance(settings, dict):
        raise ValueError("maneuver must be a JSON object naming maneuver_family and its settings")
    name = settings.get("maneuver_family")
    cls = family_named(name).config_class
    allowed = {f.name for f in fields(cls)} - {f.name for f in fields(EncounterConfig)}
    if not allowed:
        if set(settings) != {"maneuver_family"}:
            raise ValueError(f"maneuver: family {name!r} takes no other settings")
        return EncounterConfig(maneuver_family=name, **kwargs)
    unknown = sorted(set(settings) - allowed - {"maneuver_family"})
    if unknown:
        raise ValueError(f"maneuver.{unknown[0]} is not a setting of the {name} family; use {', '.join(sorted(allowed))}")
    return cls(**kwargs, **{k: v for k, v in settings.items() if k != "maneuver_family"})


def save_network(
    path: str | os.PathLike,
    genome: Genome,
    metadata: Mapping | None = None,
    *,
    encounter: EncounterConfig | None = None,
) -> Path:
    """Validate and save a network as versioned JSON (temporary file, then rename)."""
    validate_genome(genome)
    return write_json_atomic(path, network_document(genome, metadata, encounter))


def network_from_document(doc) -> tuple[Genome, dict]:
    """Validate a network document; return ``(genome, document)``."""
    if not isinstance(doc, dict):
        raise ValueError("a network file must hold a JSON object")
    if doc.get("schema") != SCHEMA:
        raise ValueError(f"schema={_short(doc.get('schema'))}; a {SCHEMA!r} document is required")
    if type(doc.get("schema_version")) is not int or doc["schema_version"] != SCHEMA_VERSION:
        raise ValueError(
            f"schema_version={_short(doc.get('schema_version'))} is not supported; version {SCHEMA_VERSION} is required"
        )
    if type(doc.get("n_inputs")) is not int or doc["n_inputs"] != N_INPUTS:
        raise ValueError(
            f"n_inputs={_short(doc.get('n_inputs'))}; the network must have {N_INPUTS} inputs"
        )
    outs = doc.get("outputs")
    if not isinstance(outs, list) or [
        o.get("range") if isinstance(o, dict) else None for o in outs
    ] != [list(r) for r in OUTPUT_RANGES]:
        raise ValueError(f"outputs do not match the output ranges {OUTPUT_RANGES}")
    if doc.get("output_scaling") != OUTPUT_SCALING:
        raise ValueError(
            f"output_scaling={doc.get('output_scaling')!r}; {OUTPUT_SCALING!r} is required"
        )
    scaling = doc.get("input_scaling")
    if not isinstance(scaling, dict):
        raise ValueError("input_scaling must be a JSON object with position_bound_m and velocity_bound_m_s")
    for key in ("position_bound_m", "velocity_bound_m_s"):
        value = scaling.get(key)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"input_scaling.{key}={value!r} is not a number; "
                             f"a number in {interval(0.0, MAX_INPUT_SCALING, low_open=True)} is required")
        check_range(f"input_scaling.{key}", value, 0.0, MAX_INPUT_SCALING, low_open=True)
    acts = doc.get("activations")
    if not isinstance(acts, dict) or set(acts) != set(ACTIVATIONS):
        raise ValueError(f"activations must name exactly {ACTIVATIONS}")
    encounter_config_from_document(doc)  # a bad maneuver section fails here, at load
    if "required_range" in doc:
        RequiredRange.from_dict(doc["required_range"])
    return genome_from_dict(doc), doc


def _short(v) -> str:
    text = repr(v)
    return text if len(text) <= 40 else text[:37] + "..."


_PARSED: dict[bytes, tuple[Genome, dict]] = {}
"""Validated ``(genome, document)`` by the SHA-256 of the file's bytes (:func:`load_network`)."""
MAX_PARSED = 128
"""Most parsed network files kept per process (the oldest is dropped first)."""
STATS = {"parsed": 0}
"""Network files parsed and validated in this process (the tests count them)."""


def load_network(path: str | os.PathLike) -> tuple[Genome, dict]:
    """Load and validate a network file; return ``(genome, document)``.

    The one loader of network files: a file is parsed and validated once per process (keyed by
    its content, so a rewritten file is read again); every call returns its own copy of the
    document.

    Raises:
        ValueError: bad JSON, wrong schema or version, wrong input count, unknown activation,
            dangling edge, cycle, or any other inconsistency (the message says which).
    """
    p = Path(path)
    if p.is_dir():
        raise ValueError(f"network file {str(p)!r} is a directory; a network JSON file is required")
    if not p.is_file():
        raise FileNotFoundError(f"network file {str(p)!r} does not exist")
    size = p.stat().st_size
    if size > MAX_INPUT_FILE_BYTES:
        raise ValueError(f"network file {str(p)!r} has {size} bytes; at most {MAX_INPUT_FILE_BYTES} are allowed")
    data = p.read_bytes()
    key = hashlib.sha256(data).digest()
    hit = _PARSED.get(key)
    if hit is None:
        hit = _parse(path, data)
        if len(_PARSED) >= MAX_PARSED:
            _PARSED.pop(next(iter(_PARSED)))
        _PARSED[key] = hit
        STATS["parsed"] += 1
    genome, doc = hit
    return genome, copy.deepcopy(doc)


def _parse(path, data: bytes) -> tuple[Genome, dict]:
    try:
        doc = json.loads(data.decode("utf-8"))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not valid JSON ({exc})") from exc
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not valid JSON (not UTF-8 text)") from None
    except RecursionError:
        raise ValueError(f"{path}: the JSON is nested too deeply") from None
    try:
        return network_from_document(doc)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from exc
