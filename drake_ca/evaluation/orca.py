"""ORCA baseline (Van den Berg et al. 2011) flying the same Drake UAVs (docs/evaluation.md).

The two-agent ORCA rule (:func:`drake_ca.core.orca_rule.orca_velocity`), written out from RVO2's
``Agent::computeNewVelocity`` for one neighbour and no obstacles:

1. The velocity obstacle of B for A, truncated by the time horizon ``tau``: relative
   position ``p = p_B - p_A``, relative velocity ``v = v_A - v_B``, combined radius ``R``.
   ``u`` is the smallest change of ``v`` that takes it to the boundary of the truncated cone
   (the cut-off disc of centre ``p / tau`` and radius ``R / tau``, or a leg). When the
   agents already overlap, the cut-off disc uses the replanning period instead of ``tau``.
2. Reciprocity: A takes half, the half-plane ``{v' : (v' - (v_A + u / 2)) . n >= 0}``
   (n the outward normal of the VO boundary at the closest point).
3. The new velocity is the one closest to the preferred velocity inside that half-plane and
   within ``max_speed`` (a 2-D linear program with one line and a disc; when the disc misses
   the half-plane, the velocity of the disc deepest into the half-plane).

:class:`drake_ca.systems.orca_reference.OrcaReference` turns the new velocity into the
reference (p, v, a) of the same PD controller, replanned at ``rate_hz`` (20 Hz): the
reference velocity follows the ORCA velocity through a critically damped second-order filter
(8 rad/s, acceleration at most ``accel_limit``), one period of constant jerk per replan. The peer counts as a
neighbour when its distance is at most the *neighbour distance*, which plays the role of
the detection range. The preferred velocity returns a UAV to its original schedule:
``v_nom + k (p_nom(t) - p)``, clipped to ``max_speed``.

:func:`required_range` bisects the smallest neighbour distance with no collision in Drake
(minimum separation >= d_col), assuming that more range never hurts (checked at the bracket's
ends). Defaults (documented choices, :class:`OrcaConfig`): ``tau`` = 10 s (t_H), combined
radius 1.1 d_col, ``max_speed`` = V + 5 m/s, acceleration limit 15 m/s^2, ``k`` = 0.5 1/s,
own velocity measured (like the peer's: with the commanded one, the lag of the reference behind
the command made both UAVs escalate into a collision at 90 and 180 deg even at 100 m).
"""

from __future__ import annotations

import math
import sys
from dataclasses import asdict, dataclass

import numpy as np

from drake_ca.core.config import EncounterConfig
from drake_ca.core.encounter import check_angle, standard_encounter
from drake_ca.core.errors import check_range
from drake_ca.core.orca_rule import OrcaConfig
from drake_ca.core.portable import norm
from drake_ca.sim.flight import build_and_fly
from drake_ca.systems.uav import DEFAULT_CONTROLLER

DEFAULT_ORCA_ANGLES = (10.0, 30.0, 60.0, 90.0, 120.0, 150.0, 180.0)
ORCA_ACCURACY = 1e-3
"""Integrator target accuracy of the ORCA flights."""


@dataclass(frozen=True)
class OrcaEncounterResult:
    """One ORCA flight as the bisection and ``drake-ca orca --range`` report it (the worst UAV's
    tracking error; the neighbour distance is the flight's detection range)."""

    angle_deg: float
    neighbor_distance_m: float
    min_separation_m: float
    collided: bool
    max_tracking_error_m: float
    wall_time_s: float
    sim_time_s: float

    @classmethod
    def of(cls, flight) -> OrcaEncounterResult:
        """The row of a :class:`drake_ca.sim.flight.Flight`."""
        return cls(angle_deg=flight.angle_deg, neighbor_distance_m=flight.detection_range_m,
                   min_separation_m=flight.min_separation_m, collided=flight.collided,
                   max_tracking_error_m=float(max(flight.max_tracking_error_m.values())),
                   wall_time_s=flight.wall_time_s, sim_time_s=flight.sim_time_s)


