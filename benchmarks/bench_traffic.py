"""Traffic (issue 26): the circle of n UAVs, the committed model against n-body ORCA, and the speed.

Run: ``python benchmarks/bench_traffic.py [--uavs 2,3,4,6,8,12,16] [--orca-range M] [--levels-range M]
[--design] [--variants] [--json PATH]`` (about 4 min on this 2-core machine, shared, with ``--design`` 1 min more;
``--repeat K`` flies each run K times and keeps the fastest, ``--no-orca`` the model only). In one
run, side by side: the two-UAV head-on encounter of :func:`drake_ca.sim.simulation.simulate` (the
committed model at its R_req), then for each n the ``circle`` scenario (radius 60 m) flown by the
committed model's pipelines at the head-on R_req, deciding once (the default protocol) and with the
levels protocol (``ProtocolConfig(levels=True)``, docs/traffic.md), the levels again at the range
the design needs (``--levels-range``; with ``--design`` the largest of the closed-form table of
:func:`drake_ca.evaluation.level_design.circle_design` over n >= 3, printed first), and n-body ORCA
at the R_req neighbour distance (and, with ``--orca-range``, at a second one: the committed ORCA's
own head-on range on ``pd`` is 21.69 m). Each flight is timed twice: the flight itself
(``realtime``: simulated / wall seconds of :func:`drake_ca.sim.flight.fly`) and with building the
diagram and measuring (``total_s``). Prints docs/traffic.md's tables. ``--variants`` flies only
the levels on circles turned, mirrored and moved by a millimetre or a centimetre, and the late third
UAV (:func:`variants`; about 1.5 min).
"""

from __future__ import annotations

import argparse
import json
import os
import time

DESIGN_LEVELS_RANGE_M = 12.5355
"""The largest detection range the levels' closed form needs over the circles of 3-16 UAVs (n = 3;
docs/traffic.md's design table), the default of ``--levels-range``."""


