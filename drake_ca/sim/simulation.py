"""Run one two-UAV encounter in Drake and summarise it (:func:`simulate`).

Measurements (docs/simulation.md):

* ``min_separation_m`` / ``t_closest_s``: the state loggers sample both UAVs (see
  "Sampling"); between two samples the relative position is the cubic Hermite
  interpolant of the logged relative positions and velocities, and its minimum distance is
  found exactly (real roots of the derivative of the squared distance, a quintic) on every
  interval whose sampled distance is near the smallest. The Hermite error is
  O(jerk h^3): ~1e-4 m at 20 Hz during maneuvers, far less at the step-end samples.
* ``max_tracking_error_m``: max of |p - p_ref| (3-D) per UAV over the samples, i.e. after
  every integrator step (as :mod:`drake_ca.sim.tracking` samples it).
* ``collided``: ``min_separation_m < d_col``.

Sampling: per-step loggers (:func:`MakeEncounterDiagram` with ``log_trigger="per_step"``)
record each UAV's state and reference after every integrator step, and the step is capped at
``log_period_s``, so samples are at most ``log_period_s`` apart (~5-15 ms apart during
maneuvers). This costs no Python call per step (the former monitor did, and 20 Hz periodic
loggers forced a step boundary at every sample); the error values are exactly what a
monitor reading the reference port after each step computes (tested).

Accuracy: ``accuracy`` is the integrator's (error-controlled RK3) target accuracy; the
witness isolation of the decision uses the context accuracy ``min(accuracy,
WITNESS_ACCURACY)``, so the decision instant does not depend on the integrator setting.
"""

from __future__ import annotations

import csv
import io
import math
import os
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator

from drake_ca.core.atomic import write_text_atomic
from drake_ca.core.config import EncounterConfig, VehicleConfig
from drake_ca.core.encounter import check_angle, predict_collision, standard_encounter
from drake_ca.core.errors import check_range
from drake_ca.core.maneuvers import decision_context
from drake_ca.core.network import NetworkBatch, load_network
from drake_ca.sim.replay import finish_replay, replay_meshcat
from drake_ca.systems.controller import ControllerGains
from drake_ca.systems.decision import ObservationModel
from drake_ca.systems.encounter_diagram import (
    DEFAULT_LEAD_TIME_S,
    DEFAULT_LOG_PERIOD_S,
    MakeEncounterDiagram,
    logged_states,
)
from drake_ca.systems.uav import DEFAULT_CONTROLLER

SETTLE_S = 3.0
"""Default simulated time past t5 (or past the crossing when nobody maneuvers)."""
DEFAULT_ACCURACY = 1e-2
"""Default integrator target accuracy (see docs/simulation.md, "Speed")."""
WITNESS_ACCURACY = 1e-3
"""Loosest context accuracy used for the witness isolation (t1 to ~1e-5 s)."""


@dataclass(frozen=True)
class EncounterResult:
    """Outcome of one encounter (see the module docstring for the definitions)."""

    min_separation_m: float
    t_closest_s: float
    collided: bool
    max_tracking_error_m: dict
    decisions: dict
    sim_time_s: float
    wall_time_s: float
    angle_deg: float
    detection_range_m: float
    collision_distance_m: float
    controller: str
    times_s: np.ndarray = field(repr=False)
    states: dict = field(repr=False)
    """Logged plant states per UAV, ``(N, 12)`` at ``times_s``."""
    plans: dict = field(repr=False)
    """Final plan (PiecewisePolynomial) per UAV."""

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else math.inf

    def summary(self) -> dict:
        """The JSON-ready summary printed by ``drake-ca simulate --json``."""
        return {
            "angle_deg": self.angle_deg,
            "detection_range_m": self.detection_range_m,
            "min_separation_m": self.min_separation_m,
            "collided": self.collided,
            "t_closest_s": self.t_closest_s,
            "max_tracking_error_m": dict(self.max_tracking_error_m),
            "decisions": self.decisions,
            "sim_time_s": self.sim_time_s,
            "wall_time_s": self.wall_time_s,
            "controller": self.controller,
        }


def resolve_policy(policy, config: EncounterConfig):
    """``(policy callable, config)``: a callable as is, or a network JSON file (path).

    A network file's input scaling replaces the config's bounds.

    Raises:
        ValueError: missing or malformed file, or a non-callable policy.
    """
    if isinstance(policy, (str, os.PathLike)):

        path = Path(policy)
        if not path.is_file():
            raise ValueError(f"policy file {str(path)!r} does not exist")
        try:
            genome, doc = load_network(path)
        except (OSError, UnicodeDecodeError) as exc:
            raise ValueError(f"policy file {str(path)!r} cannot be read: {exc}") from exc
        scaling = doc["input_scaling"]
        config = replace(config, position_bound_m=float(scaling["position_bound_m"]),
                         velocity_bound_m_s=float(scaling["velocity_bound_m_s"]))
        return NetworkBatch([genome]), config
    if policy is None or not callable(policy):
        raise ValueError(f"policy={policy!r} is neither a callable nor a network file path")
    return policy, config


