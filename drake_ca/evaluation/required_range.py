"""R_req of a network file: computed (:mod:`drake_ca.core.required_range`) and recorded in it.

``drake-ca required-range [--policy FILE] [--write]`` (:mod:`drake_ca.cli.required_range`)
calls :func:`model_required_range`; with ``write`` the file gains (or has replaced) its
``required_range`` section, written through a temporary file and a rename. The network itself
is untouched, so a training run's ``best.json`` plus this step reproduces the committed file.

That table holds against a **cooperating twin** flying the split (the lower role descends).
:func:`protocol_required_range` is the range of the **hedge** protocol (docs/protocol.md), which
holds whatever the peer does: a cooperating twin, a straight peer, an ORCA peer (bounded by the
straight one). It is the worst case over those peers of the protocol's closed-form timelines
(:mod:`drake_ca.evaluation.hedge_design`, R_req's convention: both UAVs at R_req's slowest speed,
zero miss, the monitor's period as lag), one table per coordination source and its protocol
(:data:`PROTOCOLS`), recorded under ``required_range_any_peer`` with the protocol's settings and
the peers it claims (:data:`ANY_PEER`). :func:`any_peer_at_latency` is that table for a
sensor of another latency: the closed form's own latency sensitivity, which is larger than the
latency itself (the lower levels learn their peer's level a latency late as well).
"""

from __future__ import annotations

from dataclasses import replace
from functools import lru_cache
from pathlib import Path

import numpy as np
from tqdm import tqdm

from drake_ca.core.atomic import write_json_atomic
from drake_ca.core.config import EncounterConfig, as_vertical_config
from drake_ca.core.family import family_of
from drake_ca.core.network import NetworkBatch, load_network
from drake_ca.core.network_io import encounter_config_from_document
from drake_ca.core.required_range import (
    DEFAULT_ANGLES_DEG,
    RequiredRange,
    SensorModel,
    nominal_closing_speed_m_s,
    required_ranges,
    undefined_angles_check,
    vehicle_sensor,
)
from drake_ca.core.sensing import COORDINATION, ProtocolConfig
from drake_ca.core.vehicle_choice import VehicleChoice
from drake_ca.evaluation.hedge_design import Protocol, Timing, design_table

CHUNK_ANGLES = 3
"""Angles per computation step (the progress bar's unit); the draws are the same in each."""
ANY_PEER = ("cooperative", "straight", "orca")
"""The peers the hedge protocol's table claims."""
SECTION_ANY_PEER = "required_range_any_peer"
"""The model file's section of the hedge protocol's tables."""


def model_required_range(path, *, sensor: SensorModel | None = None, angles_deg=None, write: bool = False,
                         progress: bool = True, vehicle: VehicleChoice | None = None) -> RequiredRange:
    """R_req of the network file at ``path`` (a ``vc`` model) at ``angles_deg`` (default
    :data:`~drake_ca.core.required_range.DEFAULT_ANGLES_DEG`); with ``write``, recorded in it.

    The model's encounter distribution is flown by the vehicle the network file records (the
    paper's when it records none), or by ``vehicle`` when that is another one; ``write`` records
    only the table of the file's own vehicle. The draws' speeds are fitted to the vehicle flown
    (:func:`~drake_ca.core.required_range.vehicle_sensor`). A model whose pushes the vehicle cannot fly
    (``max_push_g`` above ``thrust_to_weight - 1``) is refused: R_req does not veto unflyable
    plans."""
    path = Path(path)
    genome, doc = load_network(path)
    config = encounter_config_from_document(doc)
    if vehicle is not None and not vehicle.is_default and vehicle.vehicle != config.vehicle:
        if write:
            raise ValueError(f"--write records the R_req of the vehicle {str(path)!r} was trained for; "
                             f"drop --write for --vehicle {vehicle.name}")
        climb_g = vehicle.vehicle.thrust_to_weight - 1.0
        if getattr(config, "max_push_g", 0.0) > climb_g:  # R_req does not veto unflyable plans
            raise ValueError(f"policy {str(path)!r} pushes up to max_push_g={config.max_push_g:g} g; vehicle "
                             f"{vehicle.name} climbs at most (thrust_to_weight - 1) = {climb_g:.3g} g")
        config = vehicle.encounter_config(config)
    if not family_of(config).has_required_range:
        raise ValueError(f"policy {str(path)!r}: R_req is defined for the vertical family (vc) only; "
                         f"this network is {config.maneuver_family}")
    sensor = vehicle_sensor(SensorModel() if sensor is None else sensor, config)
    angles = DEFAULT_ANGLES_DEG if angles_deg is None else np.atleast_1d(np.asarray(angles_deg, dtype=float))
    policy = NetworkBatch([genome])
    parts = []
    chunks = [angles[i:i + CHUNK_ANGLES] for i in range(0, angles.size, CHUNK_ANGLES)]
    for chunk in tqdm(chunks, desc="R_req", unit="step", disable=not progress):
        parts.append(required_ranges(policy, chunk, config=config, sensor=sensor, strict=False))
    result = RequiredRange(angles, *(np.concatenate([getattr(p, k) for p in parts])
                                     for k in ("time_to_go_s", "r_req_nominal_m", "excluded")), sensor,
                           parts[0].floor_m)
    undefined_angles_check(result.angles_deg, result.time_to_go_s, sensor)  # every such angle, not one chunk's
    if write:
        doc = dict(doc)
        doc["required_range"] = result.as_dict()
        write_json_atomic(path, doc)
    return result


