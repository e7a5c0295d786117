"""Encounters between different UAVs, flown in Drake (issue 25, item 4; docs/vehicles.md).

UAV a is preset A flying its own committed model (:func:`model_path`), UAV b preset B flying
its own; each flies at its preset's cruise speed, on the standard encounter's collision course
(both reach the crossing point together, :func:`drake_ca.core.encounter.standard_encounter` with
B's own speed), with perfect sensing and the flatness controller, as :func:`drake_ca.sim.simulation.simulate`
flies a twin. Each UAV's plant, controller and decision pipeline are its own
(:class:`drake_ca.systems.world.UavSpec` overrides); the pair collides below the d_col of both
airframes (:func:`drake_ca.core.config.pair_collision_distance_m`).

**The pair's detection range** (:func:`pair_required_range_m`). Each model's R_req table holds,
per approach angle, the time to go its twin pair needs (``RequiredRange.time_to_go_s``: R_req =
time to go x closing speed). A pair of different UAVs is given the larger of the two UAVs' own
tables at the pair's closing speed |v_a - v_b| (each table with its own floor): the time to go
of the UAV that needs longer. With the peer's class broadcast each UAV can take that maximum;
a UAV that does not know its peer's class assumes the least capable preset, the largest of
every preset's table at that angle. A twin pair's range is its own table's, so twins fly
exactly what ``simulate`` flies at that preset's R_req. The rules (:data:`RANGE_RULES`):

* ``"pair"``: both UAVs at the larger of the two tables (the peer's class known, broadcast);
* ``"any"``: both at the largest of every preset's table (the class unknown: the least capable);
* ``"own"``: each UAV at its own table, as if its peer were its twin (what a UAV that ignores
  the peer's class would do; the contrast that shows why the pair needs the larger);
* ``"pair_any_peer"`` and ``"any_any_peer"``: as ``"pair"`` and ``"any"``, on each preset's
  **any-peer** table (:attr:`PairModel.any_peer`): its twin table plus the closed-form surcharge
  of a peer that does not push (:func:`drake_ca.evaluation.required_range.split_any_peer_table`).
  These are the ranges at which a UAV flying the split with its monitor separates alone from a
  straight peer (docs/vehicles.md, "A straight peer").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cache
from pathlib import Path

import numpy as np

from drake_ca.core.config import EncounterConfig, pair_collision_distance_m
from drake_ca.core.encounter import check_angle, standard_encounter
from drake_ca.core.errors import check_range
from drake_ca.core.paths import DEFAULT_POLICY
from drake_ca.core.required_range import RequiredRange
from drake_ca.core.sensing import MonitorConfig, ObservationModel
from drake_ca.core.vehicles import PRESETS, preset
from drake_ca.evaluation.generalisation import load_policy
from drake_ca.evaluation.required_range import load_required_range, split_any_peer_table
from drake_ca.sim.flight import DEFAULT_ACCURACY, WITNESS_ACCURACY, Flight, build_and_fly
from drake_ca.sim.simulation import encounter_end_time
from drake_ca.systems.uav import DEFAULT_CONTROLLER
from drake_ca.systems.world import DEFAULT_LEAD_TIME_S, DEFAULT_LOG_PERIOD_S

PAIR_PRESETS = tuple(PRESETS)
"""The presets that meet (every one has a committed model)."""
RANGE_RULES = ("pair", "any", "own", "pair_any_peer", "any_any_peer")
"""How the two UAVs' detection ranges are chosen (module docstring)."""
SHARED_RANGE_RULES = tuple(r for r in RANGE_RULES if r != "own")
"""The rules that give both UAVs one range (every one but ``"own"``)."""
PEERS = ("cooperative", "straight")
"""What UAV b does: fly its own model, or fly straight (a peer that does not cooperate)."""


def model_path(name: str) -> Path:
    """The committed model of preset ``name``: the paper's vehicle flies ``agent_best.json``,
    every other preset ``<name>/agent_best.json`` beside it."""
    preset(name)  # an unknown name is one line listing the presets
    return DEFAULT_POLICY if name == "paper" else DEFAULT_POLICY.parent / name / DEFAULT_POLICY.name


