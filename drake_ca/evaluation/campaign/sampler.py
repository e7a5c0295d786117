"""Seeded encounter sampler (docs/campaign.md, "Sampler").

Sample ``i`` of case ``c`` draws everything from ``numpy.random.SeedSequence(campaign seed,
spawn_key=(crc32(case name), i))``: its first child draws the geometry and biases, the next
two give the observation seeds of UAV A and UAV B (each UAV sees the other independently),
the fourth the world heading, uniform over [0, 360) deg, by which the whole encounter is
turned when the case has ``world_heading``, and the fifth whether the encounter is reflected
about the world x-axis (probability 1/2, before the turn) when the case has ``world_mirror``.
A child is keyed by its index (``spawn(6)`` has ``spawn(5)``'s five first; the sixth draws the
broadcast identities and the phases of their Basic ID messages, the seventh the two vehicles of
a case with ``vehicle_a = vehicle_b = "mixed"``), and each draw
always comes from the same child whatever the settings, so a factor switched on or off does
not shift the others. All policies of a case fly the same samples (paired comparisons).

* angle: uniform over (lo, hi]; with ``head_on_share`` > 0 a mixture with a uniform band, and
  the importance weight p / q stored (1 otherwise);
* conflict with probability 1 - ``near_miss_share``: unmitigated horizontal miss distance
  uniform over [0, d_col); otherwise (a near-miss non-conflict) uniform over
  (d_col, factor d_col]; the side of the miss uniform;
* speeds: cruise for both, or each uniform over ``speed_m_s`` (``speed_mismatch``); with
  vehicles each UAV's own preset's cruise speed, or uniform over the speed range its R_req table
  holds for, and the miss distances in the pair's d_col (both airframes);
* biases: per UAV, per encounter, Gaussian with the case's bias std per axis;
* detection range: ``range_multiple`` x the model's geometric r*(theta) (the campaign's
  flyability veto, as in training), a fixed range, or R_req (``detection = "r_req"``): the
  model file's time to go at the sampled angle (``np.interp`` over its ``angles_deg``) times
  the sampled closing speed |v_b - v_a|; with ``r_req_latency_s`` the time to go is the
  table's minus the table's latency plus that latency. With vehicles the tables are the pair's,
  by the case's ``vehicle_range`` rule (:func:`drake_ca.evaluation.mixed_pairs.rule_range_at_m`).

r*(theta) is computed for aligned blocks of :data:`R_STAR_BLOCK` sample indices at a time, so a
sample's r* does not depend on how many samples are asked for (batch composition fixed).
"""

from __future__ import annotations

import math
import zlib
from dataclasses import replace

import numpy as np

from drake_ca.core.config import EncounterConfig
from drake_ca.core.detection import detection_ranges
from drake_ca.core.encounter import general_encounter
from drake_ca.core.portable import norm
from drake_ca.core.required_range import RequiredRange
from drake_ca.core.sensing import ObservationModel
from drake_ca.evaluation.campaign.config import CampaignConfig, Case
from drake_ca.evaluation.mixed_pairs import (
    PAIR_PRESETS,
    assumed_peer_diameter_m,
    pair_collision_distance_of,
    pair_model,
    rule_range_at_m,
)
from drake_ca.sim.campaign_rows import EncounterSpec

R_STAR_BLOCK = 256


def case_key(name: str) -> int:
    """Stable integer key of a case name (part of every sample's seed)."""
    return zlib.crc32(name.encode())


def seed_sequence(campaign_seed: int, case_name: str, index: int) -> np.random.SeedSequence:
    return np.random.SeedSequence(int(campaign_seed), spawn_key=(case_key(case_name), int(index)))