PROTOCOLS = {
    "observed": ProtocolConfig(hedge_push_g=1.8, middle_push_g=3.4, climb_band_m=20.0, coordination="observed"),
    "broadcast_id": ProtocolConfig(hedge_push_g=2.5, climb_band_m=20.0, coordination="broadcast_id"),
}
"""The hedge protocol of each coordination source (docs/protocol.md): three levels (5 / 3.4 / 1.8 g)
for roles the UAVs observe, two (5 / 2.5 g) for roles broadcast identities order; a climb band of
20 m above the cruise altitude (the config's below)."""
PROTOCOL_FIELDS = ("hedge_push_g", "middle_push_g", "climb_band_m")
"""The protocol settings an any-peer table holds on (with its coordination source)."""


def _design(protocol: ProtocolConfig) -> Protocol:
    """The closed-form design's protocol of a :class:`ProtocolConfig`."""
    if protocol.three_levels:
        return Protocol(kind="three_level", source="observed", lower_g=protocol.hedge_push_g,
                        middle_g=protocol.middle_push_g)
    return Protocol(kind="two_level", source=protocol.coordination, lower_g=protocol.hedge_push_g)


def protocol_required_range(path, *, protocols: dict | None = None, angles_deg=None, write: bool = False) -> dict:
    """The hedge protocol's R_req of the vertical network file at ``path`` for each coordination
    source (module docstring; ``protocols``: source -> :class:`ProtocolConfig`, default
    :data:`PROTOCOLS`): ``{"protocol", "peers", "tables": {source: RequiredRange}, "settings":
    {source: {hedge_push_g, middle_push_g, climb_band_m}}}``; with ``write`` recorded in the
    file's ``required_range_any_peer`` section."""
    path = Path(path)
    _, doc = load_network(path)
    config = encounter_config_from_document(doc)
    if not family_of(config).has_required_range:
        raise ValueError(f"policy {str(path)!r}: R_req is defined for the vertical family (vc) only; "
                         f"this network is {config.maneuver_family}")
    protocols = PROTOCOLS if protocols is None else protocols
    angles = DEFAULT_ANGLES_DEG if angles_deg is None else np.atleast_1d(np.asarray(angles_deg, dtype=float))
    sensor = SensorModel()
    floor = config.required_separation_m + config.separation_margin_m
    tables, settings = {}, {}
    for source in COORDINATION:
        protocol = protocols[source]
        if not protocol.hedges or protocol.coordination != source:
            raise ValueError(f"protocols[{source!r}]: a hedge protocol of coordination {source!r} is required")
        t_go = closed_form_time_to_go(config, protocol, tuple(angles.tolist()), sensor.latency_s,
                                      sensor.sensor_period_s)
        tables[source] = RequiredRange(angles, t_go, np.maximum(t_go * nominal_closing_speed_m_s(angles, config), floor),
                                       np.zeros(angles.size, dtype=int), sensor, floor)
        settings[source] = {k: float(getattr(protocol, k)) for k in PROTOCOL_FIELDS}
    result = {"protocol": "hedge", "peers": list(ANY_PEER), "tables": tables, "settings": settings}
    if write:
        doc = dict(doc)
        doc[SECTION_ANY_PEER] = {**result, "tables": {k: v.as_dict() for k, v in tables.items()}}
        write_json_atomic(path, doc)
    return result


