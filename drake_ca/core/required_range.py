"""R_req: the detection range at which a vertical-family model is safe on an encounter distribution.

r* (:mod:`drake_ca.core.detection`) is the range at which *one* encounter just works: zero miss,
equal speeds, perfect sensing. R_req is the range at which *every* draw of a stated
distribution keeps the true separation at or above d_col + separation_margin_m, when each UAV
decides from its own perturbed view and the separation is measured on the true motion:

* **Draws** (common random numbers: the same draws at every angle and for every policy):
  unmitigated miss distance uniform over [-d_col, d_col] (both sides), each UAV's speed uniform
  over ``speeds_m_s``, and each UAV's view of the peer with Gaussian position and velocity
  errors (``position_noise_std_m``, ``velocity_noise_std_m_s``; what is left after latency
  compensation by the timestamped estimate, :mod:`drake_ca.core.estimation`).
* **Per draw and range r:** both UAVs see each other at separation r; each computes its own
  vertical plan (network inputs, tau, role, magnitude) from its own view
  (:func:`drake_ca.core.vertical.plan.plan_vertical`, UAV a of its view); the two true 3-D
  trajectories (true lines plus each UAV's own altitude offset) are sampled every
  ``sample_dt_s`` (at most; exact after t5, where both fly their lines) and their minimum
  distance is compared with the requirement. The smallest such r is found by bisection
  (to ``tolerance_m``), assuming that a range that works keeps working at larger ranges up to
  ``r_max_m`` (it does in every scanned draw: the bracket's upper end is checked).
* **Time to go:** a draw's required range divided by its closing speed. R_req(theta, v_c) is
  ``v_c (t_req(theta) + latency_s + sensor_period_s)``: the largest time to go over the draws
  plus the time the first in-range report spends in flight and waiting for the next sample.
* **Per draw** (:func:`draw_ranges`, also the robust training objective's,
  :mod:`drake_ca.learning.robust_fitness`): the range found, whether the upper end keeps the
  requirement, whether the roles came out complementary and whether a UAV maneuvers at the
  upper end; with ``max_time_to_go_s`` a draw's upper end is at most that time of its closing.
* **Excluded draws** (counted in ``excluded``, left out of t_req): a draw whose two UAVs take
  the same role at the range found (0.14 % of conflicts at nominal noise,
  :mod:`drake_ca.evaluation.coherence`), which no range saves; a draw whose roles are the same
  just below the range found (the bisection's last failing range) and complementary at it: the
  role rule flips there, so that range is where the noisy views happen to agree, not a time to
  go (one such draw at 85 deg set the Crazyflie's table to 103.5 s, 180 times its neighbours); and a draw that no range up to
  ``r_max_m`` saves. The second happens near parallel (1-10 deg), where the view is taken
  once, at detection: 10 s of velocity noise before the closest approach moves the predicted
  miss by about 1 m, and the view reads no conflict. In Drake a UAV re-reads its sensor every
  period and decides once the prediction says conflict; the campaign measures that
  (docs/safety.md).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

from drake_ca.core.config import EncounterConfig, VehicleConfig, as_vertical_config
from drake_ca.core.encounter import Encounter, general_encounter
from drake_ca.core.errors import check_range
from drake_ca.core.family import family_of
from drake_ca.core.maneuvers import decision_context
from drake_ca.core.sensing import check_setting
from drake_ca.core.vertical.plan import plan_vertical


@dataclass(frozen=True, kw_only=True)
class SensorModel:
    """The distribution R_req holds on (module docstring); units in the names. The sensing
    quantities have the bounds of :data:`drake_ca.core.sensing.BOUNDS`; ``sensor_period_s`` may
    also be 0 (continuous reports: no wait for the next sample)."""

    position_noise_std_m: float = 0.1
    velocity_noise_std_m_s: float = 0.1
    latency_s: float = 0.05
    sensor_period_s: float = 0.01
    speed_min_m_s: float = 10.0
    speed_max_m_s: float = 16.67
    miss_fraction: float = 1.0
    """Misses are uniform over [-miss_fraction d_col, miss_fraction d_col]."""
    draws: int = 200
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("position_noise_std_m", "velocity_noise_std_m_s", "latency_s"):
            check_setting(name, getattr(self, name))
        if self.sensor_period_s != 0.0:  # 0: continuous reports, which only this closed form can take
            check_setting("sensor_period_s", self.sensor_period_s)
        check_range("speed_min_m_s", self.speed_min_m_s, 0.0, 100.0, low_open=True)
        check_range("speed_max_m_s", self.speed_max_m_s, self.speed_min_m_s, 100.0)
        check_range("miss_fraction", self.miss_fraction, 0.0, 1.0)
        check_range("draws", self.draws, 1, 100_000)
        check_range("seed", self.seed, 0, 2**63 - 1)


def vehicle_sensor(sensor: SensorModel, config: EncounterConfig) -> SensorModel:
    """``sensor`` with its speed range fitted to the vehicle ``config`` flies.

    The default range, 10 ... 16.67 m/s, is the paper's: its cruise speed and 0.6 of it. For
    another vehicle (``config.vehicle`` is not ``VehicleConfig()``) a sensor model with that
    default range gets the same range scaled to the vehicle's cruise speed, ``[0.6 V, V]``; a
    range set to anything else, and the paper's vehicle, are left as they are. The scaling
    matters for a slow vehicle: the pair is within d_req horizontally for d_req / v_c before the
    closest approach, so the vertical split must be reached earlier at a low closing speed, and
    a time to go found at the paper's speeds (a Crazyflie's d_req / v_c is 10 ms there, 0.26 s
    at its own 0.5 m/s) is too short for the vehicle's own encounter.

    Args:
        sensor: the distribution R_req holds on.
        config: the encounter (its ``vehicle`` and cruise ``speed_m_s``).

    Returns:
        The sensor model R_req of that vehicle holds on.
    """
    default = SensorModel()
    paper_range = (default.speed_min_m_s, default.speed_max_m_s)
    if config.vehicle == VehicleConfig() or (sensor.speed_min_m_s, sensor.speed_max_m_s) != paper_range:
        return sensor
    scale = config.speed_m_s / default.speed_max_m_s
    return replace(sensor, speed_min_m_s=default.speed_min_m_s * scale, speed_max_m_s=config.speed_m_s)


@dataclass(frozen=True)
class RequiredRange:
    """R_req of one policy: per angle the time to go and the range at nominal speeds."""

    angles_deg: np.ndarray
    time_to_go_s: np.ndarray
    """t_req(theta) + latency_s + sensor_period_s: R_req = closing speed x this."""
    r_req_nominal_m: np.ndarray
    """R_req at both UAVs' nominal cruise speed."""
    excluded: np.ndarray
    """Draws per angle left out: roles not complementary at the range found, or no range up to
    ``r_max_m`` works (the one-shot noisy view misses the conflict, module docstring)."""
    sensor: SensorModel
    floor_m: float = 1.62
    """R_req is never below this: d_col + twice the separation margin. Near parallel the closing
    speed, and with it time to go x closing speed, goes to 0 (below the table's first angle
    the product would detect inside d_col); a UAV at this range still has its reaction and
    push before the horizontal gap closes to the miss."""

    def r_req_m(self, angle_deg, closing_speed_m_s, latency_s=None) -> np.ndarray:
        """R_req at an angle (time to go interpolated in the table, the end values beyond it)
        and a closing speed, at least :attr:`floor_m`; ``latency_s`` replaces the table's
        latency (R_req for another sensor latency)."""
        t_go = np.interp(angle_deg, self.angles_deg, self.time_to_go_s)
        if latency_s is not None:
            t_go = t_go - self.sensor.latency_s + float(latency_s)
        return np.maximum(t_go * np.asarray(closing_speed_m_s, dtype=float), self.floor_m)

    def as_dict(self) -> dict:
        """JSON form (what a network file records under ``required_range``): the times to go
        rounded to 1e-6 s and the nominal ranges to 0.1 mm, so that it has the same bits on every
        machine but at a rounding tie (the bisection's tolerance is 10 mm)."""
        return {"angles_deg": self.angles_deg.tolist(), "time_to_go_s": np.round(self.time_to_go_s, 6).tolist(),
                "r_req_nominal_m": np.round(self.r_req_nominal_m, 4).tolist(),
                "excluded": [int(x) for x in self.excluded], "sensor": asdict(self.sensor),
                "floor_m": float(self.floor_m)}

    @classmethod
    def from_dict(cls, data) -> RequiredRange:
        """The inverse of :meth:`as_dict`; ValueError names a malformed field."""
        if not isinstance(data, dict):
            raise ValueError("required_range must be a JSON object (RequiredRange.as_dict)")
        missing = [k for k in ("angles_deg", "time_to_go_s", "r_req_nominal_m", "excluded", "sensor") if k not in data]
        if missing:
            raise ValueError(f"required_range.{missing[0]} is missing")
        arrays = {}
        for key in ("angles_deg", "time_to_go_s", "r_req_nominal_m", "excluded"):
            try:
                arrays[key] = np.asarray(data[key], dtype=float)
            except (TypeError, ValueError):
                raise ValueError(f"required_range.{key} must be a list of numbers") from None
            if arrays[key].ndim != 1 or arrays[key].size != np.size(data["angles_deg"]) or arrays[key].size == 0:
                raise ValueError(f"required_range.{key} must be a list as long as angles_deg")
        check_range("required_range.angles_deg", arrays["angles_deg"], 0.0, 180.0, low_open=True)
        if np.any(np.diff(arrays["angles_deg"]) <= 0):
            raise ValueError("required_range.angles_deg must increase")
        check_range("required_range.time_to_go_s", arrays["time_to_go_s"], 0.0, 1e3, low_open=True)
        if not isinstance(data["sensor"], dict):
            raise ValueError("required_range.sensor must be a JSON object (SensorModel fields)")
        try:
            sensor = SensorModel(**data["sensor"])
        except TypeError as exc:
            raise ValueError(f"required_range.sensor: {exc}") from None
        floor = data.get("floor_m", 1.62)
        if isinstance(floor, bool) or not isinstance(floor, (int, float)):
            raise ValueError("required_range.floor_m must be a number")
        check_range("required_range.floor_m", floor, 0.0, 100.0)
        return cls(arrays["angles_deg"], arrays["time_to_go_s"], arrays["r_req_nominal_m"],
                   arrays["excluded"].astype(int), sensor, float(floor))


