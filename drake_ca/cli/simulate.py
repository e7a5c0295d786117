"""The ``simulate`` and ``diagram`` subcommands: one Drake encounter, diagram pictures."""

from __future__ import annotations

import json
import math
from pathlib import Path

from drake_ca.cli.util import (
    add_vehicle_option,
    check_input_file,
    check_output_dir,
    check_output_file,
    check_vehicle,
)
from drake_ca.core.config import (
    MANEUVER_FAMILIES,
    VERTICAL_PROFILES,
    VERTICAL_ROLES,
    EncounterConfig,
    VerticalEncounterConfig,
)
from drake_ca.core.encounter import check_angle
from drake_ca.core.errors import check_int, check_range
from drake_ca.core.family import family_named, family_of
from drake_ca.core.input_bounds import MAX_DIAGRAM_DEPTH, MAX_EXTRA_SIM_TIME_S
from drake_ca.core.network_io import encounter_config_from_document, load_network
from drake_ca.core.policy import FixedManeuver, check_magnitude, strategy_code
from drake_ca.core.vertical.family import check_altitude_band
from drake_ca.core.vertical.plan import VerticalManeuverBatch
from drake_ca.sim.diagrams import write_diagrams
from drake_ca.sim.simulation import DEFAULT_LEAD_TIME_S, default_end_time, simulate
from drake_ca.systems.uav import CONTROLLERS, DEFAULT_ALTITUDE_M, DEFAULT_CONTROLLER

DEFAULT_CLI_ALTITUDE_BAND_M = 5.0
"""``--altitude-band`` of ``--family vc``: half the cruise altitude (the config's default, 10 m,
reaches the ground in Drake, where the cruise altitude is 10 m)."""
_VERTICAL_OPTIONS = (("--altitude-band", "altitude_band"), ("--push-fraction", "push_fraction"),
                     ("--return-factor", "return_factor"), ("--vertical-roles", "vertical_roles"),
                     ("--vertical-profile", "vertical_profile"))


def _cmd_diagram(args) -> int:
    check_int("--depth", args.depth, 0, MAX_DIAGRAM_DEPTH)
    check_output_dir("--out", args.out)
    for path in write_diagrams(args.out, max_depth=args.depth):
        print(path)
    return 0


def _config_from_args(args) -> EncounterConfig | None:
    """The encounter config of ``--family`` (None: the default, as without the option).

    With ``--policy FILE`` the model file's family and ``vc`` settings rule (``--family``, if
    given, must be the model's; the vertical options are refused); None for a ``sc/dc`` model.
    """
    family = getattr(args, "family", None)
    given = [option for option, name in _VERTICAL_OPTIONS if getattr(args, name, None) is not None]
    if args.policy is not None:
        if given:
            raise ValueError(f"{given[0]} is not used with --policy (the model file records its maneuver settings)")
        _, doc = load_network(check_input_file("--policy", args.policy, "network JSON file"))
        model = encounter_config_from_document(doc)
        if family is not None and family != model.maneuver_family:
            raise ValueError(f"--family {family} does not match the model file's maneuver_family "
                             f"{model.maneuver_family!r}")
        if model.maneuver_family == EncounterConfig().maneuver_family:
            return None
        family_of(model).check_altitude(model, DEFAULT_ALTITUDE_M)
        return model
    fam = None if family is None else family_named(family)
    if (fam is None or fam.config_class is EncounterConfig) and given:
        raise ValueError(f"{given[0]} is only used with --family vc")
    if fam is None:
        return None
    if fam.config_class is EncounterConfig:
        return EncounterConfig(maneuver_family=family)
    band = DEFAULT_CLI_ALTITUDE_BAND_M if args.altitude_band is None else args.altitude_band
    extra = {name: getattr(args, name) for _, name in _VERTICAL_OPTIONS[1:] if getattr(args, name) is not None}
    config = VerticalEncounterConfig(altitude_band_m=band, **extra)
    check_altitude_band(config, DEFAULT_ALTITUDE_M)
    return config


def _vehicle_config(args, config: EncounterConfig | None):
    """``config`` (None: the default family's) flown by ``--vehicle``; ``config`` itself for the
    paper's vehicle. A ``vc`` config of another vehicle keeps its band inside the cruise altitude."""
    vehicle = check_vehicle(args)
    if vehicle.is_default:
        return config
    return vehicle.encounter_config(config)


def _policy_from_args(args, config: EncounterConfig | None = None):
    fam = None if config is None else family_of(config)
    if args.policy is not None:
        if args.strategy is not None or args.magnitude is not None:
            raise ValueError("give either --policy FILE or --strategy/--magnitude, not both")
        load_network(check_input_file("--policy", args.policy, "network JSON file"))  # checked before any work
        return str(args.policy)
    if fam is not None and fam.dimensions == 3:
        if args.strategy is not None:
            raise ValueError("--strategy is not used with --family vc; give --magnitude M (m) or --policy FILE")
        if args.magnitude is None:
            raise ValueError("a policy is required: --policy FILE or --magnitude M (vertical: m, or g for step)")
        if not math.isfinite(args.magnitude):
            raise ValueError(f"magnitude={args.magnitude!r} is not finite")
        return VerticalManeuverBatch([float(args.magnitude)], config=config)
    if getattr(fam, "combined", False):
        raise ValueError("--family sc+dc takes --policy FILE (a fixed combined maneuver has two magnitudes)")
    if args.strategy is None or args.magnitude is None:
        raise ValueError("a policy is required: --policy FILE or --strategy sc|dc --magnitude X")

    code = strategy_code(args.strategy)
    if not math.isfinite(args.magnitude):
        raise ValueError(f"magnitude={args.magnitude!r} is not finite")
    check_magnitude(code, args.magnitude, EncounterConfig() if config is None else config)
    return FixedManeuver(code, float(args.magnitude))