@lru_cache(maxsize=16)
def closed_form_time_to_go(config: EncounterConfig, protocol: ProtocolConfig, angles_deg: tuple, latency_s: float,
                           sensor_period_s: float) -> np.ndarray:
    """The hedge ``protocol``'s any-peer time to go (s) at ``angles_deg``: the worst common case of
    its closed-form timelines (:func:`~drake_ca.evaluation.hedge_design.design_table`, R_req's
    convention and the monitor's period as lag) for a sensor of ``latency_s`` and
    ``sensor_period_s``, in the band 8 m below (the config's) and ``climb_band_m`` above. Cached:
    a campaign asks for the same table once per check and once per run."""
    angles = np.asarray(angles_deg, dtype=float)
    band = (config.altitude_band_m, protocol.climb_band_m or config.altitude_band_m)
    timing = Timing(latency_s=float(latency_s), sensor_period_s=float(sensor_period_s))
    worst = design_table(_design(protocol), angles, config=config, timing=timing, limit_m=np.ones(angles.size),
                         band_m=band)["worst"]
    t_go = np.asarray(worst["time_to_go_s"], dtype=float)
    t_go.setflags(write=False)  # shared by the cache
    return t_go


def any_peer_at_latency(table: RequiredRange, config: EncounterConfig, protocol: ProtocolConfig,
                        latency_s: float) -> RequiredRange:
    """The hedge's any-peer ``table`` (of ``protocol``, recorded at the sensor latency ``L0 =
    table.sensor.latency_s``) for a sensor of latency ``L = latency_s``.

    Latency costs the hedge twice. The first in-range report arrives ``L`` late, so the decision
    comes ``L`` later on the approach (what :meth:`RequiredRange.r_req_m` adds: all of it for a
    table with no switch to learn, as the split's). And each lower level learns its peer's level ``L`` late
    too: its switch comes at ``reaction + threshold / da + L + lag + reaction`` after the
    decision (:func:`~drake_ca.evaluation.hedge_design.learn_time`), ``L - L0`` later, so the
    decision-to-closest-approach time t_req it needs grows as well. With three levels ``da`` is
    small (3.2 g for the middle, against 5 g for the two-level lower) and the pair climbs only
    1.6 g apart until the switch, so t_req grows by 0.5-0.6 (L - L0) at 60-180 deg (92 ms at
    200 ms of latency, 180 deg); with two levels by 0.1-0.15 (L - L0). The time to go here is
    therefore ``table + T(L) - T(L0)``, ``T`` the protocol's closed-form time to go
    (:func:`closed_form_time_to_go`): ``L - L0`` for the decision plus the closed form's growth
    of t_req; for a table that is that closed form (as ``protocol_required_range`` writes it),
    ``T(L)`` itself up to the table's rounding. ``L == L0`` returns ``table`` itself.

    Args:
        table: the any-peer table of ``protocol``'s coordination source
            (:func:`any_peer_table`).
        config: the network file's encounter configuration (the vehicle and its pushes).
        protocol: the hedge protocol the table holds on.
        latency_s: the sensor latency to hold on (s, 0-1).

    Returns:
        A table whose ``sensor.latency_s`` is ``latency_s`` (so ``r_req_m(..., latency_s)`` adds
        nothing more) and whose nominal ranges are its time to go x the nominal closing speed;
        angles, excluded counts and floor are the table's.
    """
    if float(latency_s) == table.sensor.latency_s:
        return table
    angles = tuple(np.asarray(table.angles_deg, dtype=float).tolist())
    period = table.sensor.sensor_period_s
    growth = (closed_form_time_to_go(config, protocol, angles, float(latency_s), period)
              - closed_form_time_to_go(config, protocol, angles, table.sensor.latency_s, period))
    t_go = table.time_to_go_s + growth
    nominal = np.maximum(t_go * nominal_closing_speed_m_s(table.angles_deg, config), table.floor_m)
    return RequiredRange(table.angles_deg, t_go, nominal, table.excluded,
                         replace(table.sensor, latency_s=float(latency_s)), table.floor_m)


