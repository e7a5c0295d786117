"""The ``required-range`` subcommand: R_req of a vertical-family network, optionally recorded in it."""

from __future__ import annotations

import time

from drake_ca.cli.util import (
    add_vehicle_option,
    check_input_file,
    check_seed,
    check_vehicle,
    emit,
    parse_angles,
)
from drake_ca.core.errors import check_int, check_number
from drake_ca.core.required_range import SensorModel
from drake_ca.core.sensing import BOUNDS
from drake_ca.evaluation.generalisation import DEFAULT_POLICY
from drake_ca.evaluation.required_range import model_required_range, protocol_required_range


def _cmd_protocol(args, path) -> None:
    """``--protocol hedge``: the hedge's any-peer tables (closed form), one per coordination source."""
    angles = None if args.angles is None else parse_angles(args.angles)
    t0 = time.perf_counter()
    res = protocol_required_range(path, angles_deg=angles, write=args.write)
    tables = res["tables"]
    payload = {**res, "tables": {k: v.as_dict() for k, v in tables.items()}, "policy": str(path),
               "written": bool(args.write), "wall_time_s": time.perf_counter() - t0}
    first = next(iter(tables.values()))
    lines = [f"{'angle':>6} " + " ".join(f"{k + ' R_req_m':>22}" for k in tables)]
    lines += [f"{a:6.1f} " + " ".join(f"{float(t.r_req_nominal_m[i]):22.3f}" for t in tables.values())
              for i, a in enumerate(first.angles_deg)]
    emit(args, payload, "\n".join(lines))


def _cmd_required_range(args) -> None:
    path = check_input_file("--policy", args.policy, "network JSON file")
    vehicle = check_vehicle(args)
    if args.protocol == "hedge":
        if not vehicle.is_default:
            raise ValueError("--protocol hedge is the paper's vehicle's closed form; --vehicle is not used with it")
        _cmd_protocol(args, path)
        return
    sensor = SensorModel(position_noise_std_m=check_number("--position-noise", args.position_noise,
                                                           *BOUNDS["position_noise_std_m"]),
                         velocity_noise_std_m_s=check_number("--velocity-noise", args.velocity_noise,
                                                             *BOUNDS["velocity_noise_std_m_s"]),
                         latency_s=check_number("--latency", args.latency, *BOUNDS["latency_s"]),
                         draws=check_int("--draws", args.draws, 1, 100_000), seed=check_seed("--seed", args.seed))
    angles = None if args.angles is None else parse_angles(args.angles)
    t0 = time.perf_counter()
    res = model_required_range(path, sensor=sensor, angles_deg=angles, write=args.write,
                               progress=not args.json and not args.no_progress, vehicle=vehicle)
    payload = {**res.as_dict(), "policy": str(path), "written": bool(args.write),
               "wall_time_s": time.perf_counter() - t0}
    lines = [f"{'angle':>6} {'R_req_m':>8} {'time_to_go_s':>12} {'excluded':>10}"]
    lines += [f"{a:6.1f} {r:8.3f} {t:12.4f} {int(n):10d}" for a, r, t, n in
              zip(res.angles_deg, res.r_req_nominal_m, res.time_to_go_s, res.excluded, strict=True)]
    emit(args, payload, "\n".join(lines))


def add_required_range_subcommands(sub) -> None:
    p = sub.add_parser("required-range",
                       help="R_req: the range at which a vertical-family model is safe on its encounter distribution")
    p.add_argument("--policy", default=str(DEFAULT_POLICY), help="vertical-family network JSON file")
    p.add_argument("--angles", default=None, help="angle spec START:STOP[:STEP] or a comma list (default 1,2,3,5..180)")
    p.add_argument("--draws", type=int, default=SensorModel().draws, help="draws per angle, 1 ... 100000")
    p.add_argument("--seed", type=int, default=0, help="seed of the draws")
    p.add_argument("--position-noise", type=float, default=SensorModel().position_noise_std_m,
                   help="peer position error std (m), {:g} ... {:g}".format(*BOUNDS["position_noise_std_m"]))
    p.add_argument("--velocity-noise", type=float, default=SensorModel().velocity_noise_std_m_s,
                   help="peer velocity error std (m/s), {:g} ... {:g}".format(*BOUNDS["velocity_noise_std_m_s"]))
    p.add_argument("--latency", type=float, default=SensorModel().latency_s, help="sensor latency (s), {:g} ... {:g}".format(*BOUNDS["latency_s"]))
    p.add_argument("--protocol", choices=("split", "hedge"), default="split",
                   help="split: the table against a cooperating twin (Monte Carlo draws); hedge: the hedge "
                        "protocol's any-peer tables, one per coordination source (closed form, docs/protocol.md)")
    p.add_argument("--write", action="store_true",
                   help="record the result in the network file (temp file, rename; the vehicle the file records only)")
    add_vehicle_option(p)
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_required_range)
