"""Traffic (issue 26): the circle of n UAVs, the committed model against n-body ORCA, and the speed.

Run: ``python benchmarks/bench_traffic.py [--uavs 2,3,4,6,8,12,16] [--orca-range M] [--json PATH]``
(about 2-3 min on this 2-core machine, shared; ``--repeat K`` flies each run K times and keeps
the fastest, ``--no-orca`` the model only). In one run, side by side: the two-UAV head-on
encounter of :func:`drake_ca.sim.simulation.simulate` (the committed model at its R_req), then
for each n the ``circle`` scenario (radius 60 m) flown by the committed model's pipelines at the
head-on R_req and by n-body ORCA at the same neighbour distance (and, with ``--orca-range``, at a
second one: the committed ORCA's own head-on range on ``pd`` is 21.69 m). Each flight is timed
twice: the flight itself (``realtime``: simulated / wall seconds of :func:`drake_ca.sim.flight.fly`)
and with building the diagram and measuring (``total_s``). Prints docs/traffic.md's tables.
"""

from __future__ import annotations

import argparse
import json
import os
import time


def _row(label, res, total_s):
    s = res.summary()
    k = s.get("collisions_by_decision")
    roles = s["roles"]
    return {"run": label, "uavs": s["uavs"], "range_m": s["detection_range_m"], "collisions": s["collision_count"],
            "conflict_pairs": s["conflict_pairs"], "min_separation_m": s["min_separation_m"],
            "maneuvers": s["maneuvers"], "max_altitude_excursion_m": s["max_altitude_excursion_m"],
            "extra_path_m": s["extra_path_m"], "max_tracking_error_m": s["max_tracking_error_m"], "roles": f"{roles['climb']}/{roles['descend']}" if k else "",
            "collisions_mutual_onesided_unaddressed": "" if k is None else
            f"{k['mutual']}/{k['one-sided']}/{k['unaddressed']}",
            "wall_s": s["wall_time_s"], "total_s": total_s, "realtime": s["realtime_factor"], "diverged": s["diverged"]}