def draw_geometry(config: CampaignConfig, case: Case, index: int, enc: EncounterConfig) -> dict:
    """The sampled quantities of one encounter (no detection range yet)."""
    ss = seed_sequence(config.seed, case.name, index)
    s, f = config.sampler, case.factors
    # always seven children, each draw from its own index (module docstring)
    geo, obs_a, obs_b, turn, flip, ident, veh = ss.spawn(7)
    names = vehicles_of(f, veh)
    rng = np.random.default_rng(geo)
    u = rng.random(7)
    bias = rng.standard_normal(8)
    lo, hi = s.angle_deg
    b0, b1 = s.head_on_band_deg
    if u[0] < s.head_on_share:
        angle = b1 - u[1] * (b1 - b0)
    else:
        angle = hi - u[1] * (hi - lo)
    weight = 1.0
    if s.head_on_share > 0.0:
        q = (1.0 - s.head_on_share) / (hi - lo) + (s.head_on_share / (b1 - b0) if b0 < angle <= b1 else 0.0)
        weight = (1.0 / (hi - lo)) / q
    d_col = pair_collision_distance_of(*names) if names else enc.collision_distance_m
    conflict = bool(u[2] >= s.near_miss_share)
    if conflict:
        miss = u[3] * d_col
    else:
        miss = d_col + (1.0 - u[3]) * (s.near_miss_max_factor - 1.0) * d_col
    side = 1.0 if u[4] < 0.5 else -1.0
    if names:  # each UAV in its own preset's speeds: its cruise, or uniform over its R_req's range
        (lo_a, hi_a, v_a), (lo_b, hi_b, v_b) = (preset_speeds_m_s(n) for n in names)
        speed_a, speed_b = (lo_a + u[5] * (hi_a - lo_a), lo_b + u[6] * (hi_b - lo_b)) if f.speed_mismatch else (v_a, v_b)
    elif f.speed_mismatch:
        v_lo, v_hi = s.speed_m_s
        speed_a, speed_b = v_lo + u[5] * (v_hi - v_lo), v_lo + u[6] * (v_hi - v_lo)
    else:
        speed_a = speed_b = enc.speed_m_s
    obs = {}
    # the broadcast identities and first Basic ID messages (a sixth child: the other draws stay)
    id_rng = np.random.default_rng(ident)
    ids, phases = id_rng.integers(0, 2**62, 2), id_rng.uniform(0.0, 3.0, 2)
    for j, (key, child) in enumerate((("a", obs_a), ("b", obs_b))):
        seed = int(child.generate_state(1, np.uint32)[0])
        dist = vehicle_sensor_of(f.sensor, names[j]) if f.vehicle_sensor else f.sensor
        sensor = dist.draw(seed=seed, position_bias_unit=bias[4 * j:4 * j + 2],
                           velocity_bias_unit=bias[4 * j + 2:4 * j + 4])
        protocol = f.protocol(identity=int(ids[j]), id_phase_s=float(phases[j]))
        obs[key] = ObservationModel(sensor=sensor, estimator=f.estimator, monitor=f.monitor, protocol=protocol)
    return {
        "case": case.name, "sweep": case.sweep, "sample": int(index),
        "seed": f"{config.seed}:{case_key(case.name)}:{index}",
        "angle_deg": float(angle), "weight": float(weight), "conflict": conflict,
        "miss_distance_m": float(miss), "miss_side": side, "speed_a_m_s": float(speed_a),
        "speed_b_m_s": float(speed_b), "peer": f.peer, "sensor": f.sensor,
        "speed_mismatch": f.speed_mismatch, "detection": f.detection,
        "range_multiple": f.range_multiple if f.detection == "multiple" else math.nan,
        "observation_a": obs["a"], "observation_b": obs["b"],
        "world_heading_deg": float(360.0 * np.random.default_rng(turn).random()) if f.world_heading else 0.0,
        "world_mirror": bool(np.random.default_rng(flip).random() < 0.5) if f.world_mirror else False,
        "coordination": f.coordination, "hedge_push_g": float(f.hedge_push_g),
        "sensor_range_m": float(f.sensor_range_m), "middle_push_g": float(f.middle_push_g),
        "climb_band_m": float(f.climb_band_m), "peer_controller": f.peer_controller,
        "vehicle_a": names[0] if names else "", "vehicle_b": names[1] if names else "",
        "collision_distance_m": float(d_col),
        # each UAV plans against the peer airframe its range rule assumes (the class known or not)
        "peer_diameter_a_m": assumed_peer_diameter_m(f.vehicle_range, names[1]) if names else 0.0,
        "peer_diameter_b_m": assumed_peer_diameter_m(f.vehicle_range, names[0]) if names else 0.0,
        "vehicle_range": f.vehicle_range if names and f.detection == "r_req" else "",
        "vehicle_sensor": bool(f.vehicle_sensor),
        "speed_order_ratio": float(f.speed_order_ratio),
        "alert_reports": int(f.alert_reports),
    }


def vehicle_sensor_of(sensor, name: str):
    """``sensor`` (a case's :class:`~drake_ca.core.sensing.SensorDistribution`) with the position
    and velocity noise preset ``name``'s R_req table holds for."""
    own = pair_model(name).table.sensor
    return replace(sensor, position_noise_std_m=own.position_noise_std_m,
                   velocity_noise_std_m_s=own.velocity_noise_std_m_s)


def vehicles_of(factors, child: np.random.SeedSequence) -> tuple:
    """``(preset A, preset B)`` of one encounter (empty without vehicles): a named preset, or for
    ``"mixed"`` one of :data:`~drake_ca.evaluation.mixed_pairs.PAIR_PRESETS` drawn uniformly from
    the seventh child (A's from its first number, B's from its second)."""
    if not factors.vehicles:
        return ()
    u = np.random.default_rng(child).random(2)
    pick = [PAIR_PRESETS[min(int(x * len(PAIR_PRESETS)), len(PAIR_PRESETS) - 1)] for x in u]
    return tuple(p if v == "mixed" else v for v, p in zip((factors.vehicle_a, factors.vehicle_b), pick, strict=True))


