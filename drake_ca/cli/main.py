"""The ``drake-ca`` command-line tool.

Every subcommand that computes something takes ``--json`` and then prints exactly one JSON
object on stdout. Bad input prints one line to stderr and exits with status 2.

Exit statuses (docs/cli.md): 0 success; 2 bad input -- a usage error, or an input error
(ValueError, OSError, MemoryError, RecursionError) printed as one line that names the
setting and its allowed range; 1 an internal error (any other exception, a bug): one line
with the exception type, and the full traceback when ``DRAKE_CA_TRACEBACK=1``; 130 Ctrl-C.
"""

from __future__ import annotations

import argparse
import os
import sys

from drake_ca.cli import commands
from drake_ca.cli.util import (
    FLYABILITY_HELP,
    add_vehicle_option,
    check_flyability_spec,
    check_tolerance,
    check_vehicle,
    describe_error,
    emit,
    parse_angles,
)
from drake_ca.core.config import EncounterConfig
from drake_ca.core.detection import SearchConfig, detection_ranges
from drake_ca.core.policy import FixedManeuver, check_magnitude, strategy_code


def range_rows(angles, strategy: int, magnitude: float, *, config: EncounterConfig, search: SearchConfig, flyability=None):
    """Rows of the ``range`` table for one fixed maneuver."""
    res = detection_ranges(FixedManeuver(strategy, magnitude), angles, config=config, search=search, flyability=flyability)
    name = "dc" if strategy == 1 else "sc"
    return [
        {
            "angle_deg": float(res.angles_deg[i]),
            "strategy": name,
            "magnitude": float(magnitude),
            "r_star_m": float(res.r_star_m[0, i]),
            "iterations": int(res.iterations[0, i]),
            "d_min_m": float(res.d_min_m[0, i]),
            "peak_accel_m_s2": float(res.peak_accel_m_s2[0, i]),
            "feasible": bool(res.feasible[0, i]),
        }
        for i in range(res.angles_deg.size)
    ]


def format_range_table(rows) -> str:
    lines = [f"{'angle':>7} {'strategy':>8} {'mag':>6} {'r*_m':>9} {'iters':>5} {'d_min_m':>8} {'peak_acc':>9}"]
    for r in rows:
        lines.append(
            f"{r['angle_deg']:7.1f} {r['strategy']:>8} {r['magnitude']:6.2f} {r['r_star_m']:9.3f} "
            f"{r['iterations']:5d} {r['d_min_m']:8.4f} {r['peak_accel_m_s2']:9.3f}"
        )
    return "\n".join(lines)


def _cmd_range(args) -> None:
    vehicle = check_vehicle(args)
    config = vehicle.encounter_config(EncounterConfig(timing=args.timing))
    strategy = strategy_code(args.strategy)
    check_magnitude(strategy, args.magnitude, config)
    search = SearchConfig(tol_m=check_tolerance("tol", args.tol, config))
    if (args.angle is None) == (args.angles is None):
        raise ValueError("give exactly one of --angle DEG or --angles SPEC")
    angles = parse_angles(args.angles, name="--angles") if args.angles is not None else parse_angles(
        repr(args.angle), name="--angle")
    flyability = check_flyability_spec("--flyability", args.flyability).load(
        None if vehicle.is_default else config)
    rows = range_rows(angles, strategy, args.magnitude, config=config, search=search, flyability=flyability)
    payload = rows[0] if args.angle is not None else {"rows": rows}
    emit(args, payload, format_range_table(rows))


def _add_range(sub) -> None:
    p = sub.add_parser("range", help="detection range r* of a fixed maneuver (geometric model)")
    p.add_argument("--angle", type=float, help="approach angle in (0, 180] deg")
    p.add_argument("--angles", help="angle spec START:STOP[:STEP] or a comma list")
    p.add_argument("--strategy", required=True, help="sc or dc")
    p.add_argument("--magnitude", type=float, required=True,
                   help="dV in m/s (sc, up to the vehicle's speed headroom, 5 for the paper's) or phi in deg (dc)")
    p.add_argument("--tol", type=float, default=SearchConfig().tol_m,
                   help="bracket tolerance (m), in [1e-6, 0.1 d_col] (0.142 for the paper's vehicle)")
    add_vehicle_option(p)
    p.add_argument("--timing", default="default", choices=["default", "paper"], help="t3 rule")
    p.add_argument("--flyability", default="none", help=f"veto of unflyable maneuvers (default none): {FLYABILITY_HELP}")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_range)


def _registrars():
    """Subcommand registrars: ours first, then each module's ``add_*_subcommands``."""

    return [_add_range, *commands.REGISTRARS]


class OneLineErrorParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr and exit status 2."""

    def error(self, message):
        # an argument may hold a newline or another line break: escape it, so the error stays one line
        message = "".join(c if c.isprintable() else repr(c)[1:-1] for c in message)
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineErrorParser(prog="drake-ca", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for register in _registrars():
        register(sub)
    return parser


INPUT_ERRORS = (ValueError, OSError, MemoryError, RecursionError)
"""Exceptions that mean bad input (or an unusable file system): one line, exit status 2.
ValueError covers InputError, JSON, TOML and Unicode decoding errors and model-file checks;
OSError covers missing, unreadable and unwritable paths."""


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        args.func(args)
    except KeyboardInterrupt:
        print("drake-ca: interrupted", file=sys.stderr)
        return 130
    except INPUT_ERRORS as exc:
        print(f"drake-ca {args.command}: error: {describe_error(exc)}", file=sys.stderr)
        return 2
    except Exception as exc:
        if os.environ.get("DRAKE_CA_TRACEBACK") == "1":
            raise
        print(f"drake-ca {args.command}: internal error ({type(exc).__name__}): {describe_error(exc)}"
              " -- a bug; DRAKE_CA_TRACEBACK=1 shows the traceback", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