@dataclass(frozen=True)
class PairModel:
    """One preset as it meets others: its model's policy, its encounter configuration (the file's:
    vehicle, family settings, input scaling) and its R_req table against a twin."""

    name: str
    policy: object
    config: EncounterConfig
    table: RequiredRange
    any_peer: RequiredRange
    """Its range against any peer (:func:`drake_ca.evaluation.required_range.split_any_peer_table`
    of :attr:`table`): a cooperating twin, a straight peer, an ORCA peer."""

    @property
    def speed_m_s(self) -> float:
        """Its cruise speed (the model file's vehicle)."""
        return self.config.speed_m_s


@cache
def pair_model(name: str) -> PairModel:
    """The :class:`PairModel` of preset ``name`` (each file read once per process).

    Raises:
        ValueError: an unknown preset, or a model file without an R_req table or of a vehicle
            other than the preset's.
    """
    path = model_path(name)
    batch, _genome, _doc, config, _ = load_policy(path)
    if config.vehicle != preset(name).vehicle_config():
        raise ValueError(f"{path}: its vehicle is not preset {name!r}'s")
    table = load_required_range(path)
    if table is None:
        raise ValueError(f"{path} records no R_req table; run drake-ca required-range --write")
    return PairModel(name=name, policy=batch, config=config, table=table,
                     any_peer=split_any_peer_table(table, config))


def closing_speed_m_s(angle_deg: float, speed_a_m_s: float, speed_b_m_s: float) -> float:
    """|v_a - v_b| of two UAVs at these speeds whose courses differ by ``angle_deg``."""
    half = math.sin(math.radians(float(check_angle(angle_deg))) / 2.0)
    dv = speed_a_m_s - speed_b_m_s
    return math.sqrt(dv * dv + 4.0 * speed_a_m_s * speed_b_m_s * half * half)


def pair_required_range_m(angle_deg: float, a: str, b: str, *, known_class: bool = True,
                          any_peer: bool = False) -> float:
    """The detection range of presets ``a`` and ``b`` meeting at ``angle_deg`` (module docstring):
    the largest of both UAVs' R_req tables at the pair's closing speed, or (``known_class=False``)
    of every preset's; ``any_peer``: of their any-peer tables."""
    v_c = closing_speed_m_s(angle_deg, pair_model(a).speed_m_s, pair_model(b).speed_m_s)
    return pair_range_at_m(angle_deg, a, b, v_c, known_class=known_class, any_peer=any_peer)


def pair_range_at_m(angle_deg: float, a: str, b: str, closing_speed_m_s: float, *, known_class: bool = True,
                    any_peer: bool = False, latency_s: float | None = None) -> float:
    """:func:`pair_required_range_m` at a given closing speed (the UAVs' speeds drawn apart from
    their cruise speeds); ``latency_s`` replaces each table's latency
    (:meth:`~drake_ca.core.required_range.RequiredRange.r_req_m`)."""
    names = (a, b) if known_class else PAIR_PRESETS
    tables = [pair_model(n).any_peer if any_peer else pair_model(n).table for n in names]
    return max(float(t.r_req_m(angle_deg, closing_speed_m_s, latency_s)) for t in tables)


def rule_range_at_m(rule: str, angle_deg: float, a: str, b: str, closing_speed_m_s: float,
                    latency_s: float | None = None) -> float:
    """The one range of both UAVs under ``rule`` (:data:`SHARED_RANGE_RULES`) at a closing speed."""
    if rule not in SHARED_RANGE_RULES:
        raise ValueError(f"rule={rule!r} is not allowed; use one of {', '.join(SHARED_RANGE_RULES)}")
    return pair_range_at_m(angle_deg, a, b, closing_speed_m_s, known_class=rule.startswith("pair"),
                           any_peer=rule.endswith("any_peer"), latency_s=latency_s)


