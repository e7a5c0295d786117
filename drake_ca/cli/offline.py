"""The ``offline`` subcommand: the per-scenario offline optimum."""

from __future__ import annotations

import time

from drake_ca.cli.util import emit
from drake_ca.core.detection import SearchConfig
from drake_ca.core.encounter import check_angle
from drake_ca.evaluation.offline import METHODS, OfflineResult, format_offline, offline_optimum


def _cmd_offline(args) -> None:
    try:
        angle = float(args.angle)
    except ValueError:
        raise ValueError(f"angle={args.angle!r} is not a number; give an angle in (0, 180] deg") from None
    angle = float(check_angle(angle))
    if args.method not in METHODS:
        raise ValueError(f"method={args.method!r} is not allowed; use one of {', '.join(METHODS)}")
    kwargs: dict = {"flyability": args.flyability, "search": SearchConfig(tol_m=args.tol)}
    if args.method == "grid":
        kwargs["points"] = args.points
    elif args.method == "nlopt":
        kwargs["max_evals"] = args.max_evals
    t0 = time.perf_counter()
    res = offline_optimum(angle, method=args.method, seed=args.seed, **kwargs)
    res = OfflineResult(**{**res.to_dict(), "wall_time_s": time.perf_counter() - t0})
    emit(args, res.to_dict(), format_offline(res))


def add_offline_subcommands(sub) -> None:
    p = sub.add_parser("offline", help="offline optimum fixed maneuver for one approach angle")
    p.add_argument("--angle", required=True, help="approach angle in (0, 180] deg")
    p.add_argument("--method", default="grid", help="grid (default), pso or nlopt")
    p.add_argument("--points", type=int, default=501, help="grid: magnitudes per strategy")
    p.add_argument("--max-evals", type=int, default=120, help="nlopt: evaluations per strategy")
    p.add_argument("--seed", type=int, default=0, help="pso: random seed")
    p.add_argument("--tol", type=float, default=SearchConfig().tol_m, help="r* bracket tolerance (m)")
    p.add_argument("--flyability", default="default", help="'default' classifier, 'none', or a models folder")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_offline)