def _draws(sensor: SensorModel, d_col: float):
    rng = np.random.default_rng(sensor.seed)
    n = sensor.draws
    miss = sensor.miss_fraction * rng.uniform(-d_col, d_col, n)
    speeds = rng.uniform(sensor.speed_min_m_s, sensor.speed_max_m_s, (n, 2))
    noise = rng.standard_normal((n, 8))
    heading = rng.uniform(0.0, 2.0 * np.pi, n)
    return miss, speeds, noise, heading


def _views(enc: Encounter, noise: np.ndarray, sensor: SensorModel):
    sp, sv = sensor.position_noise_std_m, sensor.velocity_noise_std_m_s
    view_a = Encounter(enc.p_a, enc.v_a, enc.p_b + sp * noise[:, 0:2], enc.v_b + sv * noise[:, 2:4])
    view_b = Encounter(enc.p_b, enc.v_b, enc.p_a + sp * noise[:, 4:6], enc.v_a + sv * noise[:, 6:8])
    return view_a, view_b


def _own_altitude(view: Encounter, policy, config, t: np.ndarray):
    """(z (N, T), role (N,), active (N,)) of UAV a of each view, at times t (N, T)."""
    sep = np.linalg.norm(view.p_b - view.p_a, axis=-1)
    ctx = decision_context(view, detection_range_m=sep * (1.0 + 1e-12), config=config)
    outputs = np.asarray(policy(ctx.inputs[None]), dtype=float)[0]
    _, magnitude = family_of(config).decode(outputs, config)
    plan = plan_vertical(ctx, magnitude, config=config)
    b = plan.context.breaks_s  # (N, S + 1)
    seg = np.clip((t[:, :, None] >= b[:, None, 1:-1]).sum(axis=-1), 0, b.shape[-1] - 2)
    lo = np.take_along_axis(b[:, :-1], seg, axis=1)
    h = np.take_along_axis(np.diff(b, axis=-1), seg, axis=1)
    s = np.clip((t - lo) / h, 0.0, 1.0)
    coef = np.take_along_axis(plan.bump, seg[..., None], axis=1)  # (N, T, 8)
    val = np.zeros_like(s)
    for k in range(coef.shape[-1] - 1, -1, -1):
        val = val * s + coef[..., k]
    inside = (t >= b[:, :1]) & (t <= b[:, -1:])
    z = np.where(inside & plan.context.active[:, None], plan.offset_a[:, 2:3] * val, 0.0)
    return z, plan.role_a, plan.context.active, b[:, -1]


