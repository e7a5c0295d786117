"""The ``simulate`` and ``diagram`` subcommands: one Drake encounter, diagram pictures."""

from __future__ import annotations

import json
import math
from pathlib import Path

from drake_ca.core.config import EncounterConfig
from drake_ca.core.policy import FixedManeuver, check_magnitude, strategy_code
from drake_ca.sim.diagrams import write_diagrams
from drake_ca.sim.simulation import simulate
from drake_ca.systems.uav import CONTROLLERS, DEFAULT_CONTROLLER


def _cmd_diagram(args) -> int:
    for path in write_diagrams(args.out, max_depth=args.depth):
        print(path)
    return 0


def _policy_from_args(args):
    if args.policy is not None:
        if args.strategy is not None or args.magnitude is not None:
            raise ValueError("give either --policy FILE or --strategy/--magnitude, not both")
        return str(args.policy)
    if args.strategy is None or args.magnitude is None:
        raise ValueError("a policy is required: --policy FILE or --strategy sc|dc --magnitude X")

    code = strategy_code(args.strategy)
    if not math.isfinite(args.magnitude):
        raise ValueError(f"magnitude={args.magnitude!r} is not finite")
    check_magnitude(code, args.magnitude, EncounterConfig())
    return FixedManeuver(code, float(args.magnitude))


def _cmd_simulate(args) -> int:

    result = simulate(angle_deg=args.angle, range_m=args.range, policy=_policy_from_args(args),
                      t_end_s=args.t_end, html=args.html, log_csv=args.log, controller=args.controller)
    if args.json:
        print(json.dumps(result.summary()))
    else:
        s = result.summary()
        print(f"min separation {s['min_separation_m']:.3f} m at t = {s['t_closest_s']:.3f} s "
              f"({'COLLIDED' if s['collided'] else 'no collision'}); tracking error "
              f"a {s['max_tracking_error_m']['a']:.4f} m, b {s['max_tracking_error_m']['b']:.4f} m;"
              f" {s['sim_time_s']:.2f} s simulated in {s['wall_time_s']:.2f} s")
        for key, d in s["decisions"].items():
            print(f"uav_{key}: " + ("no decision" if d is None else
                  f"t1 = {d['time_s']:.3f} s, {d['strategy']} {d['magnitude']:.3f}, "
                  f"role {d['role']:+d}, active {d['active']}"))
    return 0


def add_simulate_subcommands(subparsers) -> None:
    """Register ``simulate`` and ``diagram`` on an argparse ``subparsers`` object."""
    sim = subparsers.add_parser("simulate", help="simulate one two-UAV encounter in Drake")
    sim.add_argument("--angle", type=float, required=True, help="approach angle, deg (0, 180]")
    sim.add_argument("--range", type=float, required=True, help="detection range, m")
    sim.add_argument("--policy", type=Path, default=None, help="network JSON file")
    sim.add_argument("--strategy", choices=("sc", "dc"), default=None)
    sim.add_argument("--magnitude", type=float, default=None, help="dV m/s (sc) or phi deg (dc)")
    sim.add_argument("--t-end", type=float, default=None, help="end time, s (default t5 + 3 s)")
    sim.add_argument("--html", type=Path, default=None, help="write a meshcat replay here")
    sim.add_argument("--log", type=Path, default=None, help="write logged states (CSV) here")
    sim.add_argument("--controller", choices=CONTROLLERS, default=DEFAULT_CONTROLLER, help="tracking controller")
    sim.add_argument("--json", action="store_true", help="print one JSON object")
    sim.set_defaults(func=_cmd_simulate, handler=_cmd_simulate)
    dia = subparsers.add_parser("diagram", help="write Graphviz pictures of the diagrams")
    dia.add_argument("--out", type=Path, default=Path("diagrams"))
    dia.add_argument("--depth", type=int, default=1, help="GetGraphvizString max_depth")
    dia.set_defaults(func=_cmd_diagram, handler=_cmd_diagram)


