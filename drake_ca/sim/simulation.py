"""Run one two-UAV encounter in Drake and summarise it (:func:`simulate`).

The encounter is the standard one (:func:`drake_ca.core.encounter.standard_encounter` at the
detection range, moved back along the lines by ``lead_time_s``, so both first fly their nominal
lines), both UAVs driven by their own decision system, in the world frame with the noses along
the headings. It is built by :func:`drake_ca.systems.world.MakeEncounterDiagram`
and flown and measured by :func:`drake_ca.sim.flight.fly` (the definitions of the measurements
are there and in docs/simulation.md); ``collided`` is ``diverged or min_separation_m < d_col``.

Decisions: with perfect observation and no monitor a witness function isolates the trigger
instant (both UAVs compute it with the same formula from swapped states, so they decide in the
same step); with noise, latency or a monitor (``ObservationModel.monitor``, which keeps taking
reports after the decision and may replace the plan by escapes) a periodic 100 Hz check (a
sampled sensor).

Accuracy: ``accuracy`` is the integrator's (error-controlled RK3) target accuracy; the
witness isolation of the decision uses the context accuracy ``min(accuracy,
WITNESS_ACCURACY)``, so the decision instant does not depend on the integrator setting.
"""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import fields, replace
from pathlib import Path

import numpy as np

from drake_ca.core.atomic import write_text_atomic
from drake_ca.core.config import EncounterConfig, VehicleConfig, VerticalEncounterConfig
from drake_ca.core.encounter import check_angle, predict_collision, standard_encounter
from drake_ca.core.errors import check_range
from drake_ca.core.family import family_of
from drake_ca.core.maneuvers import decision_context
from drake_ca.core.network import NetworkBatch, load_network
from drake_ca.core.network_io import encounter_config_from_document
from drake_ca.core.policy import as_batch_policy
from drake_ca.core.sensing import ObservationModel
from drake_ca.sim.flight import DEFAULT_ACCURACY, WITNESS_ACCURACY, Flight, build_and_fly
from drake_ca.sim.replay import finish_replay, replay_meshcat
from drake_ca.systems.controller import ControllerGains
from drake_ca.systems.uav import DEFAULT_CONTROLLER
from drake_ca.systems.world import (
    DEFAULT_LEAD_TIME_S,
    DEFAULT_LOG_PERIOD_S,
)

SETTLE_S = 3.0
"""Default simulated time past t5 (or past the crossing when nobody maneuvers)."""


EncounterResult = Flight
"""What :func:`simulate` returns: a :class:`drake_ca.sim.flight.Flight` (the one result type of
a flight) with its ``angle_deg`` and ``detection_range_m`` set; the name stays for the public API."""


def resolve_policy(policy, config: EncounterConfig, *, adopt_maneuver: bool = False):
    """``(policy callable, config)``: a callable as is, or a network JSON file (path).

    A network file's input scaling replaces the config's bounds; its maneuver family is
    checked or adopted (:func:`load_policy_file`).

    Raises:
        ValueError: missing or malformed file, a family mismatch, or a non-callable policy.
    """
    if isinstance(policy, (str, os.PathLike)):
        return load_policy_file(policy, config, adopt_maneuver=adopt_maneuver)
    if policy is None or not callable(policy):
        raise ValueError(f"policy={policy!r} is neither a callable nor a network file path")
    return policy, config


def _with_maneuver(config: EncounterConfig, model: EncounterConfig) -> EncounterConfig:
    """``config`` with the maneuver family (and the ``vc`` settings) of ``model``."""
    base = {f.name: getattr(config, f.name) for f in fields(EncounterConfig)}
    base["maneuver_family"] = model.maneuver_family
    if isinstance(model, VerticalEncounterConfig):
        extra = {f.name: getattr(model, f.name) for f in fields(VerticalEncounterConfig) if f.name not in base}
        return VerticalEncounterConfig(**base, **extra)
    return EncounterConfig(**base)