def true_min_separation(enc: Encounter, noise: np.ndarray, policy, config: EncounterConfig,
                        sensor: SensorModel, *, samples: int = 4000):
    """(d_min (N,), coherent (N,), active (N,)): both UAVs plan from their views; measured on the
    truth; ``active``: at least one of them maneuvers."""
    view_a, view_b = _views(enc, noise, sensor)
    c, w = enc.p_b - enc.p_a, enc.v_b - enc.v_a
    ww = np.einsum("...i,...i", w, w)
    t_cpa = np.maximum(-np.einsum("...i,...i", c, w) / ww, 0.0)
    # Sample from 0 to 3x the closest approach (at least 2 s): the separation grows after.
    t_end = np.maximum(3.0 * t_cpa, 2.0)
    t = np.linspace(0.0, 1.0, samples)[None, :] * t_end[:, None]
    z_a, role_a, act_a, t5a = _own_altitude(view_a, policy, config, t)
    z_b, role_b, act_b, t5b = _own_altitude(view_b, policy, config, t)
    rel = c[:, None, :] + w[:, None, :] * t[..., None]
    d2 = np.einsum("ntk,ntk->nt", rel, rel) + (z_b - z_a) ** 2
    d_min = np.sqrt(d2.min(axis=-1))
    # After both plans end (t5) and beyond the sampled window: straight lines, exact.
    t_after = np.maximum(np.maximum(t5a, t5b), t_end)
    t_star = np.maximum(t_cpa, t_after)
    tail = c + w * t_star[:, None]
    d_min = np.minimum(d_min, np.sqrt(np.einsum("...i,...i", tail, tail)))
    coherent = ~(act_a & act_b) | (role_a != role_b)
    return d_min, coherent, act_a | act_b


