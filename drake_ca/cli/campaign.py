"""The ``campaign`` subcommand: Monte Carlo encounter campaigns on Dask, and their report.

A config with a ``[traffic_campaign]`` table is a traffic campaign (random traffic flights,
:mod:`drake_ca.evaluation.campaign.traffic`), run and reported by the same two commands.

``drake-ca campaign [run] --config FILE [--samples N] [--workers K | --dask-local K |
--dask-scheduler ADDR] --out DIR [--resume] [--json]`` and ``drake-ca campaign report DIR
[--report-dir DIR] [--json]`` (docs/campaign.md).
"""

from __future__ import annotations

from drake_ca.cli.util import emit


def _cmd_run(args) -> None:
    from drake_ca.evaluation.campaign.config import load_campaign_config
    from drake_ca.evaluation.campaign.runner import run_campaign
    from drake_ca.evaluation.campaign.traffic import run_traffic_campaign
    from drake_ca.evaluation.campaign.traffic_config import is_traffic_config, load_traffic_config

    if args.config is None or args.out is None:
        raise ValueError("campaign needs --config FILE and --out DIR (or: campaign report DIR)")
    traffic = is_traffic_config(args.config)
    load, run, unit = ((load_traffic_config, run_traffic_campaign, "flights") if traffic
                       else (load_campaign_config, run_campaign, "encounters"))
    config = load(args.config)  # validated before any work
    summary = run(config, args.out, samples=args.samples, workers=args.workers, dask_local=args.dask_local,
                  dask_scheduler=args.dask_scheduler, resume=args.resume, progress=not args.json)
    text = (f"{summary[unit]} {unit} in {summary['wall_time_s']:.1f} s "
            f"({summary[unit + '_per_s'] or 0:.2f}/s) -> {summary['out']}")
    emit(args, summary, text)


def _is_traffic_folder(folder) -> bool:
    import json
    from pathlib import Path

    meta = Path(folder) / "campaign.json"
    try:
        return meta.is_file() and json.loads(meta.read_text()).get("kind") == "traffic"
    except (OSError, ValueError):
        return False


def _cmd_report(args) -> None:
    from drake_ca.evaluation.campaign.report import write_report
    from drake_ca.evaluation.campaign.traffic_report import write_traffic_report

    writer = write_traffic_report if _is_traffic_folder(args.dir) else write_report
    summary = writer(args.dir, report_dir=args.report_dir)
    emit(args, summary, f"report: {summary['markdown']} ({len(summary['figures'])} figures)")


def _run_arguments(p) -> None:
    p.add_argument("--config", help="campaign TOML file")
    p.add_argument("--samples", type=int, default=None, help="encounters per case (overrides the file)")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--workers", type=int, default=None, help="worker processes of a Dask LocalCluster")
    group.add_argument("--dask-local", type=int, default=None, help="same: a LocalCluster of K workers")
    group.add_argument("--dask-scheduler", default=None, help="address of a running Dask scheduler")
    p.add_argument("--out", help="output folder (Parquet results, campaign.json)")
    p.add_argument("--resume", action="store_true", help="skip the samples already written in --out")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def add_campaign_subcommands(sub) -> None:
    p = sub.add_parser("campaign", help="Monte Carlo encounter campaign (Dask) and its report")
    _run_arguments(p)
    p.set_defaults(func=_cmd_run)
    csub = p.add_subparsers(dest="campaign_command")
    run = csub.add_parser("run", help="run or resume a campaign")
    _run_arguments(run)
    run.set_defaults(func=_cmd_run)
    rep = csub.add_parser("report", help="metrics, figures and report of a campaign folder")
    rep.add_argument("dir", help="campaign output folder")
    rep.add_argument("--report-dir", default=None, help="write the report here (default: DIR)")
    rep.add_argument("--json", action="store_true", help="print one JSON object")
    rep.set_defaults(func=_cmd_report)
