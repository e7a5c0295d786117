"""The ``traffic`` subcommand: one traffic scenario of n UAVs flown in Drake (docs/traffic.md)."""

from __future__ import annotations

from drake_ca.cli.util import check_input_file, check_output_file, check_seed, emit
from drake_ca.core.errors import InputError, check_choice, check_number, check_range
from drake_ca.core.estimation import ESTIMATORS
from drake_ca.core.family import family_of
from drake_ca.core.sensing import BOUNDS, SensorConfig
from drake_ca.core.traffic import MAX_UAVS, SCENARIOS
from drake_ca.evaluation.campaign.traffic import case_pipeline
from drake_ca.evaluation.generalisation import load_policy
from drake_ca.evaluation.required_range import load_required_range
from drake_ca.evaluation.traffic import (
    DEFAULT_DENSITY_PER_KM2,
    DEFAULT_FLIGHT_TIME_S,
    DEFAULT_RADIUS_M,
    DEFAULT_SPACING_M,
    fly_traffic,
    make_scenario,
)

DRIVERS = {"model": "decision", "orca": "orca"}
"""``--driver`` -> the world builder's driver."""


def format_traffic(summary: dict) -> str:
    """The human-readable lines of one flown scenario."""
    s = summary
    lines = [f"{s['scenario']} with {s['uavs']} UAVs, {s['driver']} at {s['detection_range_m']:.2f} m "
             f"({s['controller']}): {s['collision_count']} collisions of {s['conflict_pairs']} conflict pairs, "
             f"min separation {s['min_separation_m']:.3f} m",
             f"maneuvers {s['maneuvers']}, highest climb {s['max_climb_m']:.2f} m, deepest descent "
             f"{s['max_descent_m']:.2f} m, "
             f"mean extra path {s['extra_path_m']:.2f} m, {s['realtime_factor']:.1f}x real time"]
    if s["driver"] == "decision":
        r, c, k = s["roles"], s["conflict_pairs_by_decision"], s["collisions_by_decision"]
        lines.append(f"protocol {s['protocol']} ({s['redecisions']} decisions taken again); "
                     f"roles: {r['climb']} climb, {r['descend']} descend, {r['level']} level; conflict pairs "
                     f"(collisions) decided mutually {c['mutual']} ({k['mutual']}), one-sided {c['one-sided']} "
                     f"({k['one-sided']}), by neither {c['unaddressed']} ({k['unaddressed']})")
    for pair in s["collisions"][:10]:
        lines.append(f"  collision {pair[0]}-{pair[1]}")
    if len(s["collisions"]) > 10:
        lines.append(f"  ... and {len(s['collisions']) - 10} more")
    return "\n".join(lines)


def traffic_sensor(args, seed: int) -> SensorConfig | None:
    """Every model UAV's sensor from ``--position-noise``, ``--velocity-noise`` and ``--latency``
    (None: perfect), its noise drawn from ``seed`` (UAV i's from ``seed + i``); checks ``--estimator``."""
    check_choice("--estimator", args.estimator, ESTIMATORS)
    values = {k: check_number(f"--{a.replace('_', '-')}", getattr(args, a), *BOUNDS[k])
              for k, a in (("position_noise_std_m", "position_noise"), ("velocity_noise_std_m_s", "velocity_noise"),
                           ("latency_s", "latency"))}
    sensor = SensorConfig(**values, seed=seed)
    if sensor.perfect:
        return None
    if args.driver != "model":
        raise InputError(f"--position-noise, --velocity-noise and --latency are allowed with --driver model only "
                         f"(ORCA senses exactly), not --driver {args.driver}")
    return sensor