def default_end_time(angle_deg, range_m, config: EncounterConfig, lead_time_s: float) -> float:
    """Geometric t5 (or the crossing when tau <= 0) + :data:`SETTLE_S`, in simulation time."""
    enc = standard_encounter(angle_deg, range_m, speed_m_s=config.speed_m_s)
    ctx = decision_context(enc, detection_range_m=range_m, config=config)
    if bool(ctx.active):
        return lead_time_s + float(ctx.breaks_s[4]) + SETTLE_S
    pred = predict_collision(enc, horizon_s=np.inf, collision_distance_m=config.collision_distance_m)
    return lead_time_s + float(pred.t_min_s) + SETTLE_S


def _hermite_min_separation(t: np.ndarray, pa, va, pb, vb) -> tuple[float, float]:
    """Minimum of |p_b - p_a| over the logged span (cubic Hermite between samples)."""
    d, w = pb - pa, vb - va
    dist = np.linalg.norm(d, axis=1)
    best_i = int(np.argmin(dist))
    best = (float(dist[best_i]), float(t[best_i]))
    if len(t) < 2:
        return best
    h = np.diff(t)
    d0, d1, w0, w1 = d[:-1], d[1:], w[:-1] * h[:, None], w[1:] * h[:, None]
    # p(s) = c0 + c1 s + c2 s^2 + c3 s^3 on s in [0, 1] (standard Hermite basis)
    c = np.stack([d0, w0, -3 * d0 - 2 * w0 + 3 * d1 - w1, 2 * d0 + w0 - 2 * d1 + w1], axis=1)
    s = np.linspace(0.0, 1.0, 11)
    powers = s[None, :] ** np.arange(4)[:, None]  # (4, S)
    sampled = np.linalg.norm(np.einsum("kS,nkd->nSd", powers, c), axis=2).min(axis=1)
    for i in np.flatnonzero(sampled <= sampled.min() + 0.5):
        sq = np.zeros(7)  # |p(s)|^2, ascending powers
        for ax in range(c.shape[2]):
            sq += np.convolve(c[i, :, ax], c[i, :, ax])
        roots = np.roots((np.arange(1, 7) * sq[1:])[::-1])
        cand = [0.0, 1.0] + [r.real for r in roots if abs(r.imag) < 1e-9 and 0.0 < r.real < 1.0]
        for si in cand:
            val = math.sqrt(max(float(np.polyval(sq[::-1], si)), 0.0))
            if val < best[0]:
                best = (val, float(t[i] + si * h[i]))
    return best


def max_tracking_errors(handles, context) -> dict:
    """Max |p - p_ref| (3-D) per UAV over the per-step state and reference logs.

    Same arithmetic as a monitor's ``sqrt(dx**2 + dy**2 + dz**2)`` on the same samples.
    """
    out = {}
    for key in ("a", "b"):
        _, x = logged_states(handles.logger[key], context)
        _, ref = logged_states(handles.reference_logger[key], context)
        d = x[:, 0:3] - ref[:, 0:3]
        e = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2 + d[:, 2] ** 2)
        out[key] = float(np.max(e)) if len(e) else 0.0
    return out


def _record_dict(record) -> dict | None:
    if record is None:
        return None
    out = asdict(record)
    out["inputs"], out["breaks_s"] = list(record.inputs), list(record.breaks_s)
    return out


def write_log_csv(path, times: np.ndarray, states: dict) -> Path:
    """Write ``t, x y z vx vy vz`` of A then B per logged sample (temp file, then rename)."""
    path = Path(path)
    cols = ["t"] + [f"{k}_{q}" for k in ("a", "b") for q in ("x", "y", "z", "vx", "vy", "vz")]
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(cols)
    for i, t in enumerate(times):
        row = [repr(float(t))]
        for k in ("a", "b"):
            x = states[k][i]
            row += [repr(float(v)) for v in (*x[0:3], *x[6:9])]
        writer.writerow(row)
    return write_text_atomic(path, buf.getvalue())