@dataclass(frozen=True)
class DrawRanges:
    """Per draw and angle (arrays of shape (angles, draws)): the smallest range found and what it
    means (:func:`draw_ranges`)."""

    range_m: np.ndarray
    """Where the bisection ends: the smallest range (to the tolerance) that keeps the requirement."""
    saved: np.ndarray
    """The bisection's upper end (``r_max_m``, or less with ``max_time_to_go_s``) keeps the
    requirement (else ``range_m`` means nothing)."""
    coherent: np.ndarray
    """At ``range_m`` the two UAVs' roles are complementary (or at most one maneuvers)."""
    active_at_max: np.ndarray
    """At the upper end at least one UAV's view reads a conflict and maneuvers (a draw not saved
    there without it is the one-shot view's miss, not the maneuver's)."""
    closing_m_s: np.ndarray
    """The draw's closing speed."""
    upper_m: np.ndarray
    """The bisection's upper end."""
    coherent_below: np.ndarray | None = None
    """Just below ``range_m`` (the bisection's last failing range) the roles are complementary too
    (None: not asked). A draw incoherent there and coherent at ``range_m`` is held by a flip of
    its roles, not by its time to go (module docstring, "Excluded draws")."""

    @property
    def time_to_go_s(self) -> np.ndarray:
        """range / closing speed."""
        return self.range_m / self.closing_m_s


def draw_ranges(policy, angles_deg, *, config: EncounterConfig, sensor: SensorModel, tolerance_m: float = 0.01,
                r_max_m: float = 60.0, samples: int = 4000, max_time_to_go_s: float | None = None) -> DrawRanges:
    """The smallest range of every draw of ``sensor`` at every angle (module docstring), by
    bisection to ``tolerance_m`` between d_col and ``r_max_m``; ``samples`` time samples per
    separation (the closest approach's window, module docstring). With ``max_time_to_go_s`` a
    draw's upper end is also at most that time to go times its closing speed (near parallel a
    range of tens of metres is minutes of one-shot prediction)."""
    cfg = as_vertical_config(config)
    if not family_of(config).has_required_range:
        raise ValueError(f"maneuver_family: R_req is defined for the vertical family (vc) only; "
                         f"this one is {config.maneuver_family!r}")
    check_range("tolerance_m", tolerance_m, 1e-4, 1.0)
    check_range("samples", samples, 100, 100_000)
    angles = np.atleast_1d(np.asarray(angles_deg, dtype=float))
    d_col = cfg.collision_distance_m
    d_req = cfg.required_separation_m
    miss, speeds, noise, heading = _draws(sensor, d_col)
    n = sensor.draws
    theta = np.repeat(angles, n)
    m, sp, nz = np.tile(miss, angles.size), np.tile(speeds, (angles.size, 1)), np.tile(noise, (angles.size, 1))
    psi = np.tile(heading, angles.size)

    def ok(r):
        e = general_encounter(theta, r, speed_a_m_s=sp[:, 0], speed_b_m_s=sp[:, 1],
                              miss_distance_m=np.abs(m), miss_side=np.where(m < 0, -1.0, 1.0))
        # Turned by a uniform world heading: a world-anchored role rule is tested all around.
        enc = e.turned(psi)
        d, coherent, active = true_min_separation(enc, nz, policy, cfg, sensor, samples=samples)
        return d >= d_req, coherent, active

    # the velocities, and so the closing speed, do not depend on the range or the miss
    e = general_encounter(theta, r_max_m, speed_a_m_s=sp[:, 0], speed_b_m_s=sp[:, 1])
    closing = np.linalg.norm(e.v_b - e.v_a, axis=-1)
    lo = np.full(theta.shape, d_col)
    hi = np.full(theta.shape, r_max_m)
    if max_time_to_go_s is not None:
        check_range("max_time_to_go_s", max_time_to_go_s, 0.1, 1000.0)
        hi = np.clip(max_time_to_go_s * closing, d_col + 2.0 * tolerance_m, r_max_m)
    upper = hi.copy()
    top, _, active_top = ok(hi)
    while np.any(hi - lo > tolerance_m):
        mid = 0.5 * (lo + hi)
        good, _, _ = ok(mid)
        lo, hi = np.where(good, lo, mid), np.where(good, mid, hi)
    _, coherent, _ = ok(hi)  # at the range found: the reference rule's noise grows with range
    _, coherent_below, _ = ok(lo)  # and just below it: a role flip there is not a time to go
    shape = (angles.size, n)
    return DrawRanges(hi.reshape(shape), top.reshape(shape), coherent.reshape(shape), active_top.reshape(shape),
                      closing.reshape(shape), upper.reshape(shape), coherent_below.reshape(shape))