def _cmd_traffic(args) -> None:
    # every check before the flight: the options, the model file, the scenario, the output
    if not isinstance(args.uavs, int) or not 2 <= args.uavs <= MAX_UAVS:
        raise InputError(f"--uavs={args.uavs!r} is outside the allowed range [2, {MAX_UAVS}]")
    seed = check_seed("--seed", args.seed) or 0
    if args.driver not in DRIVERS:
        raise InputError(f"--driver={args.driver!r} is not allowed; use model or orca")
    if args.policy is not None:
        check_input_file("--policy", args.policy, "network JSON file")
    protocol_flag = "--levels" if args.levels else "--hedge" if args.hedge else None
    if args.levels and args.hedge:
        raise InputError("--levels and --hedge are not allowed together; give one protocol")
    if protocol_flag and args.driver != "model":
        raise InputError(f"{protocol_flag} is allowed with --driver model only, not --driver {args.driver}")
    sensor = traffic_sensor(args, seed)
    batch, _, _, config, path = load_policy(args.policy)
    if protocol_flag and family_of(config).dimensions != 3:
        raise InputError(f"{protocol_flag} needs a vertical model; the model file's family is {config.maneuver_family!r}")
    if args.range is not None:
        check_range("--range (detection range, m)", args.range, 0.0, config.r_max_m, low_open=True)
        detection_range = float(args.range)
    else:
        peers = "any" if args.hedge else "cooperative"
        table = load_required_range(path, peers=peers)
        if table is None:
            what = "any-peer R_req table (the hedge's)" if args.hedge else "R_req table"
            raise InputError(f"--range is required: the model file {str(path)!r} records no {what}")
        detection_range = float(max(table.r_req_nominal_m))
    scenario = make_scenario(args.scenario, args.uavs, config=config, seed=seed, radius_m=args.radius,
                             spacing_m=args.spacing, angle_deg=args.angle, density_per_km2=args.density,
                             flight_time_s=args.flight_time)
    if args.html is not None:
        check_output_file("--html", args.html)
    if args.png is not None:
        check_output_file("--png", args.png)
    protocol, monitor = case_pipeline("levels" if args.levels else "hedge_traffic" if args.hedge else "decide-once")
    result = fly_traffic(scenario, driver=DRIVERS[args.driver], policy=batch, config=config,
                         detection_range_m=detection_range, html=args.html, progress=not args.no_progress,
                         protocol=protocol, monitor=monitor, sensor=sensor, estimator=args.estimator)
    summary = result.summary() | ({"html": str(args.html)} if args.html else {}) | {
        "sensor": {"position_noise_std_m": args.position_noise, "velocity_noise_std_m_s": args.velocity_noise,
                   "latency_s": args.latency, "estimator": args.estimator, "seed": seed}}
    if args.png is not None:
        from drake_ca.evaluation.traffic_figure import plot_traffic

        summary["png"] = plot_traffic(result, args.png)
    emit(args, summary, format_traffic(summary))


def add_traffic_subcommands(sub) -> None:
    p = sub.add_parser("traffic", help="n UAVs in one Drake world: circle, streams or random traffic")
    p.add_argument("--scenario", required=True, help=f"one of {', '.join(SCENARIOS)}")
    p.add_argument("--uavs", type=int, required=True, help=f"number of UAVs, 2 ... {MAX_UAVS}")
    p.add_argument("--driver", default="model", help="model (each UAV's pipeline, the committed model) or orca")
    p.add_argument("--policy", default=None, help="network file (default: the committed model)")
    p.add_argument("--range", type=float, default=None,
                   help="detection range / ORCA neighbour distance, m (default: the model's largest R_req)")
    p.add_argument("--seed", type=int, default=None, help="random: the placement seed (default 0)")
    p.add_argument("--radius", type=float, default=DEFAULT_RADIUS_M, help="circle: radius, m")
    p.add_argument("--spacing", type=float, default=DEFAULT_SPACING_M, help="streams: along-track spacing, m (>= d_col)")
    p.add_argument("--angle", type=float, default=90.0, help="streams: crossing angle, deg, (0, 180]")
    p.add_argument("--density", type=float, default=DEFAULT_DENSITY_PER_KM2, help="random: UAVs per km^2")
    p.add_argument("--flight-time", type=float, default=DEFAULT_FLIGHT_TIME_S, help="random: each flight, s")
    p.add_argument("--levels", action="store_true",
                   help="model: ordered altitude levels for 3+ UAVs in conflict, and re-deciding (docs/traffic.md)")
    p.add_argument("--hedge", action="store_true",
                   help="model: the hedge protocol with the threats after the first, at the any-peer R_req "
                        "(docs/traffic.md, 'A second threat')")
    p.add_argument("--position-noise", type=float, default=0.0, help="model: every UAV's sensor, position error std "
                   "per axis (m), {:g} ... {:g} (default 0: perfect sensing)".format(*BOUNDS["position_noise_std_m"]))
    p.add_argument("--velocity-noise", type=float, default=0.0, help="model: velocity error std per axis (m/s), "
                   "{:g} ... {:g}".format(*BOUNDS["velocity_noise_std_m_s"]))
    p.add_argument("--latency", type=float, default=0.0, help="model: sensor latency (s), {:g} ... {:g}".format(*BOUNDS["latency_s"]))
    p.add_argument("--estimator", default="none", help=f"model: the track estimator, one of {', '.join(ESTIMATORS)}")
    p.add_argument("--html", default=None, help="write a meshcat replay of all UAVs here")
    p.add_argument("--png", default=None, help="write a picture of the flight here (top view and altitudes)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_traffic)
