"""ORCA baseline (Van den Berg et al. 2011) flying the same Drake UAVs (docs/evaluation.md).

The two-agent ORCA rule (:func:`orca_velocity`), written out from RVO2's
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
import time
from dataclasses import asdict, dataclass

import numpy as np

from drake_ca.cli.util import emit, parse_angles
from drake_ca.core.config import EncounterConfig
from drake_ca.core.errors import check_range

DEFAULT_ORCA_ANGLES = (10.0, 30.0, 60.0, 90.0, 120.0, 150.0, 180.0)


@dataclass(frozen=True, kw_only=True)
class OrcaConfig:
    """ORCA and reference-generation parameters (see the module docstring)."""

    time_horizon_s: float = 10.0
    radius_scale: float = 1.1
    """Combined radius = radius_scale x d_col."""
    max_speed_m_s: float = 16.67 + 5.0
    accel_limit_m_s2: float = 15.0
    rate_hz: float = 20.0
    filter_omega_rad_s: float = 8.0
    own_velocity: str = "measured"
    """ORCA's own velocity: "measured" (plant state, like the peer's) or "command" (the last
    ORCA velocity, as in RVO2's kinematic agents)."""
    """Natural frequency of the reference's velocity filter."""
    return_gain_1_s: float = 0.5

    def __post_init__(self) -> None:
        check_range("time_horizon_s", self.time_horizon_s, 0.0, math.inf, low_open=True)
        check_range("radius_scale", self.radius_scale, 0.0, math.inf, low_open=True)
        check_range("max_speed_m_s", self.max_speed_m_s, 0.0, math.inf, low_open=True)
        check_range("accel_limit_m_s2", self.accel_limit_m_s2, 0.0, math.inf, low_open=True)
        check_range("rate_hz", self.rate_hz, 0.1, 1000.0)
        check_range("filter_omega_rad_s", self.filter_omega_rad_s, 0.0, math.inf, low_open=True)
        check_range("return_gain_1_s", self.return_gain_1_s, 0.0, math.inf)


def _det(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def orca_half_plane(p_a, v_a, p_b, v_b, *, radius_m: float, time_horizon_s: float, time_step_s: float):
    """ORCA line ``(point, direction)`` for A induced by B; permitted side: left of direction."""
    rel_pos = np.asarray(p_b, float) - np.asarray(p_a, float)
    rel_vel = np.asarray(v_a, float) - np.asarray(v_b, float)
    dist_sq = float(rel_pos @ rel_pos)
    r, r_sq = radius_m, radius_m * radius_m
    inv_tau = 1.0 / time_horizon_s
    if dist_sq > r_sq:
        w = rel_vel - inv_tau * rel_pos
        w_len_sq = float(w @ w)
        dot1 = float(w @ rel_pos)
        if dot1 < 0.0 and dot1 * dot1 > r_sq * w_len_sq:  # cut-off circle
            w_len = math.sqrt(w_len_sq)
            unit_w = w / w_len
            direction = np.array([unit_w[1], -unit_w[0]])
            u = (r * inv_tau - w_len) * unit_w
        else:  # legs
            leg = math.sqrt(dist_sq - r_sq)
            if _det(rel_pos, w) > 0.0:
                direction = np.array([rel_pos[0] * leg - rel_pos[1] * r, rel_pos[0] * r + rel_pos[1] * leg]) / dist_sq
            else:
                direction = -np.array([rel_pos[0] * leg + rel_pos[1] * r, -rel_pos[0] * r + rel_pos[1] * leg]) / dist_sq
            u = float(rel_vel @ direction) * direction - rel_vel
    else:  # overlapping: resolve within one time step
        inv_dt = 1.0 / time_step_s
        w = rel_vel - inv_dt * rel_pos
        w_len = math.sqrt(float(w @ w))
        unit_w = w / w_len if w_len > 0 else np.array([1.0, 0.0])
        direction = np.array([unit_w[1], -unit_w[0]])
        u = (r * inv_dt - w_len) * unit_w
    point = np.asarray(v_a, float) + 0.5 * u
    return point, direction


def closest_permitted(point, direction, v_pref, max_speed: float) -> np.ndarray:
    """Velocity closest to ``v_pref`` left of the line and within ``max_speed`` (RVO2's LP)."""
    v_pref = np.asarray(v_pref, float)
    speed = math.hypot(*v_pref)
    cand = v_pref if speed <= max_speed else v_pref * (max_speed / speed)
    if _det(direction, point - cand) <= 0.0:  # already permitted
        return cand
    # on the line, closest to v_pref, clipped to the disc
    dot = float(point @ direction)
    disc = dot * dot + max_speed * max_speed - float(point @ point)
    if disc < 0.0:  # the disc misses the half-plane: go deepest into it
        normal = np.array([-direction[1], direction[0]])
        return max_speed * normal
    sq = math.sqrt(disc)
    t_left, t_right = -dot - sq, -dot + sq
    t = float(direction @ (v_pref - point))
    return point + min(max(t, t_left), t_right) * direction


def orca_velocity(p_a, v_a, p_b, v_b, v_pref, *, radius_m: float, time_horizon_s: float,
                  max_speed_m_s: float, time_step_s: float = 0.05) -> np.ndarray:
    """A's new velocity under the two-agent ORCA rule (module docstring)."""
    point, direction = orca_half_plane(p_a, v_a, p_b, v_b, radius_m=radius_m,
                                       time_horizon_s=time_horizon_s, time_step_s=time_step_s)
    return closest_permitted(point, direction, v_pref, max_speed_m_s)


@dataclass(frozen=True)
class OrcaEncounterResult:
    angle_deg: float
    neighbor_distance_m: float
    min_separation_m: float
    collided: bool
    max_tracking_error_m: float
    wall_time_s: float
    sim_time_s: float


def simulate_orca(*, angle_deg: float, neighbor_distance_m: float, orca: OrcaConfig | None = None,
                  config: EncounterConfig | None = None, lead_time_s: float = 1.0,
                  settle_s: float = 4.0, with_states: bool = False):
    """Fly the standard encounter in Drake with both UAVs under ORCA.

    The UAVs start ``lead_time_s`` before their separation equals ``max(neighbor distance,
    w * 2 s)`` (w = closing speed) and fly until ``settle_s`` after the nominal crossing.
    Returns an :class:`OrcaEncounterResult` (and ``(times, states)`` with ``with_states``).
    """
    from pydrake.systems.analysis import Simulator

    from drake_ca.core.encounter import check_angle, standard_encounter
    from drake_ca.sim.simulation import _hermite_min_separation
    from drake_ca.systems.encounter_diagram import logged_states
    from drake_ca.systems.orca_reference import MakeOrcaEncounterDiagram

    angle = float(check_angle(angle_deg))
    check_range("neighbor_distance_m", neighbor_distance_m, 0.0, math.inf, low_open=True)
    orca = orca or OrcaConfig()
    config = config or EncounterConfig()
    theta = math.radians(angle)
    closing = 2.0 * config.speed_m_s * math.sin(theta / 2.0)
    start_range = max(float(neighbor_distance_m), 2.0 * closing, 3.0 * config.collision_distance_m)
    diagram, h = MakeOrcaEncounterDiagram(angle_deg=angle, range_m=start_range,
                                          neighbor_distance_m=float(neighbor_distance_m), orca=orca,
                                          config=config, lead_time_s=lead_time_s)
    enc = standard_encounter(angle, start_range, speed_m_s=config.speed_m_s)
    t_cross = lead_time_s + float(np.linalg.norm(enc.p_a[..., :]) / config.speed_m_s)
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    h.SetInitialState(context)
    simulator.get_mutable_integrator().set_target_accuracy(1e-3)
    max_err = {"v": 0.0}

    def monitor(root):
        for key in ("a", "b"):
            uav = h.uav[key]
            x = uav.plant.GetMyContextFromRoot(root).get_continuous_state_vector()
            ref = uav.reference_port.Eval(uav.source.GetMyContextFromRoot(root))
            e = math.sqrt((x[0] - ref[0]) ** 2 + (x[1] - ref[1]) ** 2 + (x[2] - ref[2]) ** 2)
            max_err["v"] = max(max_err["v"], e) if math.isfinite(e) else math.inf
        from pydrake.systems.framework import EventStatus

        return EventStatus.Succeeded()

    simulator.set_monitor(monitor)
    start = time.perf_counter()
    simulator.AdvanceTo(t_cross + settle_s)
    wall = time.perf_counter() - start
    states = {}
    for key in ("a", "b"):
        t, x = logged_states(h.logger[key], context)
        states[key] = x
    d, _ = _hermite_min_separation(t, states["a"][:, 0:3], states["a"][:, 6:9], states["b"][:, 0:3],
                                   states["b"][:, 6:9])
    res = OrcaEncounterResult(angle_deg=angle, neighbor_distance_m=float(neighbor_distance_m),
                              min_separation_m=float(d), collided=bool(d < config.collision_distance_m),
                              max_tracking_error_m=float(max_err["v"]), wall_time_s=wall,
                              sim_time_s=float(context.get_time()))
    return (res, t, states) if with_states else res


def _orca_job(job: dict) -> dict:
    return asdict(simulate_orca(angle_deg=job["angle_deg"], neighbor_distance_m=job["range_m"],
                                orca=job.get("orca")))


def _run(jobs, executor):
    if executor is None:
        return [_orca_job(j) for j in jobs]
    return list(executor.map(_orca_job, jobs))


def required_ranges(angles_deg=DEFAULT_ORCA_ANGLES, *, orca: OrcaConfig | None = None, tol_m: float = 0.05,
                    high_m: float = 40.0, max_high_m: float = 200.0, workers: int = 2,
                    progress: bool = True) -> list[dict]:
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
            out = _run([{"angle_deg": a, "range_m": hi[a], "orca": orca} for a in pending], executor)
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
            out = _run([{"angle_deg": a, "range_m": mids[a], "orca": orca} for a in active], executor)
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
                     "bracket_m": [lo[a], hi[a] if ok else None], "runs": runs[a]})
    return rows