def check_simulation_inputs(args, config: EncounterConfig | None = None) -> None:
    """Angle in (0, 180], range in (0, r_max], end time at most the encounter's default
    end (t5 + 3 s) + MAX_EXTRA_SIM_TIME_S, and writable --html / --log paths."""
    config = EncounterConfig() if config is None else config
    angle = float(check_angle(args.angle))
    check_range("--range (m)", args.range, 0.0, config.r_max_m, low_open=True)
    if args.t_end is not None:
        t_max = default_end_time(angle, args.range, config, DEFAULT_LEAD_TIME_S) + MAX_EXTRA_SIM_TIME_S
        check_range("--t-end (s)", args.t_end, 0.0, round(t_max, 3), low_open=True)
    for option, path in (("--html", args.html), ("--log", args.log)):
        if path is not None:
            check_output_file(option, path)


def _cmd_simulate(args) -> int:
    family_config = _config_from_args(args)
    config = _vehicle_config(args, family_config)
    check_simulation_inputs(args, config)
    policy = _policy_from_args(args, config)
    # a model file's config is adopted by simulate itself (with the file's input scaling), unless
    # another vehicle flies it (then the file's family and settings with that vehicle)
    adopted = config is family_config and args.policy is not None
    extra = {} if config is None or adopted else {"encounter_config": config}
    result = simulate(angle_deg=args.angle, range_m=args.range, policy=policy,
                      t_end_s=args.t_end, html=args.html, log_csv=args.log, controller=args.controller,
                      **extra)
    if args.json:
        print(json.dumps(result.summary()))
    else:
        s = result.summary()
        print(f"min separation {s['min_separation_m']:.3f} m at t = {s['t_closest_s']:.3f} s "
              f"({'COLLIDED' if s['collided'] else 'no collision'}); tracking error "
              f"a {s['max_tracking_error_m']['a']:.4f} m, b {s['max_tracking_error_m']['b']:.4f} m;"
              f" {s['sim_time_s']:.2f} s simulated in {s['wall_time_s']:.2f} s")
        if "altitude_band_m" in s:
            ex = s["max_altitude_excursion_m"]
            print(f"altitude excursion a {ex['a']:.4f} m, b {ex['b']:.4f} m (band +-{s['altitude_band_m']:g} m)")
        for key, d in s["decisions"].items():
            print(f"uav_{key}: " + ("no decision" if d is None else
                  f"t1 = {d['time_s']:.3f} s, {d['strategy']} {d['magnitude']:.3f}, "
                  f"role {d['role']:+d}, active {d['active']}"))
    return 0


def add_simulate_subcommands(subparsers) -> None:
    """Register ``simulate`` and ``diagram`` on an argparse ``subparsers`` object."""
    sim = subparsers.add_parser("simulate", help="simulate one two-UAV encounter in Drake")
    sim.add_argument("--angle", type=float, required=True, help="approach angle, deg (0, 180]")
    sim.add_argument("--range", type=float, required=True, help="detection range, m, (0, r_max = 200]")
    sim.add_argument("--policy", type=Path, default=None, help="network JSON file")
    sim.add_argument("--strategy", choices=("sc", "dc"), default=None)
    sim.add_argument("--magnitude", type=float, default=None,
                     help="dV m/s (sc) or phi deg (dc); --family vc: the climber's push, g (step) or altitude change, m (bump)")
    sim.add_argument("--family", choices=MANEUVER_FAMILIES, default=None,
                     help="maneuver family (default: the --policy model's, else sc/dc)")
    sim.add_argument("--altitude-band", type=float, default=None,
                     help=f"vc: altitude band half-width, m, (0, {DEFAULT_ALTITUDE_M:g}) "
                          f"(default {DEFAULT_CLI_ALTITUDE_BAND_M:g})")
    sim.add_argument("--push-fraction", type=float, default=None, help="vc: offset waypoint at t2 + f tau, (0, 1]")
    sim.add_argument("--return-factor", type=float, default=None, help="vc: last two segments k tau each, [1, 10]")
    sim.add_argument("--vertical-roles", choices=VERTICAL_ROLES, default=None, help="vc: reference / other UAV")
    sim.add_argument("--vertical-profile", choices=VERTICAL_PROFILES, default=None,
                     help="vc: step (the default: magnitude is the climber's push, g) or bump (magnitude in m)")
    sim.add_argument("--t-end", type=float, default=None, help="end time, s (default t5 + 3 s; at most t5 + 3 s + 60 s)")
    sim.add_argument("--html", type=Path, default=None, help="write a meshcat replay here")
    sim.add_argument("--log", type=Path, default=None, help="write logged states (CSV) here")
    sim.add_argument("--controller", choices=CONTROLLERS, default=DEFAULT_CONTROLLER, help="tracking controller")
    add_vehicle_option(sim)
    sim.add_argument("--json", action="store_true", help="print one JSON object")
    sim.set_defaults(func=_cmd_simulate, handler=_cmd_simulate)
    dia = subparsers.add_parser("diagram", help="write Graphviz pictures of the diagrams")
    dia.add_argument("--out", type=Path, default=Path("diagrams"))
    dia.add_argument("--depth", type=int, default=1, help="GetGraphvizString max_depth, 0 ... 100")
    dia.set_defaults(func=_cmd_diagram, handler=_cmd_diagram)