def kinematic_orca(scenario, neighbor_distance_m: float, *, pyrvo=None, dt: float = 0.05) -> float:
    """The closest pair of ``scenario`` flown by kinematic ORCA agents (RVO2's model: the new
    velocity is flown at once, every ``dt``; preferred velocity V towards the destination), with
    the Drake baseline's settings (OrcaConfig: tau 10 s, combined radius 1.1 d_col, V + 5 m/s):
    by :func:`drake_ca.core.orca_rule.orca_velocity_many`, or by pyrvo's own simulator."""
    import math

    import numpy as np

    from drake_ca.core.orca_rule import OrcaConfig, orca_velocity_many

    cfg, n = OrcaConfig(), scenario.n
    radius, v_nom = cfg.radius_scale * 1.42, float(np.hypot(*scenario.velocities[0]))
    dest = scenario.positions + scenario.velocities * scenario.flight_time_s
    p, v = scenario.positions.copy(), scenario.velocities.copy()
    sim = None
    if pyrvo is not None:
        sim = pyrvo.RVOSimulator()
        sim.set_time_step(dt)
        for i in range(n):
            sim.add_agent(tuple(p[i]), neighbor_distance_m, n, cfg.time_horizon_s, cfg.time_horizon_s, radius / 2,
                          cfg.max_speed_m_s, tuple(v[i]))
    closest = math.inf
    for _ in range(int(scenario.t_end_s / dt)):
        to_go = dest - p
        dist = np.linalg.norm(to_go, axis=1, keepdims=True)
        pref = np.where(dist > v_nom * dt, to_go / np.maximum(dist, 1e-12) * v_nom, to_go / dt)
        if sim is None:
            v = np.array([orca_velocity_many(p[i], v[i], [(p[j], v[j]) for j in range(n) if j != i
                                                          and np.hypot(*(p[j] - p[i])) <= neighbor_distance_m],
                                             pref[i], radius_m=radius, time_horizon_s=cfg.time_horizon_s,
                                             max_speed_m_s=cfg.max_speed_m_s, time_step_s=dt) for i in range(n)])
            p = p + v * dt
        else:
            for i in range(n):
                sim.set_agent_pref_velocity(i, tuple(pref[i]))
            sim.do_step()
            p = np.array([[sim.get_agent_position(i).x, sim.get_agent_position(i).y] for i in range(n)])
        gaps = np.linalg.norm(p[:, None] - p[None], axis=-1) + np.eye(n) * 1e9
        closest = min(closest, float(gaps.min()))
    return closest


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--uavs", default="2,3,4,6,8,12,16")
    parser.add_argument("--radius", type=float, default=60.0)
    parser.add_argument("--orca-range", type=float, default=None, help="also fly ORCA at this neighbour distance")
    parser.add_argument("--no-orca", action="store_true")
    parser.add_argument("--repeat", type=int, default=1, help="fly each run this often; report the fastest")
    parser.add_argument("--json", help="also write the rows to this file")
    args = parser.parse_args()

    from drake_ca.core.traffic import circle
    from drake_ca.evaluation.generalisation import load_policy
    from drake_ca.evaluation.required_range import load_required_range
    from drake_ca.evaluation.traffic import fly_traffic
    from drake_ca.sim.simulation import simulate

    batch, _, _, config, path = load_policy(None)
    r_req = float(max(load_required_range(path).r_req_nominal_m))
    v = config.speed_m_s
    load = os.getloadavg()[0]
    rows = []
    t0 = time.perf_counter()
    enc = simulate(angle_deg=180.0, range_m=2 * (args.radius - v), policy=batch, encounter_config=config,
                   detection_range_m=r_req)
    total = time.perf_counter() - t0
    rows.append({"run": "two-UAV encounter (simulate)", "uavs": 2, "range_m": r_req, "collisions": int(enc.collided),
                 "conflict_pairs": 1, "min_separation_m": enc.min_separation_m, "maneuvers": "", "roles": "",
                 "max_altitude_excursion_m": max(enc.max_altitude_excursion_m.values()), "extra_path_m": "",
                 "max_tracking_error_m": max(enc.max_tracking_error_m.values()),
                 "collisions_mutual_onesided_unaddressed": "", "wall_s": enc.wall_time_s, "total_s": total,
                 "realtime": enc.realtime_factor, "diverged": enc.diverged})
    runs = [("model", "decision", r_req)]
    if not args.no_orca:
        runs.append(("orca", "orca", r_req))
        if args.orca_range is not None:
            runs.append(("orca", "orca", float(args.orca_range)))
    for n in (int(x) for x in args.uavs.split(",")):
        scenario = circle(n, args.radius, speed_m_s=v, collision_distance_m=config.collision_distance_m)
        for label, driver, r in runs:
            best = None
            for _ in range(max(1, args.repeat)):
                t0 = time.perf_counter()
                res = fly_traffic(scenario, driver=driver, policy=batch, config=config, detection_range_m=r)
                row = _row(f"circle {label}", res, time.perf_counter() - t0)
                best = row if best is None or row["wall_s"] < best["wall_s"] else best
            rows.append(best)
            print(json.dumps(rows[-1]), flush=True)
    kinematic = []
    if not args.no_orca:
        try:
            import pyrvo
        except ImportError:
            pyrvo = None
        for n in (int(x) for x in args.uavs.split(",")):
            scenario = circle(n, args.radius, speed_m_s=v, collision_distance_m=config.collision_distance_m)
            for r in sorted({r for _, driver, r in runs if driver == "orca"}):
                kinematic.append({"uavs": n, "neighbor_distance_m": r, "ours_m": kinematic_orca(scenario, r),
                                  "pyrvo_m": None if pyrvo is None else kinematic_orca(scenario, r, pyrvo=pyrvo)})
    keys = list(rows[1].keys()) if len(rows) > 1 else list(rows[0].keys())
    print(f"\nload average at the start: {load:.2f}\n")
    print("| " + " | ".join(keys) + " |")
    print("|" + "---|" * len(keys))
    for row in rows:
        print("| " + " | ".join(_fmt(row.get(k, "")) for k in keys) + " |")
    if kinematic:
        print("\nkinematic ORCA on the same circles, closest pair (m):\n")
        print("| uavs | neighbour distance (m) | our linear program | pyrvo (RVO2) |\n|---|---|---|---|")
        for k in kinematic:
            print(f"| {k['uavs']} | {k['neighbor_distance_m']:.2f} | {k['ours_m']:.3f} | {_fmt(k['pyrvo_m'])} |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"load_average": load, "rows": rows, "kinematic_orca": kinematic}, f, indent=1)


def _fmt(x) -> str:
    if isinstance(x, float):
        return f"{x:.3f}" if abs(x) < 100 else f"{x:.1f}"
    return str(x)


if __name__ == "__main__":
    main()
