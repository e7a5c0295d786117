"""The ``orca`` subcommand: the ORCA baseline's required detection range, flown in Drake."""

from __future__ import annotations

import time
from dataclasses import asdict

from drake_ca.cli.util import emit, parse_angles
from drake_ca.core.atomic import write_json_atomic
from drake_ca.core.orca_rule import OrcaConfig
from drake_ca.evaluation.orca import DEFAULT_ORCA_ANGLES, required_ranges, simulate_orca
from drake_ca.systems.uav import CONTROLLERS, DEFAULT_CONTROLLER


def _cmd_orca(args) -> None:

    angles = parse_angles(args.angles)
    orca = OrcaConfig(time_horizon_s=args.time_horizon, radius_scale=args.radius_scale)
    t0 = time.perf_counter()
    if args.range is not None:
        res = [asdict(simulate_orca(angle_deg=a, neighbor_distance_m=args.range, orca=orca,
                                    controller=args.controller)) for a in angles]
        payload = {"encounters": res, "orca": asdict(orca), "wall_time_s": time.perf_counter() - t0}
        text = "\n".join(f"{r['angle_deg']:6.1f} deg, neighbour distance {r['neighbor_distance_m']:.2f} m: "
                         f"min separation {r['min_separation_m']:.3f} m{' COLLIDED' if r['collided'] else ''}"
                         for r in res)
    else:
        rows = required_ranges(angles, orca=orca, tol_m=args.tol, workers=args.workers, controller=args.controller,
                               progress=not args.json)
        payload = {"rows": rows, "orca": asdict(orca), "controller": args.controller,
                   "wall_time_s": time.perf_counter() - t0}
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
    p.add_argument("--controller", choices=CONTROLLERS, default=DEFAULT_CONTROLLER, help="tracking controller")
    p.add_argument("--out", default=None, help="write the JSON here too")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_orca)