def assumed_peer_diameter_m(rule: str, peer: str) -> float:
    """The peer airframe a UAV plans against (its config's ``peer_diameter_m``) under ``rule``: the
    peer's own diameter where its class is known (``"pair"``, ``"pair_any_peer"``), the largest
    preset's where it is not (``"any"``, ``"any_any_peer"``: the largest airframe is the least
    favourable), 0 (a twin, its own) for ``"own"``."""
    if rule not in RANGE_RULES:
        raise ValueError(f"rule={rule!r} is not allowed; use one of {', '.join(RANGE_RULES)}")
    if rule == "own":
        return 0.0
    if rule.startswith("pair"):
        return preset(peer).diameter_m
    return max(preset(n).diameter_m for n in PAIR_PRESETS)


def detection_ranges_m(angle_deg: float, a: str, b: str, rule: str = "pair") -> dict:
    """Each UAV's detection range (``{"a": m, "b": m}``) under ``rule`` (:data:`RANGE_RULES`).

    Raises:
        ValueError: an unknown rule or preset.
    """
    if rule not in RANGE_RULES:
        raise ValueError(f"rule={rule!r} is not allowed; use one of {', '.join(RANGE_RULES)}")
    ma, mb = pair_model(a), pair_model(b)
    v_c = closing_speed_m_s(angle_deg, ma.speed_m_s, mb.speed_m_s)
    if rule != "own":
        r = rule_range_at_m(rule, angle_deg, a, b, v_c)
        return {"a": r, "b": r}
    return {key: float(m.table.r_req_m(angle_deg, v_c)) for key, m in (("a", ma), ("b", mb))}


@dataclass(frozen=True)
class MixedFlight:
    """One flown encounter of UAV a (preset ``a``) and UAV b (preset ``b``)."""

    a: str
    b: str
    angle_deg: float
    ranges_m: dict
    """Each UAV's detection range, by key (``"a"``, ``"b"``)."""
    closing_speed_m_s: float
    flight: Flight

    @property
    def range_m(self) -> float:
        """The larger of the two detection ranges (the UAVs start this far apart)."""
        return max(self.ranges_m.values())

    @property
    def min_separation_m(self) -> float:
        """The flown closest pass (m)."""
        return self.flight.min_separation_m

    @property
    def collision_distance_m(self) -> float:
        """The pair's d_col (both airframes)."""
        return self.flight.collision_distance_m

    @property
    def collided(self) -> bool:
        """Diverged, or closer than the pair's d_col."""
        return self.flight.collided

    def vertical_separation_m(self, t_s: float | None = None) -> float:
        """|z_a - z_b| flown at ``t_s`` (None: the closest pass), linear between logged samples."""
        t = self.flight.t_closest_s if t_s is None else float(t_s)
        z = [float(np.interp(t, self.flight.times_s, self.flight.states[k][:, 2])) for k in ("a", "b")]
        return abs(z[0] - z[1])