def nominal_closing_speed_m_s(angles_deg, config: EncounterConfig) -> np.ndarray:
    """The closing speed at ``angles_deg`` when both UAVs fly the cruise speed."""
    e = general_encounter(np.asarray(angles_deg, dtype=float), 10.0, speed_a_m_s=config.speed_m_s,
                          speed_b_m_s=config.speed_m_s)
    return np.linalg.norm(e.v_b - e.v_a, axis=-1)


def undefined_angles_check(angles_deg, time_to_go_s, sensor: SensorModel, r_max_m: float = 60.0) -> None:
    """ValueError naming every angle whose time to go is not finite (every draw excluded there)."""
    bad = ~np.isfinite(np.asarray(time_to_go_s, dtype=float))
    if np.any(bad):
        listed = ", ".join(f"{a:g}" for a in np.asarray(angles_deg, dtype=float)[bad])
        raise ValueError(f"R_req is undefined at {listed} deg for this sensor model: every one of the {sensor.draws} "
                         f"draws is excluded there (roles not complementary or no range up to {r_max_m:g} m saves "
                         f"it); a sensor with less noise for this vehicle's size and speed is needed")


def required_ranges(policy, angles_deg, *, config: EncounterConfig, sensor: SensorModel | None = None,
                    tolerance_m: float = 0.01, r_max_m: float = 60.0, strict: bool = True) -> RequiredRange:
    """R_req of ``policy`` (a vertical-family batch of one) at ``angles_deg`` (module docstring);
    with ``strict`` (the default) an angle where every draw is excluded is a ValueError
    (:func:`undefined_angles_check`), else its time to go is -inf."""
    cfg = as_vertical_config(config)
    sensor = SensorModel() if sensor is None else sensor
    angles = np.atleast_1d(np.asarray(angles_deg, dtype=float))
    draws = draw_ranges(policy, angles, config=config, sensor=sensor, tolerance_m=tolerance_m, r_max_m=r_max_m)
    valid = draws.coherent & draws.coherent_below & draws.saved
    t_go = np.where(valid, draws.time_to_go_s, -np.inf).max(axis=-1)
    if strict:
        undefined_angles_check(angles, t_go, sensor, r_max_m)
    t_go = t_go + sensor.latency_s + sensor.sensor_period_s
    floor = cfg.required_separation_m + cfg.separation_margin_m
    return RequiredRange(angles, t_go, np.maximum(t_go * nominal_closing_speed_m_s(angles, cfg), floor),
                         (~valid).sum(axis=-1), sensor, floor)


RESOLUTION_S = 1e-6
"""Time to go is recorded to a microsecond."""
RESOLUTION_M = 1e-4
"""R_req at nominal speed is recorded to 0.1 mm."""
DEFAULT_ANGLES_DEG = np.concatenate([[1.0, 2.0, 3.0], np.arange(5.0, 180.0 + 1e-9, 5.0)])
"""The angles a model file's R_req table has (1, 2, 3, then every 5 deg)."""

__all__ = ["DEFAULT_ANGLES_DEG", "RESOLUTION_M", "RESOLUTION_S", "DrawRanges", "RequiredRange", "SensorModel", "draw_ranges",
           "nominal_closing_speed_m_s", "required_ranges", "true_min_separation", "undefined_angles_check",
           "vehicle_sensor"]
