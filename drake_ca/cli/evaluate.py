"""The ``evaluate`` subcommand: the generalisation test."""

from __future__ import annotations

from drake_ca.cli.util import (
    FLYABILITY_HELP,
    add_vehicle_option,
    check_angles_subset,
    check_flyability_spec,
    check_input_file,
    check_output_dir,
    check_vehicle,
    check_workers,
    emit,
    parse_angles,
)
from drake_ca.core.config import VehicleConfig
from drake_ca.core.errors import InputError, check_int
from drake_ca.core.input_bounds import MAX_GRID_POINTS
from drake_ca.core.network_io import encounter_config_from_document, load_network
from drake_ca.evaluation.generalisation import (
    DEFAULT_POLICY,
    DEFAULT_REPORT,
    FIDELITIES,
    evaluate,
    format_evaluation,
)
from drake_ca.systems.uav import CONTROLLERS, DEFAULT_CONTROLLER


def check_evaluate_inputs(args):
    """Every option before any work: ``(angles, drake_angles, orca_angles, vehicle)``."""
    angles = parse_angles(args.angles, name="--angles")
    drake_angles = parse_angles(args.drake_angles, name="--drake-angles") if args.drake_angles else None
    orca_angles = parse_angles(args.orca_angles, name="--orca-angles") if args.orca_angles else None
    if drake_angles is not None:
        if args.fidelity == "geometric":
            raise InputError("--drake-angles needs --fidelity drake or both (geometric flies nothing in Drake)")
        check_angles_subset("--drake-angles", drake_angles, angles, "--angles")
    if orca_angles is not None and not args.orca:
        raise InputError("--orca-angles needs --orca")
    _, doc = load_network(check_input_file("--policy", args.policy, "network JSON file"))
    vehicle = check_vehicle(args)
    config = encounter_config_from_document(doc)  # the file's vehicle, unless --vehicle names another
    if not vehicle.is_default:
        config = vehicle.flyable_encounter(config, source=f"--policy {args.policy}")
    if args.orca and config.vehicle != VehicleConfig():
        which = f"--vehicle {vehicle.name}" if not vehicle.is_default else f"the vehicle {args.policy} records"
        raise InputError(f"--orca flies the paper's vehicle only (the ORCA baseline has no other); drop it for {which}")
    if args.history is not None:
        check_input_file("--history", args.history, "training history CSV")
    check_workers("--workers", args.workers)
    check_int("--grid-points", args.grid_points, 2, MAX_GRID_POINTS)
    check_output_dir("--out", args.out)
    check_flyability_spec("--flyability", args.flyability).load(config)  # the veto must fit the vehicle
    return angles, drake_angles, orca_angles, vehicle


def _cmd_evaluate(args) -> None:
    angles, drake_angles, orca_angles, vehicle = check_evaluate_inputs(args)
    payload = evaluate(policy=args.policy, angles=angles, fidelity=args.fidelity, out_dir=args.out,
                       workers=args.workers, grid_points=args.grid_points, drake_angles=drake_angles,
                       orca=args.orca, orca_angles=orca_angles, history=args.history,
                       progress=not args.no_progress and not args.json, controller=args.controller,
                       flyability=args.flyability, vehicle=vehicle)
    emit(args, payload, format_evaluation(payload))


def add_evaluate_subcommands(sub) -> None:
    p = sub.add_parser("evaluate", help="evaluate a network: r*, offline gap, Drake separation, figures")
    p.add_argument("--policy", default=str(DEFAULT_POLICY), help="network JSON file")
    p.add_argument("--angles", default="1:180", help="test angles START:STOP[:STEP] or a comma list")
    p.add_argument("--fidelity", default="both", choices=FIDELITIES, help="geometric, drake or both")
    p.add_argument("--out", default=str(DEFAULT_REPORT),
                   help=f"report folder (default {DEFAULT_REPORT}, a working folder; the committed "
                        "report is only overwritten when its folder is passed here)")
    p.add_argument("--workers", type=int, default=2, help="Drake worker processes")
    p.add_argument("--grid-points", type=int, default=501, help="offline grid magnitudes per strategy")
    p.add_argument("--drake-angles", default=None, help="simulate only these angles in Drake")
    p.add_argument("--orca", action="store_true", help="also find ORCA's required detection range")
    p.add_argument("--orca-angles", default=None, help="ORCA angles (default 10,30,60,90,120,150,180)")
    p.add_argument("--history", default=None, help="training history CSV (default: beside the policy)")
    p.add_argument("--controller", choices=CONTROLLERS, default=DEFAULT_CONTROLLER, help="tracking controller flown in Drake")
    p.add_argument("--flyability", default="default",
                   help=f"veto of the r* search, fitted for that controller: {FLYABILITY_HELP}")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    add_vehicle_option(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_evaluate)