def fly_mixed(a: str, b: str, angle_deg: float, range_m: float | None = None, *,
              rule: str = "pair", world_heading_deg: float = 0.0, controller: str = DEFAULT_CONTROLLER,
              lead_time_s: float = DEFAULT_LEAD_TIME_S, accuracy: float = DEFAULT_ACCURACY,
              log_period_s: float = DEFAULT_LOG_PERIOD_S, monitor: MonitorConfig | None = None,
              peer: str = "cooperative", plan_for_peer: bool = False) -> MixedFlight:
    """Fly preset ``a`` (UAV a, along +x) against preset ``b`` (UAV b, turned by ``angle_deg``).

    Args:
        a, b: Preset names (:data:`PAIR_PRESETS`); each flies its own model at its cruise speed.
        angle_deg: Approach angle in (0, 180].
        range_m: Detection range of both UAVs; None: ``rule``'s (:func:`detection_ranges_m`).
        rule: With ``range_m`` None, how the ranges are chosen (:data:`RANGE_RULES`).
        world_heading_deg: The whole encounter turned by this (0: A flies along +x, the world
            course 0, at the course rule's 0/360 wrap).
        controller: Both UAVs' tracking controller.
        lead_time_s: Straight flight before the UAVs are ``range_m`` apart.
        accuracy, log_period_s: As :func:`drake_ca.sim.simulation.simulate`'s.
        monitor: Both UAVs' monitor (None: none). With one, decisions are taken at the sensor's
            ticks, as :func:`drake_ca.sim.simulation.simulate` takes them with a monitor.
        peer: UAV b ``"cooperative"`` (its own model) or ``"straight"`` (it flies its line, preset
            ``b``'s airframe; :data:`PEERS`).
        plan_for_peer: Each UAV plans against the peer airframe ``rule`` assumes
            (:func:`assumed_peer_diameter_m`: its d_col, conflict and planned separations the
            pair's); False: against a twin, as its model file's configuration does.

    Raises:
        ValueError: an unknown preset or rule, a bad angle or range.
    """
    ma, mb = pair_model(a), pair_model(b)
    angle_deg = float(check_angle(angle_deg))
    if peer not in PEERS:
        raise ValueError(f"peer={peer!r} is not allowed; use one of {', '.join(PEERS)}")
    if range_m is None:
        ranges = detection_ranges_m(angle_deg, a, b, rule)
    else:
        check_range("range_m", range_m, 0.0, math.inf, low_open=True)
        ranges = {"a": float(range_m), "b": float(range_m)}
    # the pair starts at the larger range: the other UAV detects later, on its own range
    range_m = max(ranges.values())
    # equal speeds: the twins' formula, so a twin is simulate's encounter bit for bit
    speed_b = None if mb.speed_m_s == ma.speed_m_s else mb.speed_m_s
    enc = standard_encounter(angle_deg, range_m, speed_m_s=ma.speed_m_s, speed_b_m_s=speed_b)
    # each model's own plan end at its geometric decision (a twin's is simulate's)
    t_end = max(encounter_end_time(enc, ranges[k], m.config, lead_time_s, policy=m.policy)
                for k, m in (("a", ma), ("b", mb)))
    enc = enc.at(-lead_time_s)
    if world_heading_deg:
        enc = enc.turned(math.radians(float(world_heading_deg)))
    obs = ObservationModel(monitor=monitor)
    configs = {"a": ma.config, "b": mb.config}
    if plan_for_peer:
        configs = {k: replace(m.config, peer_diameter_m=assumed_peer_diameter_m(rule, other))
                   for k, m, other in (("a", ma, b), ("b", mb, a))}
    build = dict(drivers=("decision", "decision" if peer == "cooperative" else "straight"), policy=ma.policy,
                 vehicle=ma.config.vehicle, encounter_config=ma.config, controller=controller, world_frame=True,
                 decision_trigger="witness" if monitor is None else "periodic", monitors=monitor is not None,
                 overrides=tuple({"encounter_config": configs[k], "policy": m.policy} for k, m in (("a", ma), ("b", mb))))
    one = ranges["a"] == ranges["b"]  # one range: the world's scalar, as simulate sets it
    flight, _ = build_and_fly(build, encounter=enc, detection_range_m=range_m if one else ranges,
                              observations={"a": obs, "b": obs}, t_end_s=t_end, accuracy=accuracy,
                              context_accuracy=min(accuracy, WITNESS_ACCURACY), max_step_s=log_period_s,
                              angle_deg=angle_deg)
    return MixedFlight(a=a, b=b, angle_deg=angle_deg, ranges_m=ranges,
                       closing_speed_m_s=closing_speed_m_s(angle_deg, ma.speed_m_s, mb.speed_m_s),
                       flight=flight)


def pairings(names=PAIR_PRESETS) -> list[tuple[str, str]]:
    """Every unordered pairing of ``names``, twins included (21 for the six presets)."""
    names = tuple(names)
    return [(x, y) for i, x in enumerate(names) for y in names[i:]]


def pair_collision_distance_of(a: str, b: str) -> float:
    """The d_col of presets ``a`` and ``b`` (:func:`pair_collision_distance_m` of their vehicles)."""
    return pair_collision_distance_m(preset(a).vehicle_config(), preset(b).vehicle_config())


__all__ = ["PAIR_PRESETS", "PEERS", "RANGE_RULES", "SHARED_RANGE_RULES", "MixedFlight", "PairModel", "assumed_peer_diameter_m",
           "closing_speed_m_s", "detection_ranges_m", "fly_mixed", "model_path",
           "pair_collision_distance_of", "pair_model", "pair_range_at_m", "pair_required_range_m", "pairings",
           "rule_range_at_m"]