def _row(label, res, total_s):
    s = res.summary()
    k = s.get("collisions_by_decision")
    roles = s["roles"]
    return {"run": label, "uavs": s["uavs"], "range_m": s["detection_range_m"], "collisions": s["collision_count"],
            "conflict_pairs": s["conflict_pairs"], "min_separation_m": s["min_separation_m"],
            "maneuvers": s["maneuvers"], "max_altitude_excursion_m": s["max_altitude_excursion_m"],
            "max_climb_m": s["max_climb_m"], "max_descent_m": s["max_descent_m"], "redecisions": s["redecisions"],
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


def variants(batch, config, ranges, ns=(3, 8, 16), radius: float = 60.0) -> list:
    """The levels on circles that are not the exact one: turned by 7 deg and mirrored (y -> -y), at
    each of ``ranges``; every position moved by N(0, sigma) (seeds 0, 1, 2; sigma 1 mm to 1 m), at
    ``ranges[0]``, deciding once and with the levels; and docs/traffic.md's late third UAV (world
    turned by 0, 30, 200 deg) both ways."""
    import math

    import numpy as np

    from drake_ca.core.sensing import ProtocolConfig
    from drake_ca.core.traffic import Scenario, circle
    from drake_ca.evaluation.traffic import fly_traffic

    levels, v, out = ProtocolConfig(levels=True), config.speed_m_s, []

    def fly(case, p, w, t, r, protocol, label):
        res = fly_traffic(Scenario("circle", p, w, t, {}), policy=batch, config=config, detection_range_m=r,
                          protocol=protocol)
        last = [x[-1].strategy for x in res.flight.decision_records.values() if x]
        out.append({"case": case, "protocol": label, "range_m": r, "collisions": len(res.collisions),
                    "min_separation_m": res.min_separation_m, "redecisions": sum(res.redecisions.values()),
                    "last decisions (level/pair/escape)": f"{last.count('level')}/{last.count('vc')}/{last.count('escape')}",
                    "max_climb_m": res.max_climb_m, "max_descent_m": res.max_descent_m})
        print(json.dumps(out[-1]), flush=True)
        return res

    for n in ns:
        base = circle(n, radius, speed_m_s=v, collision_distance_m=config.collision_distance_m)
        turn = math.radians(7.0)
        rot = np.array([[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]])
        for name, (p, w) in {"turned 7 deg": (base.positions @ rot.T, base.velocities @ rot.T),
                             "mirrored": (base.positions * [1.0, -1.0], base.velocities * [1.0, -1.0])}.items():
            for r in ranges:
                fly(f"circle {n}, {name}", p, w, base.flight_time_s, r, levels, "levels")
        for sigma in (1e-3, 1e-2, 0.1, 0.5, 1.0):
            for seed in (0, 1, 2):
                moved = base.positions + np.random.default_rng(seed).normal(0.0, sigma, base.positions.shape)
                for protocol, label in ((None, "decide-once"), (levels, "levels")):
                    fly(f"circle {n}, moved {sigma:g} m, seed {seed}", moved, base.velocities, base.flight_time_s,
                        ranges[0], protocol, label)
    for deg in (0.0, 30.0, 200.0):
        h = math.radians(deg)
        rot = np.array([[math.cos(h), -math.sin(h)], [math.sin(h), math.cos(h)]])
        p = np.array([[-50.0, 0.0], [50.0, 0.0], [20.0, -70.0]]) @ rot.T
        w = np.array([[v, 0.0], [-v, 0.0], [0.0, v]]) @ rot.T
        for protocol, label in ((None, "decide-once"), (levels, "levels")):
            res = fly(f"late third UAV, {deg:g} deg", p, w, 6.0, ranges[0], protocol, label)
            out[-1]["A-C_m"] = res.pair_separation_m[("u00", "u02")]
            out[-1]["decisions A, B, C"] = " ".join(
                "/".join(f"{x.strategy}{x.role:+d}" for x in res.flight.decision_records[k]) for k in ("u00", "u01", "u02"))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--uavs", default="2,3,4,6,8,12,16")
    parser.add_argument("--radius", type=float, default=60.0)
    parser.add_argument("--orca-range", type=float, default=None, help="also fly ORCA at this neighbour distance")
    parser.add_argument("--no-orca", action="store_true")
    parser.add_argument("--levels-range", type=float, default=None,
                        help=f"fly the levels also at this range (default {DESIGN_LEVELS_RANGE_M}, or --design's)")
    parser.add_argument("--design", action="store_true", help="print the levels' closed-form design table first")
    parser.add_argument("--variants", action="store_true",
                        help="only the levels on turned, mirrored and moved circles and the late third UAV")
    parser.add_argument("--repeat", type=int, default=1, help="fly each run this often; report the fastest")
    parser.add_argument("--json", help="also write the rows to this file")
    args = parser.parse_args()

    from drake_ca.core.sensing import ProtocolConfig
    from drake_ca.core.traffic import circle
    from drake_ca.evaluation.generalisation import load_policy
    from drake_ca.evaluation.level_design import circle_design
    from drake_ca.evaluation.required_range import load_required_range
    from drake_ca.evaluation.traffic import fly_traffic
    from drake_ca.sim.simulation import simulate

    batch, _, _, config, path = load_policy(None)
    r_req = float(max(load_required_range(path).r_req_nominal_m))
    levels_range = args.levels_range or DESIGN_LEVELS_RANGE_M
    if args.design:
        design = circle_design((3, 4, 6, 8, 12, 16), config=config)
        print("| n | time to go (s) | detection range (m) | with 60 ms latency (m) | spacing at the meeting (m) |"
              " highest climb (m) | deepest descent (m) |\n|---|---|---|---|---|---|---|")
        for d in design:
            print(f"| {d.n} | {d.time_to_go_s:.3f} | {d.detection_range_m:.2f} | {d.detection_range_rreq_m:.2f} | "
                  f"{d.spacing_m:.3f} | {d.climb_m:.2f} | {d.descent_m:.2f} |", flush=True)
        levels_range = args.levels_range or max(d.detection_range_m for d in design)
    levels = ProtocolConfig(levels=True)
    if args.variants:
        rows = variants(batch, config, [r_req, levels_range])
        keys = list(dict.fromkeys(k for row in rows for k in row))
        print("\n| " + " | ".join(keys) + " |\n|" + "---|" * len(keys))
        for row in rows:
            print("| " + " | ".join(_fmt(row.get(k, "")) for k in keys) + " |")
        return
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
    runs = [("model", "decision", r_req, None), ("levels", "decision", r_req, levels),
            ("levels", "decision", levels_range, levels)]
    if not args.no_orca:
        runs.append(("orca", "orca", r_req, None))
        if args.orca_range is not None:
            runs.append(("orca", "orca", float(args.orca_range), None))
    for n in (int(x) for x in args.uavs.split(",")):
        scenario = circle(n, args.radius, speed_m_s=v, collision_distance_m=config.collision_distance_m)
        for label, driver, r, protocol in runs:
            best = None
            for _ in range(max(1, args.repeat)):
                t0 = time.perf_counter()
                res = fly_traffic(scenario, driver=driver, policy=batch, config=config, detection_range_m=r,
                                  protocol=protocol)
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
            for r in sorted({r for _, driver, r, _ in runs if driver == "orca"}):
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