def split_any_peer_table(table: RequiredRange, config: EncounterConfig) -> RequiredRange:
    """The split's range against any peer: the cooperating-twin ``table`` of a vertical model of
    ``config`` (its vehicle, pushes and band) plus, per angle, what a lone UAV needs beyond a twin
    pair in the closed form of the split as the model flies it (``hedge_design``'s ``split``: the
    worst of a straight peer with the own UAV upper or lower, less the twin case, when positive),
    at the table's sensor latency and period and its slowest speed.

    The twin table keeps what the closed form leaves out (the sensor's noise, the draws' misses);
    the surcharge is what a peer that does not push costs: the lower role descends alone until its
    monitor's first escape, then climbs or keeps descending, whichever it predicts best. ORCA is
    bounded by a straight peer (it stays level; its turn only adds to the miss).
    """
    cfg = as_vertical_config(config)
    angles = np.asarray(table.angles_deg, dtype=float)
    timing = Timing(latency_s=table.sensor.latency_s, sensor_period_s=table.sensor.sensor_period_s)
    rows = design_table(Protocol(kind="split", source="observed", upper_g=cfg.max_push_g, lower_g=0.0), angles,
                        config=cfg, timing=timing, limit_m=np.ones(angles.size),
                        speed_m_s=table.sensor.speed_min_m_s)
    alone = np.maximum(rows["straight_upper"]["time_to_go_s"], rows["straight_lower"]["time_to_go_s"])
    t_go = table.time_to_go_s + np.maximum(alone - rows["twin"]["time_to_go_s"], 0.0)
    nominal = np.maximum(t_go * nominal_closing_speed_m_s(angles, cfg), table.floor_m)
    return RequiredRange(table.angles_deg, t_go, nominal, table.excluded, table.sensor, table.floor_m)


def load_required_range(path, *, peers: str = "cooperative", coordination: str = "observed") -> RequiredRange | None:
    """The R_req a network file records (None if it has none): ``peers="cooperative"`` the split's
    (a cooperating twin), ``"any"`` the hedge protocol's for ``coordination``."""
    _, doc = load_network(path)
    if peers == "cooperative":
        data = doc.get("required_range")
        return None if data is None else RequiredRange.from_dict(data)
    if peers != "any":
        raise ValueError(f"peers={peers!r} is not allowed; use 'cooperative' or 'any'")
    section = doc.get(SECTION_ANY_PEER)
    if section is None:
        return None
    return any_peer_table(section, coordination)


def any_peer_table(section: dict, coordination: str, protocol: ProtocolConfig | None = None) -> RequiredRange:
    """The ``required_range_any_peer`` section's table of ``coordination``; a one-line ValueError for
    an unknown source, a section that does not claim every peer of :data:`ANY_PEER`, or (with
    ``protocol``) a protocol other than the one the table holds on."""
    if coordination not in COORDINATION:
        raise ValueError(f"coordination={coordination!r} is not allowed; use one of {', '.join(COORDINATION)}")
    peers = section.get("peers") if isinstance(section, dict) else None
    missing = [p for p in ANY_PEER if not isinstance(peers, list) or p not in peers]
    if missing:
        raise ValueError(f"{SECTION_ANY_PEER}.peers does not claim {', '.join(missing)}; an any-peer table "
                         f"must cover {', '.join(ANY_PEER)}")
    tables = section.get("tables")
    if not isinstance(tables, dict) or coordination not in tables:
        raise ValueError(f"{SECTION_ANY_PEER}.tables has no {coordination!r} table")
    if protocol is not None:
        held = (section.get("settings") or {}).get(coordination, {})
        for name in PROTOCOL_FIELDS:
            if held.get(name) != float(getattr(protocol, name)):
                raise ValueError(f"{name}={getattr(protocol, name)!r} is not allowed; the model file's "
                                 f"{coordination} table holds on {name} = {held.get(name)!r}")
    return RequiredRange.from_dict(tables[coordination])


__all__ = ["ANY_PEER", "CHUNK_ANGLES", "PROTOCOLS", "PROTOCOL_FIELDS", "SECTION_ANY_PEER", "any_peer_table",
           "any_peer_at_latency", "closed_form_time_to_go", "load_required_range", "model_required_range",
           "protocol_required_range", "split_any_peer_table"]
