"""The ``orca`` subcommand: the ORCA baseline's required detection range, flown in Drake."""

from __future__ import annotations

import time
from dataclasses import asdict

from drake_ca.cli.util import check_output_file, check_tolerance, check_workers, emit, parse_angles
from drake_ca.core.atomic import write_json_atomic
from drake_ca.core.config import EncounterConfig
from drake_ca.core.errors import check_range
from drake_ca.core.orca_rule import OrcaConfig
from drake_ca.evaluation.orca import DEFAULT_ORCA_ANGLES, required_ranges, simulate_orca
from drake_ca.systems.uav import CONTROLLERS, DEFAULT_CONTROLLER

MAX_TIME_HORIZON_S = 60.0
"""Largest ORCA time horizon tau (s): six times the decision horizon t_H."""
MAX_RADIUS_SCALE = 10.0
"""Largest combined radius / d_col."""
MIN_ORCA_TOL_M = 1e-3
"""Finest ORCA bisection tolerance (m): each step is a Drake run."""


def _cmd_orca(args) -> None:
    angles = parse_angles(args.angles, name="--angles")
    config = EncounterConfig()
    if args.range is not None:
        check_range("--range (neighbour distance, m)", args.range, 0.0, config.r_max_m, low_open=True)
    else:
        check_tolerance("--tol", args.tol, config, low=MIN_ORCA_TOL_M)
        check_workers("--workers", args.workers)
    check_range("--time-horizon (s)", args.time_horizon, 0.0, MAX_TIME_HORIZON_S, low_open=True)
    check_range("--radius-scale", args.radius_scale, 0.0, MAX_RADIUS_SCALE, low_open=True)
    if args.out:
        check_output_file("--out", args.out)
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
    p.add_argument("--range", type=float, default=None, help="simulate at this neighbour distance only, m, (0, r_max = 200]")
    p.add_argument("--tol", type=float, default=0.05, help="bisection tolerance (m), in [0.001, 0.1 d_col = 0.142]")
    p.add_argument("--time-horizon", type=float, default=OrcaConfig().time_horizon_s, help="ORCA tau (s), (0, 60]")
    p.add_argument("--radius-scale", type=float, default=OrcaConfig().radius_scale, help="combined radius / d_col, (0, 10]")
    p.add_argument("--workers", type=int, default=2, help="worker processes, 1 ... 256")
    p.add_argument("--controller", choices=CONTROLLERS, default=DEFAULT_CONTROLLER, help="tracking controller")
    p.add_argument("--out", default=None, help="write the JSON here too")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_orca)


