"""The ``limit`` subcommand: the vehicle's physical limit by Drake trajectory optimisation."""

from __future__ import annotations

import time

from drake_ca.cli.util import add_vehicle_option, check_vehicle, emit, parse_angles
from drake_ca.core.encounter import check_angle
from drake_ca.core.errors import check_range
from drake_ca.evaluation.limit import physical_limits


def _cmd_limit(args) -> None:
    if (args.angle is None) == (args.angles is None):
        raise ValueError("give exactly one of --angle DEG or --angles SPEC")
    if args.angle is not None:
        check_angle(args.angle)
        angles = [float(args.angle)]
    else:
        angles = parse_angles(args.angles)
        if len(angles) > 36:
            raise ValueError(f"angles: {len(angles)} angles; the limit takes at most 36 (minutes each)")
    if args.max_tilt_deg is not None:
        check_range("max_tilt_deg", args.max_tilt_deg, 0.0, 90.0, low_open=True, high_open=True)
    vehicle = check_vehicle(args)
    config = None if vehicle.is_default else vehicle.encounter_config()
    t0 = time.perf_counter()
    rows = [r.as_dict() for r in physical_limits(angles, config=config, max_tilt_deg=args.max_tilt_deg)]
    lines = [f"{'angle':>6} {'limit_m':>8} {'kinematic_m':>11} {'verified_sep_m':>14} "
             f"{'max_tilt':>8} {'family':>16} {'solve_s':>8}"]
    lines += [f"{r['angle_deg']:6.1f} {r['r_limit_m']:8.3f} {r['kinematic_bound_m']:11.3f} "
              f"{r['min_separation_verified_m']:14.4f} {r['max_tilt_deg']:8.1f} "
              f"{r['start_family']:>16} {r['solve_time_s']:8.1f}" for r in rows]
    payload = rows[0] if args.angle is not None else {"rows": rows, "wall_time_s": time.perf_counter() - t0}
    emit(args, payload, "\n".join(lines))


def add_limit_subcommands(sub) -> None:
    p = sub.add_parser("limit", help="the vehicle's physical limit: smallest detection range any control survives")
    p.add_argument("--angle", type=float, help="approach angle in (0, 180] deg")
    p.add_argument("--angles", help="angle spec START:STOP[:STEP] or a comma list (at most 36 angles)")
    p.add_argument("--max-tilt-deg", type=float, default=None,
                   help="practical limit: keep both UAVs' tilt at or below DEG, in (0, 90) (default: none)")
    add_vehicle_option(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_limit)