def _cmd_orca(args) -> None:
    from drake_ca.core.atomic import write_json_atomic

    angles = parse_angles(args.angles)
    orca = OrcaConfig(time_horizon_s=args.time_horizon, radius_scale=args.radius_scale)
    t0 = time.perf_counter()
    if args.range is not None:
        res = [asdict(simulate_orca(angle_deg=a, neighbor_distance_m=args.range, orca=orca)) for a in angles]
        payload = {"encounters": res, "orca": asdict(orca), "wall_time_s": time.perf_counter() - t0}
        text = "\n".join(f"{r['angle_deg']:6.1f} deg, neighbour distance {r['neighbor_distance_m']:.2f} m: "
                         f"min separation {r['min_separation_m']:.3f} m{' COLLIDED' if r['collided'] else ''}"
                         for r in res)
    else:
        rows = required_ranges(angles, orca=orca, tol_m=args.tol, workers=args.workers,
                               progress=not args.json)
        payload = {"rows": rows, "orca": asdict(orca), "wall_time_s": time.perf_counter() - t0}
        text = "\n".join(f"{r['angle_deg']:6.1f} deg: ORCA needs {r['required_range_m']} m "
                         f"({r['runs']} Drake runs)" for r in rows)
    if args.out:
        write_json_atomic(args.out, payload)
    emit(args, payload, text)


def add_orca_subcommands(sub) -> None:
    p = sub.add_parser("orca", help="ORCA baseline in Drake: required detection range (bisection)")
    p.add_argument("--angles", default=",".join(f"{a:g}" for a in DEFAULT_ORCA_ANGLES), help="angles spec")
    p.add_argument("--range", type=float, default=None, help="simulate at this neighbour distance only")
    p.add_argument("--tol", type=float, default=0.05, help="bisection tolerance (m)")
    p.add_argument("--time-horizon", type=float, default=OrcaConfig().time_horizon_s, help="ORCA tau (s)")
    p.add_argument("--radius-scale", type=float, default=OrcaConfig().radius_scale, help="combined radius / d_col")
    p.add_argument("--workers", type=int, default=2, help="worker processes")
    p.add_argument("--out", default=None, help="write the JSON here too")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_orca)


__all__ = ["DEFAULT_ORCA_ANGLES", "OrcaConfig", "add_orca_subcommands", "closest_permitted",
           "orca_half_plane", "orca_velocity", "required_ranges", "simulate_orca"]