def load_policy_file(path, config: EncounterConfig, *, adopt_maneuver: bool = False):
    """``(NetworkBatch, config with the file's input scaling)`` of a network JSON file.

    A file records the maneuver family it was trained for (``maneuver``; absent: ``sc/dc``,
    :func:`drake_ca.core.network_io.encounter_config_from_document`). With ``adopt_maneuver``
    the config takes the file's family and ``vc`` settings; without, a family other than the
    config's is an error (a network's outputs mean different things in each family).

    Raises:
        ValueError: a missing, unreadable or malformed file, or a family mismatch.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"policy file {str(path)!r} does not exist")
    try:
        genome, doc = load_network(path)
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"policy file {str(path)!r} cannot be read: {exc}") from exc
    model = encounter_config_from_document(doc)
    # a family with settings of its own (the vertical one) takes the file's settings too
    has_settings = family_of(model).config_class is not EncounterConfig
    if adopt_maneuver and (model.maneuver_family != config.maneuver_family or has_settings):
        config = _with_maneuver(config, model)
    elif model.maneuver_family != config.maneuver_family:
        raise ValueError(f"policy file {str(path)!r} is a maneuver_family={model.maneuver_family!r} model; "
                         f"the encounter's maneuver_family is {config.maneuver_family!r}")
    scaling = doc["input_scaling"]
    config = replace(config, position_bound_m=float(scaling["position_bound_m"]),
                     velocity_bound_m_s=float(scaling["velocity_bound_m_s"]))
    return NetworkBatch([genome]), config


def default_end_time(angle_deg, range_m, config: EncounterConfig, lead_time_s: float, policy=None) -> float:
    """Geometric t5 (or the crossing when tau <= 0) + :data:`SETTLE_S`, in simulation time.

    For the ``vc`` family t5 is the vertical timing's. A ``step`` plan's t5 depends on the
    magnitude: ``policy``'s at the geometric decision when given, else magnitude 0 (its
    longest plan: the push fraction is then 1).
    """
    enc = standard_encounter(angle_deg, range_m, speed_m_s=config.speed_m_s)
    return encounter_end_time(enc, range_m, config, lead_time_s, policy=policy)


def encounter_end_time(enc, range_m, config: EncounterConfig, lead_time_s: float, policy=None) -> float:
    """:func:`default_end_time` of an encounter ``enc`` at its time 0 (the UAVs at ``range_m``):
    what it computes, on any placement (e.g. two UAVs at different speeds)."""
    ctx = decision_context(enc, detection_range_m=range_m, config=config)
    if bool(ctx.active):
        family = family_of(config)
        if family.dimensions == 3:  # a vertical plan's end depends on its magnitude
            outputs = np.zeros(3)  # magnitude 0: the longest plan
            if policy is not None:
                outputs = np.asarray(as_batch_policy(policy)(ctx.inputs[None, None, :]), dtype=float)[0, 0]
            ctx = family.plan(ctx, outputs, config=config)[2].context
        return lead_time_s + float(ctx.breaks_s[-1]) + SETTLE_S
    pred = predict_collision(enc, horizon_s=np.inf, collision_distance_m=config.collision_distance_m)
    return lead_time_s + float(pred.t_min_s) + SETTLE_S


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
) -> Flight:
    """Simulate one encounter (:func:`MakeEncounterDiagram`) and measure it.

    Args:
        angle_deg: Approach angle in (0, 180].
        range_m: Detection range r (the UAVs reach separation r ``lead_time_s`` after start).
        policy: Batch or single policy callable, or the path of a network JSON file (whose
            maneuver family and ``vc`` settings are used when ``encounter_config`` is None).
        vehicle: The vehicle both UAVs are (``encounter_config.vehicle`` when that is given;
            its cruise speed is the encounter's speed).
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
    if encounter_config is not None and vehicle != VehicleConfig() and vehicle != encounter_config.vehicle:
        raise ValueError("vehicle differs from encounter_config.vehicle; give the vehicle in one of them")
    config = encounter_config or EncounterConfig(vehicle=vehicle)
    vehicle = config.vehicle  # the encounter's vehicle flies it
    # without an encounter config, a network file's own maneuver family and settings
    policy, config = resolve_policy(policy, config, adopt_maneuver=encounter_config is None)
    r_det = float(range_m if detection_range_m is None else detection_range_m)
    if t_end_s is None:
        t_end_s = default_end_time(angle_deg, range_m, config, lead_time_s, policy=policy)
    check_range("t_end_s", t_end_s, 0.0, math.inf, low_open=True)
    enc = standard_encounter(angle_deg, range_m, speed_m_s=vehicle.cruise_speed_m_s)
    enc = enc.at(-lead_time_s)
    if swap:
        enc = enc.swapped()
    observation = observation or ObservationModel()
    build = dict(policy=policy, vehicle=vehicle, encounter_config=config, gains=gains,
                 controller=controller, world_frame=True,  # the noses along the nominal plans
                 decision_trigger="witness" if observation.perfect and observation.monitor is None else "periodic",
                 monitors=observation.monitor is not None)
    fly_args = dict(encounter=enc, detection_range_m=r_det, observation=observation,
                    t_end_s=t_end_s, accuracy=accuracy, log_period_s=log_period_s)
    result, _ = _fly_standard(build, fly_args, angle_deg=angle_deg, meshcat=None)
    if log_csv is not None:
        write_log_csv(log_csv, result.times_s, result.states)
    if html is not None:
        # The replay is recorded in a second run: a visualizer's publish events change the
        # integrator's steps, and the reported numbers must not depend on recording.
        with replay_meshcat() as meshcat:
            _, h = _fly_standard(build, fly_args, angle_deg=angle_deg, meshcat=meshcat)
            finish_replay(meshcat, h, result, html)
            del h
    return result


def _fly_standard(build: dict, fly_args: dict, *, angle_deg: float, meshcat):
    """Build the diagram, set the encounter, fly it; ``(Flight, handles)``."""
    a = fly_args
    return build_and_fly(build, encounter=a["encounter"], detection_range_m=a["detection_range_m"],
                         observations={"a": a["observation"], "b": a["observation"]}, t_end_s=a["t_end_s"],
                         accuracy=a["accuracy"], context_accuracy=min(a["accuracy"], WITNESS_ACCURACY),
                         max_step_s=a["log_period_s"], meshcat=meshcat, angle_deg=angle_deg)
