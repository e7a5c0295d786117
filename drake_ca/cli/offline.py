"""The ``offline`` subcommand: the per-scenario offline optimum."""

from __future__ import annotations

import time

from drake_ca.cli.util import (
    FLYABILITY_HELP,
    add_vehicle_option,
    check_flyability_spec,
    check_seed,
    check_tolerance,
    check_vehicle,
    emit,
)
from drake_ca.core.detection import SearchConfig
from drake_ca.core.encounter import check_angle
from drake_ca.core.errors import check_int
from drake_ca.core.input_bounds import MAX_GRID_POINTS, MAX_OPTIMIZER_EVALS
from drake_ca.evaluation.offline import METHODS, OfflineResult, format_offline, offline_optimum

DEFAULT_POINTS = 501
DEFAULT_MAX_EVALS = 120


def _cmd_offline(args) -> None:
    try:
        angle = float(args.angle)
    except ValueError:
        raise ValueError(f"angle={args.angle[:40]!r} is not a number; give an angle in (0, 180] deg") from None
    angle = float(check_angle(angle))
    if args.method not in METHODS:
        raise ValueError(f"method={args.method[:40]!r} is not allowed; use one of {', '.join(METHODS)}")
    for option, value, method in (("--points", args.points, "grid"), ("--max-evals", args.max_evals, "nlopt")):
        if value is not None and args.method != method:
            raise ValueError(f"{option} applies to --method {method} only, not {args.method}")
    check_seed("--seed", args.seed)
    vehicle = check_vehicle(args)
    config = None if vehicle.is_default else vehicle.encounter_config()
    search = SearchConfig(tol_m=check_tolerance("--tol", args.tol, config))
    flyability = check_flyability_spec("--flyability", args.flyability).load(config)
    kwargs: dict = {"flyability": flyability, "search": search}
    if config is not None:
        kwargs["config"] = config
    if args.method == "grid":
        kwargs["points"] = check_int("--points", DEFAULT_POINTS if args.points is None else args.points,
                                     2, MAX_GRID_POINTS)
    elif args.method == "nlopt":
        kwargs["max_evals"] = check_int("--max-evals", DEFAULT_MAX_EVALS if args.max_evals is None
                                        else args.max_evals, 1, MAX_OPTIMIZER_EVALS)
    t0 = time.perf_counter()
    res = offline_optimum(angle, method=args.method, seed=args.seed, **kwargs)
    res = OfflineResult(**{**res.to_dict(), "wall_time_s": time.perf_counter() - t0})
    emit(args, res.to_dict(), format_offline(res))


def add_offline_subcommands(sub) -> None:
    p = sub.add_parser("offline", help="offline optimum fixed maneuver for one approach angle")
    p.add_argument("--angle", required=True, help="approach angle in (0, 180] deg")
    p.add_argument("--method", default="grid", help="grid (default), pso or nlopt")
    p.add_argument("--points", type=int, default=None,
                   help=f"grid: magnitudes per strategy, 2 ... {MAX_GRID_POINTS} (default {DEFAULT_POINTS})")
    p.add_argument("--max-evals", type=int, default=None,
                   help=f"nlopt: evaluations per strategy, 1 ... {MAX_OPTIMIZER_EVALS} (default {DEFAULT_MAX_EVALS})")
    p.add_argument("--seed", type=int, default=0, help="pso: random seed")
    p.add_argument("--tol", type=float, default=SearchConfig().tol_m,
                   help="r* bracket tolerance (m), in [1e-6, 0.1 d_col] (0.142 for the paper's vehicle)")
    p.add_argument("--flyability", default="default", help=f"veto of the r* search: {FLYABILITY_HELP}")
    add_vehicle_option(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_offline)