def simulate_orca(*, angle_deg: float, neighbor_distance_m: float, orca: OrcaConfig | None = None,
                  config: EncounterConfig | None = None, lead_time_s: float = 1.0,
                  settle_s: float = 4.0, with_states: bool = False,
                  controller: str = DEFAULT_CONTROLLER):
    """Fly the standard encounter in Drake with both UAVs under ORCA.

    The UAVs start ``lead_time_s`` before their separation equals ``max(neighbor distance,
    w * 2 s, 3 d_col)`` (w = closing speed) and fly until ``settle_s`` after the nominal
    crossing, in the world frame with the noses along their headings; the flight is built, flown and
    measured by :func:`drake_ca.sim.flight.build_and_fly` (integrator accuracy 1e-3). Returns an
    :class:`OrcaEncounterResult` (and ``(times, states)`` with ``with_states``).
    """
    angle = float(check_angle(angle_deg))
    check_range("neighbor_distance_m", neighbor_distance_m, 0.0, math.inf, low_open=True)
    orca = orca or OrcaConfig()
    config = config or EncounterConfig()
    theta = math.radians(angle)
    closing = 2.0 * config.speed_m_s * math.sin(theta / 2.0)
    start_range = max(float(neighbor_distance_m), 2.0 * closing, 3.0 * config.collision_distance_m)
    enc = standard_encounter(angle, start_range, speed_m_s=config.speed_m_s)
    t_cross = lead_time_s + float(norm(enc.p_a) / config.speed_m_s)
    start = enc.at(-lead_time_s)
    build = dict(drivers=("orca", "orca"), vehicle=config.vehicle, encounter_config=config,
                 controller=controller, orca=orca, world_frame=True)
    flight, _ = build_and_fly(build, encounter=start, detection_range_m=float(neighbor_distance_m),
                              t_end_s=t_cross + settle_s, accuracy=ORCA_ACCURACY, angle_deg=angle)
    res = OrcaEncounterResult.of(flight)
    return (res, flight.times_s, flight.states) if with_states else res


def _orca_job(job: dict) -> dict:
    return asdict(simulate_orca(angle_deg=job["angle_deg"], neighbor_distance_m=job["range_m"],
                                orca=job.get("orca"), controller=job.get("controller", DEFAULT_CONTROLLER)))


def _run(jobs, executor):
    if executor is None:
        return [_orca_job(j) for j in jobs]
    return list(executor.map(_orca_job, jobs))


def required_ranges(angles_deg=DEFAULT_ORCA_ANGLES, *, orca: OrcaConfig | None = None, tol_m: float = 0.05,
                    high_m: float = 40.0, max_high_m: float = 200.0, workers: int = 2,
                    progress: bool = True, controller: str = DEFAULT_CONTROLLER) -> list[dict]:
    """Smallest collision-free neighbour distance per angle, by bisection in Drake.

    All angles advance together (one batch of Drake runs per bisection step, spread over
    ``workers`` processes). Returns rows ``angle_deg, required_range_m, min_separation_m
    (at it), runs, bracket_m`` (``required_range_m`` None when even ``max_high_m`` collides).
    """
    check_range("tol_m", tol_m, 0.0, math.inf, low_open=True)
    check_range("workers", workers, 1, 256)
    angles = [float(a) for a in np.atleast_1d(angles_deg)]
    orca = orca or OrcaConfig()
    d_col = EncounterConfig().collision_distance_m
    lo = {a: d_col for a in angles}
    hi = {a: high_m for a in angles}
    at_hi: dict = {}
    runs = {a: 0 for a in angles}
    log = (lambda m: print(m, file=sys.stderr, flush=True)) if progress else (lambda m: None)
    from contextlib import nullcontext

    if workers > 1:
        from concurrent.futures import ProcessPoolExecutor

        ctx = ProcessPoolExecutor(max_workers=int(workers))
    else:
        ctx = nullcontext(None)
    with ctx as executor:
        # make sure the upper end is collision-free (double it up to max_high_m)
        pending = list(angles)
        while pending:
            out = _run([{"angle_deg": a, "range_m": hi[a], "orca": orca, "controller": controller} for a in pending], executor)
            nxt = []
            for a, r in zip(pending, out, strict=True):
                runs[a] += 1
                if r["collided"]:
                    lo[a] = hi[a]
                    if hi[a] >= max_high_m:
                        hi[a] = math.inf
                    else:
                        hi[a] = min(2.0 * hi[a], max_high_m)
                        nxt.append(a)
                else:
                    at_hi[a] = r
            pending = nxt
        step = 0
        while True:
            active = [a for a in angles if math.isfinite(hi[a]) and hi[a] - lo[a] > tol_m]
            if not active:
                break
            mids = {a: 0.5 * (lo[a] + hi[a]) for a in active}
            out = _run([{"angle_deg": a, "range_m": mids[a], "orca": orca, "controller": controller} for a in active], executor)
            for a, r in zip(active, out, strict=True):
                runs[a] += 1
                if r["collided"]:
                    lo[a] = mids[a]
                else:
                    hi[a], at_hi[a] = mids[a], r
            step += 1
            log(f"orca bisection step {step}: " + ", ".join(f"{a:g}:[{lo[a]:.2f},{hi[a]:.2f}]" for a in active))
    rows = []
    for a in angles:
        ok = math.isfinite(hi[a])
        rows.append({"angle_deg": a, "required_range_m": hi[a] if ok else None,
                     "min_separation_m": at_hi[a]["min_separation_m"] if ok else None,
                     "max_tracking_error_m": at_hi[a]["max_tracking_error_m"] if ok else None,
                     "bracket_m": [lo[a], hi[a] if ok else None], "runs": runs[a],
                     "controller": controller})
    return rows


__all__ = ["DEFAULT_ORCA_ANGLES", "OrcaConfig", "required_ranges", "simulate_orca"]
