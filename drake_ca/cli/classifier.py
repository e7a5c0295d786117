"""The ``classifier`` subcommands: generate samples, fit, predict, plot."""

from __future__ import annotations

import argparse
import json
import time

from drake_ca.cli.util import (
    check_input_dir,
    check_models_folder,
    check_output_dir,
    check_output_file,
    check_scheduler_address,
    check_seed,
    check_workers,
)
from drake_ca.core.errors import InputError, check_finite, check_int, check_range
from drake_ca.core.input_bounds import MAX_SAMPLES
from drake_ca.flyability.classifier import DEFAULT_FIGURE, plot_boundary
from drake_ca.flyability.fit import (
    DEFAULT_FIT_DIR,
    fit,
    metrics_table,
)
from drake_ca.flyability.predict import STRATEGY_CODES, extrapolated, sampled_domain
from drake_ca.flyability.samples import (
    DEFAULT_DATA_DIR,
    DEFAULT_SAMPLES,
    DEFAULT_WORKERS,
    check_strategy,
    default_csv_path,
    generate,
)
from drake_ca.systems.uav import CONTROLLERS, DEFAULT_CONTROLLER


def _check_generate(args) -> None:
    check_strategy(args.strategy, allow_both=True)
    check_int("--samples", args.samples, 1, MAX_SAMPLES)
    if args.workers is not None:
        check_workers("--workers", args.workers)
    check_seed("--seed", args.seed)
    check_scheduler_address("--dask-scheduler", args.dask_scheduler)
    if args.out is not None:
        if str(args.out).endswith(".csv"):
            check_output_file("--out", args.out)
        else:
            check_output_dir("--out", args.out)


def _cmd_generate(args) -> int:
    _check_generate(args)
    executor, client = None, None
    if args.dask_scheduler:
        from distributed import Client

        client = Client(args.dask_scheduler)
        executor = client.get_executor()
    try:
        t0 = time.perf_counter()
        results = generate(args.strategy, args.samples, seed=args.seed, workers=args.workers,
                           executor=executor, out=args.out, progress=not args.no_progress,
                           sampling=args.sampling, controller=args.controller)
        wall = time.perf_counter() - t0
    finally:
        if client is not None:
            client.close()
    for name, rows in results.items():
        n_bad = sum(r["label"] for r in rows)
        print(f"{name}: {len(rows)} samples, {n_bad} unflyable -> "
              f"{default_csv_path(name, args.out, args.sampling)}")
    print(f"wall time {wall:.1f} s")
    return 0


def _cmd_fit(args) -> int:
    check_input_dir("--data", args.data, "samples folder")
    check_output_dir("--out", args.out)
    check_seed("--seed", args.seed)
    metrics = fit(args.data, args.out, seed=args.seed, progress=not args.json)
    if args.json:
        print(json.dumps(metrics, indent=2))
        return 0
    print(metrics_table(metrics))
    return 0




def _check_domain(args) -> bool:
    """Refuse (V1, tau) outside the sampled domain unless --extrapolate; True if outside."""
    dom = sampled_domain()
    for option, name, value, key in (("--speed", "v1_m_s", args.speed, "v1_m_s"),
                                      ("--tau", "tau_s", args.tau, "tau_s")):
        lo, hi = dom[key]
        check_finite(f"{name} ({option})", value)
        if not lo <= value <= hi and not args.extrapolate:
            raise InputError(f"{name} ({option})={value:g} is outside the sampled domain [{lo:g}, {hi:g}] "
                             "the classifier was fitted on; pass --extrapolate to answer anyway (flagged)")
    return bool(extrapolated(args.speed, args.tau))


def _cmd_predict(args) -> int:
    strategy = check_strategy(args.strategy)
    if strategy == "dc" and args.role not in (None, 0):
        raise InputError(f"--role={args.role} is not allowed for DC (it has no role); omit it or give 0")
    if strategy == "sc" and args.role not in (None, 1, -1):
        raise InputError(f"--role={args.role} is not allowed for SC; use +1 (speeds up first) or -1 (slows first)")
    role = args.role if args.role is not None else (1 if strategy == "sc" else 0)
    is_extrapolated = _check_domain(args)
    fm = check_models_folder("--models", args.models or "classifier").load()
    code = STRATEGY_CODES[strategy]
    flyable = bool(fm(code, args.speed, args.magnitude, args.tau, role))
    score = float(fm.score(code, args.speed, args.magnitude, args.tau, role))
    meta = fm.models[strategy].meta
    record = {"strategy": strategy, "v1_m_s": args.speed, "magnitude": args.magnitude,
              "tau_s": args.tau, "role": role, "label": int(not flyable),
              "prediction": "flyable" if flyable else "unflyable", "score": score,
              "score_meaning": "> 0 predicts unflyable", "model": meta["model"],
              "features": meta["features"], "extrapolated": is_extrapolated}
    if args.json:
        print(json.dumps(record))
    else:
        print(f"{record['prediction']} (label {record['label']}), score {score:+.4g} "
              f"(> 0 = unflyable; {meta['model']} on {meta['features']} features)"
              + ("; EXTRAPOLATED outside the sampled domain" if is_extrapolated else ""))
    return 0


