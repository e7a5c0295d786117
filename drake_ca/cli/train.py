"""The ``train`` subcommand: AGENT (or the NEAT baseline) on the R_min fitness or the robust one."""

from __future__ import annotations

import json

from drake_ca.cli.util import (
    FLYABILITY_HELP,
    add_vehicle_option,
    check_flyability_spec,
    check_input_file,
    check_output_dir,
    check_scheduler_address,
    check_seed,
    check_vehicle,
    check_workers,
    emit,
)
from drake_ca.core.errors import InputError, check_int
from drake_ca.core.input_bounds import MAX_GENERATIONS, MAX_POPULATION
from drake_ca.learning.agent_config import (
    load_agent_config,
    load_sensor_model,
)
from drake_ca.learning.neat_baseline import train_neat
from drake_ca.learning.training import DEFAULT_AGENT_TOML, make_fitness, train, training_encounter


def check_train_inputs(args):
    """Every option, the TOML config, the vehicle, the flyability models and --out, before any
    work; returns the ``--vehicle`` choice."""
    if args.population is not None:
        check_int("--population", args.population, 2, MAX_POPULATION)
    if args.generations is not None:
        check_int("--generations", args.generations, 1, MAX_GENERATIONS)
    check_seed("--seed", args.seed)
    check_workers("--workers", args.workers)
    if args.dask_local is not None:
        check_workers("--dask-local", args.dask_local)
    check_scheduler_address("--dask-scheduler", args.dask_scheduler)
    vehicle = check_vehicle(args)
    if args.baseline == "neat-python":
        for option, given in (("--config", args.config != str(DEFAULT_AGENT_TOML)), ("--resume", args.resume),
                              ("--vehicle", not vehicle.is_default),
                              ("--dask-local", args.dask_local is not None),
                              ("--dask-scheduler", args.dask_scheduler is not None)):
            if given:
                raise InputError(f"{option} is not supported with --baseline neat-python (it reads "
                                 "training/neat.cfg and always starts fresh); drop it or use --baseline agent")
    else:
        check_input_file("--config", args.config, "AGENT TOML file")
        config = load_agent_config(args.config, population=args.population, generations=args.generations,
                                   seed=args.seed)
        sensor = load_sensor_model(args.config)
        if sensor is not None and config.objective != "r_req":
            raise InputError(f"{args.config}: [sensor] is the robust objective's distribution; it needs "
                             f"objective = \"r_req\" (this config has {config.objective!r})")
        encounter = training_encounter(args.config, vehicle)
        make_fitness(config, encounter, sensor=sensor)  # the objective's own checks
    check_output_dir("--out", args.out)
    spec = check_flyability_spec("--flyability", args.flyability, load=vehicle.is_default)
    if args.baseline != "neat-python":  # the veto must cover the config's maneuver family and vehicle
        spec.load(encounter)
    return vehicle


def _cmd_train(args) -> None:
    vehicle = check_train_inputs(args)
    if args.baseline == "neat-python":
        summary = train_neat(
            out_dir=args.out, seed=args.seed, population=args.population, generations=args.generations,
            flyability=args.flyability, workers=args.workers,
        )
    else:
        summary = train(
            config_path=args.config,
            out_dir=args.out,
            seed=args.seed,
            population=args.population,
            generations=args.generations,
            workers=args.workers,
            dask_local=args.dask_local,
            dask_scheduler=args.dask_scheduler,
            resume=args.resume,
            flyability=args.flyability,
            progress=not args.no_progress,
            vehicle=vehicle,
        )
    text = json.dumps(summary, indent=1)
    emit(args, summary, text)


def add_train_subcommands(sub) -> None:
    p = sub.add_parser("train", help="evolve the avoidance network with AGENT")
    p.add_argument("--config", default=str(DEFAULT_AGENT_TOML), help="AGENT TOML config")
    p.add_argument("--population", type=int, help="override the config's population")
    p.add_argument("--generations", type=int, help="override the config's generations")
    p.add_argument("--seed", type=int, help="override the config's seed")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--workers", type=int, default=1, help="local worker processes")
    group.add_argument("--dask-local", type=int, help="start a local Dask cluster of K workers")
    group.add_argument("--dask-scheduler", help="address of a running Dask scheduler")
    p.add_argument("--out", default="training/runs/latest", help="output folder")
    p.add_argument("--resume", action="store_true", help="continue from the last checkpoint in --out")
    p.add_argument("--flyability", default="default", help=f"veto of the r* search: {FLYABILITY_HELP}")
    p.add_argument("--baseline", choices=["agent", "neat-python"], default="agent", help="learning method")
    add_vehicle_option(p)
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_train)