def simulate(
    *, angle_deg: float, range_m: float, policy,
    vehicle: VehicleConfig = VehicleConfig(),  # noqa: B008 (frozen)
    encounter_config: EncounterConfig | None = None,
    gains: ControllerGains = ControllerGains(),  # noqa: B008 (frozen)
    observation: ObservationModel | None = None,
    detection_range_m: float | None = None,
    t_end_s: float | None = None,
    lead_time_s: float = DEFAULT_LEAD_TIME_S,
    log_period_s: float = DEFAULT_LOG_PERIOD_S,
    accuracy: float = DEFAULT_ACCURACY,
    swap: bool = False,
    html: str | os.PathLike | None = None,
    log_csv: str | os.PathLike | None = None,
    controller: str = DEFAULT_CONTROLLER,
) -> EncounterResult:
    """Simulate one encounter (:func:`MakeEncounterDiagram`) and measure it.

    Args:
        angle_deg: Approach angle in (0, 180].
        range_m: Detection range r (the UAVs reach separation r ``lead_time_s`` after start).
        policy: Batch or single policy callable, or the path of a network JSON file.
        t_end_s: End time; default geometric t5 + 3 s (:func:`default_end_time`).
        html: Write a self-contained meshcat replay here (:mod:`drake_ca.sim.replay`).
        log_csv: Write the logged states here (:func:`write_log_csv`).
        controller: ``"pd"`` or ``"flatness"``: the tracking controller of both UAVs.

    Raises:
        ValueError: Non-finite or out-of-range angle or range, bad policy or policy file.
    """
    angle_deg = float(check_angle(angle_deg))
    check_range("range_m", range_m, 0.0, math.inf, low_open=True)
    check_range("accuracy", accuracy, 0.0, 1.0, low_open=True, high_open=True)
    config = encounter_config or EncounterConfig(vehicle=vehicle)
    policy, config = resolve_policy(policy, config)
    r_det = float(range_m if detection_range_m is None else detection_range_m)
    if t_end_s is None:
        t_end_s = default_end_time(angle_deg, range_m, config, lead_time_s)
    check_range("t_end_s", t_end_s, 0.0, math.inf, low_open=True)
    kwargs = dict(angle_deg=angle_deg, range_m=range_m, policy=policy, vehicle=vehicle,
                  encounter_config=config, gains=gains, log_period_s=log_period_s,
                  detection_range_m=r_det, observation=observation, lead_time_s=lead_time_s, swap=swap,
                  controller=controller)
    result, _ = _run_encounter(kwargs, t_end_s=t_end_s, accuracy=accuracy, meshcat=None)
    if log_csv is not None:
        write_log_csv(log_csv, result.times_s, result.states)
    if html is not None:
        # The replay is recorded in a second run: a visualizer's publish events change the
        # integrator's steps, and the reported numbers must not depend on recording.
        with replay_meshcat() as meshcat:
            _, h = _run_encounter(kwargs, t_end_s=t_end_s, accuracy=accuracy, meshcat=meshcat)
            finish_replay(meshcat, h, result, html)
            del h
    return result


def _run_encounter(kwargs: dict, *, t_end_s: float, accuracy: float, meshcat):
    """Build, run and measure one encounter; returns ``(EncounterResult, handles)``."""
    config = kwargs["encounter_config"]
    diagram, h = MakeEncounterDiagram(**kwargs, meshcat=meshcat, log_trigger="per_step")
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    h.SetInitialState(context)
    integrator = simulator.get_mutable_integrator()
    integrator.set_target_accuracy(accuracy)
    integrator.set_maximum_step_size(min(integrator.get_maximum_step_size(), kwargs["log_period_s"]))
    context.SetAccuracy(min(accuracy, WITNESS_ACCURACY))  # witness isolation needs it
    if h.visualizer is not None:
        h.visualizer.StartRecording(set_transforms_while_recording=False)
    start = time.perf_counter()
    simulator.AdvanceTo(t_end_s)
    wall = time.perf_counter() - start
    if h.visualizer is not None:
        h.visualizer.StopRecording()
    times, states = None, {}
    for key in ("a", "b"):
        t, x = logged_states(h.logger[key], context)
        final = h.uav[key].plant.GetMyContextFromRoot(context).get_continuous_state_vector()
        if t[-1] < context.get_time():
            t = np.append(t, context.get_time())
            x = np.vstack([x, final.CopyToVector()])
        times, states[key] = t, x
    d_min, t_closest = _hermite_min_separation(
        times, states["a"][:, 0:3], states["a"][:, 6:9], states["b"][:, 0:3], states["b"][:, 6:9])
    decisions, plans = {}, {}
    for key in ("a", "b"):
        dec_ctx = h.decision[key].GetMyContextFromRoot(context)
        decisions[key] = _record_dict(h.decision[key].get_record(dec_ctx))
        src_ctx = h.uav[key].source.GetMyContextFromRoot(context)
        plans[key] = h.uav[key].source.get_plan(src_ctx).trajectory
    result = EncounterResult(
        min_separation_m=d_min, t_closest_s=t_closest,
        collided=bool(d_min < config.collision_distance_m),
        max_tracking_error_m=max_tracking_errors(h, context), decisions=decisions,
        sim_time_s=context.get_time(), wall_time_s=wall, angle_deg=kwargs["angle_deg"],
        detection_range_m=kwargs["detection_range_m"], collision_distance_m=config.collision_distance_m,
        controller=kwargs["controller"],
        times_s=times, states=states, plans=plans)
    return result, h