def _cmd_plot(args) -> int:
    check_input_dir("--data", args.data, "samples folder")
    models = check_models_folder("--models", args.models)
    check_output_file("--out", args.out)
    lo, hi = sampled_domain()["v1_m_s"]
    check_range("--speed (m/s, the sampled domain)", args.speed, lo, hi)
    print(plot_boundary(args.data, models.models_dir, args.out, speed_m_s=args.speed))
    return 0


def add_classifier_subcommands(subparsers) -> argparse.ArgumentParser:
    """Register ``classifier {generate,fit,predict,plot}``; each sets ``func(args) -> int``.

    Handlers raise ValueError (value and allowed range named) on bad input; the caller
    prints it and exits 2.
    """
    p = subparsers.add_parser("classifier", help="flyability samples, classifiers and predictions")
    sub = p.add_subparsers(dest="classifier_command", required=True)

    g = sub.add_parser("generate", help="simulate flyability samples (Drake, one UAV each)")
    g.add_argument("--strategy", default="both", help="dc, sc or both (default both)")
    g.add_argument("--samples", type=int, default=DEFAULT_SAMPLES,
                   help=f"samples per strategy (default {DEFAULT_SAMPLES})")
    g.add_argument("--workers", type=int, default=None,
                   help=f"local worker processes (default {DEFAULT_WORKERS})")
    g.add_argument("--dask-scheduler", default=None, help="Dask scheduler address (tcp://host:port)")
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--out", default=None, help="CSV file (one strategy) or directory (default training/data)")
    g.add_argument("--controller", choices=CONTROLLERS, default=DEFAULT_CONTROLLER, help="controller that flies the samples")
    g.add_argument("--no-progress", action="store_true", help="no progress bar")
    g.add_argument("--sampling", default="uniform", choices=["uniform", "boundary"],
                   help="uniform (the paper's) or boundary refinement (writes *_boundary.csv)")
    g.set_defaults(func=_cmd_generate)

    f = sub.add_parser("fit", help="cross-validate the candidates and save the best models")
    f.add_argument("--data", default=str(DEFAULT_DATA_DIR))
    f.add_argument("--out", default=str(DEFAULT_FIT_DIR),
                   help=f"models folder (default {DEFAULT_FIT_DIR}, a working folder; the committed "
                        "models are only overwritten when their folder is passed here)")
    f.add_argument("--seed", type=int, default=0)
    f.add_argument("--json", action="store_true", help="print metrics.json")
    f.set_defaults(func=_cmd_fit)

    q = sub.add_parser("predict", help="predict the flyability of one maneuver")
    q.add_argument("--strategy", required=True, help="dc or sc")
    q.add_argument("--speed", type=float, required=True, help="V1 [m/s]")
    q.add_argument("--magnitude", type=float, required=True, help="phi [deg] (DC) or dV [m/s] (SC)")
    q.add_argument("--tau", type=float, required=True, help="tau = t3 - t2 [s]")
    q.add_argument("--role", type=int, default=None, help="SC: +1 speeds up first (default), -1 slows first")
    q.add_argument("--models", default=None,
                   help="models folder, or classifier (the committed models; the default)")
    q.add_argument("--extrapolate", action="store_true",
                   help="answer outside the sampled domain (V1 5-25 m/s, tau 0.05-9.9 s); flagged in the output")
    q.add_argument("--json", action="store_true")
    q.set_defaults(func=_cmd_predict)

    pl = sub.add_parser("plot", help="draw training/flyability_boundary.png")
    pl.add_argument("--data", default=str(DEFAULT_DATA_DIR))
    pl.add_argument("--models", default="classifier",
                    help="models folder, or classifier (the committed models; the default)")
    pl.add_argument("--out", default=str(DEFAULT_FIGURE))
    pl.add_argument("--speed", type=float, default=16.67)
    pl.set_defaults(func=_cmd_plot)
    return p


