"""The ``demo`` subcommand: the main job on the committed defaults."""

from __future__ import annotations

from drake_ca.cli.util import check_input_file, check_output_dir, check_seed, emit
from drake_ca.core.network_io import load_network
from drake_ca.evaluation.demo import format_demo, run_demo


def _cmd_demo(args) -> None:
    check_output_dir("--out", args.out)
    check_seed("--seed", args.seed)
    if args.policy is not None:
        load_network(check_input_file("--policy", args.policy, "network JSON file"))
    payload = run_demo(args.out, seed=args.seed, policy=args.policy)
    emit(args, payload, format_demo(payload))


def add_demo_subcommands(sub) -> None:
    p = sub.add_parser("demo", help="the main job on the committed defaults")
    p.add_argument("--out", default="drake-ca-demo", help="output folder")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    p.add_argument("--policy", default=None, help="network JSON (default training/models/agent_best.json)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_demo)