def preset_speeds_m_s(name: str) -> tuple[float, float, float]:
    """``(lowest, highest, cruise)`` speed of preset ``name``'s encounters: the speed range its
    model's R_req table holds for, and its cruise speed."""
    m = pair_model(name)
    return m.table.sensor.speed_min_m_s, m.table.sensor.speed_max_m_s, m.speed_m_s


def closing_speed_m_s(angle_deg: float, speed_a_m_s: float, speed_b_m_s: float) -> float:
    """|v_b - v_a| of the sampled geometry (:func:`drake_ca.core.encounter.general_encounter`)."""
    enc = general_encounter(angle_deg, 10.0, speed_a_m_s=speed_a_m_s, speed_b_m_s=speed_b_m_s)
    return float(norm(enc.v_b - enc.v_a))


def r_req_m(table: RequiredRange, spec: dict, latency_s: float | None = None) -> float:
    """R_req of one sampled encounter (module docstring)."""
    closing = closing_speed_m_s(spec["angle_deg"], spec["speed_a_m_s"], spec["speed_b_m_s"])
    return float(table.r_req_m(spec["angle_deg"], closing, latency_s))


class RStar:
    """The model's geometric r*(theta) per sample, in aligned blocks (module docstring)."""

    def __init__(self, policy, config: EncounterConfig, flyability) -> None:
        self._policy, self._config, self._fly = policy, config, flyability
        self._blocks: dict = {}

    def block(self, campaign: CampaignConfig, case: Case, block: int, enc: EncounterConfig) -> np.ndarray:
        key = (case.name, block)
        if key not in self._blocks:
            from threadpoolctl import threadpool_limits

            idx = range(block * R_STAR_BLOCK, (block + 1) * R_STAR_BLOCK)
            angles = np.array([draw_geometry(campaign, case, i, enc)["angle_deg"] for i in idx])
            with threadpool_limits(1):
                res = detection_ranges(self._policy, angles, config=self._config, flyability=self._fly)
            self._blocks[key] = np.asarray(res.r_star_m[0], dtype=float)
        return self._blocks[key]

    def __call__(self, campaign: CampaignConfig, case: Case, index: int, enc: EncounterConfig) -> float:
        return float(self.block(campaign, case, index // R_STAR_BLOCK, enc)[index % R_STAR_BLOCK])


def encounter_spec(campaign: CampaignConfig, case: Case, index: int, enc: EncounterConfig,
                   r_star: RStar | None, offline: dict | None, *, policy: str,
                   required_range: RequiredRange | None = None) -> EncounterSpec:
    """Everything a worker needs to fly sample ``index`` of ``case`` under ``policy``
    (``required_range``: the model file's table, needed by ``detection = "r_req"``)."""
    spec = draw_geometry(campaign, case, index, enc)
    f = case.factors
    rs = r_star(campaign, case, index, enc) if r_star is not None and f.detection != "r_req" else math.nan
    spec["r_star_m"] = rs
    if f.detection == "r_req" and f.vehicles:
        closing = closing_speed_m_s(spec["angle_deg"], spec["speed_a_m_s"], spec["speed_b_m_s"])
        spec["detection_range_m"] = rule_range_at_m(f.vehicle_range, spec["angle_deg"], spec["vehicle_a"],
                                                    spec["vehicle_b"], closing, f.r_req_latency_s)
    elif f.detection == "r_req":
        if required_range is None:
            raise ValueError("detection='r_req' needs the model file's required_range table")
        spec["detection_range_m"] = r_req_m(required_range, spec, f.r_req_latency_s)
    else:
        spec["detection_range_m"] = float(f.range_multiple * rs if f.detection == "multiple" else f.range_m)
    if offline is not None:
        angles = offline["angles_deg"]
        j = int(np.argmin(np.abs(np.asarray(angles) - spec["angle_deg"])))
        spec["offline_angle_deg"] = float(angles[j])
        spec["offline_strategy"] = offline["strategy"][j]
        spec["offline_magnitude"] = float(offline["magnitude"][j])
    return EncounterSpec(**spec, policy=policy)


__all__ = ["R_STAR_BLOCK", "RStar", "case_key", "closing_speed_m_s", "draw_geometry", "encounter_spec",
           "preset_speeds_m_s", "r_req_m", "seed_sequence", "vehicle_sensor_of", "vehicles_of"]
