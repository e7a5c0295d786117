"""Benchmark: wall time of a training run at the paper's budget and where it goes.

Run: ``python benchmarks/bench_training.py`` (AGENT, population 100, 30 generations, seed 0,
one process). Quick check: ``--population 20 --generations 3``. Compare processes with
``--workers 1`` / ``--workers 2``. ``--baseline neat-python`` also runs the NEAT baseline
(same seed, budget, fitness) and prints both R_min values and wall times side by side.
``--config`` picks the AGENT TOML (default ``training/agent.toml``); its ``mean_range_weight``
sets the objective of both methods (``training/agent_paper.toml``: the paper's R_min).

The split is measured from the outside, without touching the training modules:

* the fitness is :class:`drake_ca.learning.training.RminTieBreakFitness`'s computation with instrumented
  wrappers around the batch policy (network build + forward passes) and the flyability
  predicate (classifier) handed to ``detection_ranges``; the rest of ``detection_ranges``
  is separation and search (geometry);
* ``drake_ca.learning.evolution.evaluate``, ``breed``, ``_record`` (niching, diversity and mutation
  controllers) and ``_save`` (checkpoint, history, best.json) are wrapped with timers for
  the run and restored afterwards; evolution overhead = total - evaluate.

With ``--workers N > 1`` the fitness runs in worker processes: its components are summed
over the workers (CPU seconds in the fitness, not wall), while ``evaluate`` is the main
process's wall time waiting for them. Target: <= 120 s for the paper budget on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drake_ca.core.detection import detection_ranges
from drake_ca.learning.training import (
    DEFAULT_AGENT_TOML,
    RminFitness,
    first_feasible_generation,
    load_flyability,
)

TARGET_S = 120.0
COMPONENTS = (
    "fitness_s",
    "build_s",
    "forward_s",
    "forward_calls",
    "classifier_s",
    "classifier_calls",
    "classifier_rows",
    "genomes",
)


class _TimedPolicy:
    def __init__(self, policy, acc):
        self.policy, self.acc, self.n_policies = policy, acc, policy.n_policies

    def __call__(self, inputs):
        t = time.perf_counter()
        out = self.policy(inputs)
        self.acc["forward_s"] += time.perf_counter() - t
        self.acc["forward_calls"] += 1
        return out


class _TimedFlyability:
    def __init__(self, predicate, acc):
        self.predicate, self.acc = predicate, acc

    def __call__(self, strategy, *args):
        t = time.perf_counter()
        out = self.predicate(strategy, *args)
        self.acc["classifier_s"] += time.perf_counter() - t
        self.acc["classifier_calls"] += 1
        self.acc["classifier_rows"] += int(np.size(strategy))
        return out


@dataclass(frozen=True)
class TimedFitness:
    """``RminFitness`` (AGENT genomes) or ``NeatRminFitness`` (compiled NEAT networks) with
    its components timed; every call appends one JSON line to ``log_dir/<pid>.jsonl``.
    Returns the same objective: R_min + ``base.mean_range_weight`` x mean r*."""

    log_dir: str
    kind: str = "agent"
    base: RminFitness = field(default_factory=RminFitness)

    def __call__(self, genomes) -> np.ndarray:
        if len(genomes) == 0:
            return np.zeros(0)
        acc = dict.fromkeys(COMPONENTS, 0.0)
        t0 = time.perf_counter()
        if self.kind == "agent":
            from drake_ca.core.network import NetworkBatch

            policy = NetworkBatch(list(genomes))
        else:
            from drake_ca.learning.neat_baseline import NeatBatch

            policy = NeatBatch(list(genomes))
        acc["build_s"] = time.perf_counter() - t0
        fly = load_flyability(self.base.flyability)
        res = detection_ranges(
            _TimedPolicy(policy, acc),
            np.asarray(self.base.angles_deg),
            config=self.base.encounter,
            search=self.base.search,
            flyability=None if fly is None else _TimedFlyability(fly, acc),
        )
        acc["fitness_s"] = time.perf_counter() - t0
        acc["genomes"] = len(genomes)
        with open(Path(self.log_dir) / f"{os.getpid()}.jsonl", "a", encoding="utf-8") as fh:
            fh.write(json.dumps(acc) + "\n")
        return res.r_min() + self.base.mean_range_weight * res.r_star_m.mean(axis=-1)


def _collect(log_dir: Path) -> dict:
    tot = dict.fromkeys(COMPONENTS, 0.0)
    for path in log_dir.glob("*.jsonl"):
        for line in path.read_text(encoding="utf-8").splitlines():
            for k, v in json.loads(line).items():
                tot[k] += v
    return tot


class _Timers:
    """Replace module attributes by timed wrappers for the duration of a ``with`` block."""

    def __init__(self, module, names):
        self.module, self.names, self.times, self._orig = (
            module,
            names,
            dict.fromkeys(names, 0.0),
            {},
        )

    def __enter__(self):
        for name in self.names:
            fn = self._orig[name] = getattr(self.module, name)

            def timed(*a, _fn=fn, _name=name, **k):
                t = time.perf_counter()
                try:
                    return _fn(*a, **k)
                finally:
                    self.times[_name] += time.perf_counter() - t

            setattr(self.module, name, timed)
        return self

    def __exit__(self, *exc):
        for name, fn in self._orig.items():
            setattr(self.module, name, fn)


def _classifier_overhead_ms(spec: str, rows: int = 10, repeats: int = 50) -> float | None:
    """Wall time (ms) of one flyability call on a few rows: the predictor's per-call cost."""
    fly = load_flyability(spec)
    if fly is None:
        return None
    rng = np.random.default_rng(0)
    dc = np.arange(rows) % 2  # half SC (roles +1/-1), half DC (role 0), like a training call
    mag = np.where(dc == 1, rng.uniform(0, 30, rows), rng.uniform(0, 5, rows))
    role = np.where(dc == 1, 0.0, np.where(np.arange(rows) % 4 == 0, 1.0, -1.0))
    args = (dc, np.full(rows, 15.0), mag, rng.uniform(0.1, 5, rows), role)
    fly(*args)
    t = time.perf_counter()
    for _ in range(repeats):
        fly(*args)
    return 1e3 * (time.perf_counter() - t) / repeats


def _fitness_split(tot: dict) -> dict:
    network = tot["build_s"] + tot["forward_s"]
    return {
        "fitness_s": tot["fitness_s"],
        "network_s": network,
        "classifier_s": tot["classifier_s"],
        "geometry_s": tot["fitness_s"] - network - tot["classifier_s"],
        "genomes_evaluated": int(tot["genomes"]),
        "forward_calls": int(tot["forward_calls"]),
        "classifier_calls": int(tot["classifier_calls"]),
        "classifier_rows": int(tot["classifier_rows"]),
        "classifier_ms_per_call": 1e3 * tot["classifier_s"] / max(tot["classifier_calls"], 1),
    }


def bench_agent(args, out: Path) -> dict:
    import drake_ca.learning.evolution as evo
    from drake_ca.learning.agent import load_agent_config
    from drake_ca.sim.executors import make_executor

    config = load_agent_config(
        args.config, population=args.population, generations=args.generations, seed=args.seed
    )
    log_dir = out / "timing_agent"
    log_dir.mkdir(parents=True, exist_ok=True)
    base = RminFitness(flyability=args.flyability, mean_range_weight=config.mean_range_weight)
    fitness = TimedFitness(str(log_dir), "agent", base)
    with _Timers(evo, ("evaluate", "breed", "_record", "_save")) as timers:
        t0 = time.perf_counter()
        with make_executor(workers=args.workers) as executor:
            result = evo.run_agent(
                config, fitness, executor=executor, out_dir=out / "agent", progress=False
            )
        total = time.perf_counter() - t0
    penalty = fitness.base.encounter.penalty_range_m
    t = timers.times
    r_min, r_star = base.ranges(result.best_genome)
    return {
        "method": "AGENT",
        "fitness": result.best_fitness,
        "r_min_m": r_min,
        "mean_r_star_m": float(np.mean(r_star)),
        "first_feasible_generation": first_feasible_generation(result.history, penalty_m=penalty),
        "hidden_nodes": result.best_genome.n_hidden,
        "wall_time_s": total,
        "evaluate_s": t["evaluate"],
        "overhead_s": total - t["evaluate"],
        "breed_s": t["breed"],
        "record_s": t["_record"],
        "checkpoint_s": t["_save"],
        "other_s": total - sum(t.values()),
        **_fitness_split(_collect(log_dir)),
    }


def bench_neat(args, out: Path) -> dict:
    from drake_ca.learning.neat_baseline import train_neat

    log_dir = out / "timing_neat"
    log_dir.mkdir(parents=True, exist_ok=True)
    base = RminFitness(flyability=args.flyability, mean_range_weight=args.mean_range_weight)
    fitness = TimedFitness(str(log_dir), "neat", base)
    s = train_neat(
        out_dir=out / "neat",
        seed=args.seed,
        population=args.population,
        generations=args.generations,
        flyability=args.flyability,
        workers=args.workers,
        fitness=fitness,
        figures=False,
        log_stream=False,
    )
    return {
        "method": "NEAT (neat-python)",
        "fitness": s["fitness"],
        "r_min_m": s["r_min_m"],
        "mean_r_star_m": s["mean_r_star_m"],
        "first_feasible_generation": s["first_feasible_generation"],
        "hidden_nodes": s["hidden_nodes"],
        "hidden_nodes_used": s["hidden_nodes_used"],
        "wall_time_s": s["wall_time_s"],
        "evaluate_s": s["eval_time_s"],
        "overhead_s": s["wall_time_s"] - s["eval_time_s"],
        **_fitness_split(_collect(log_dir)),
    }


def _print_split(r: dict, workers: int) -> None:
    where = "in process" if workers == 1 else f"summed over {workers} worker processes"
    total = r["wall_time_s"]
    pct = lambda v: f"{100 * v / total:5.1f} %" if workers == 1 else ""  # noqa: E731
    print(f"{r['method']}: total {total:.1f} s (target <= {TARGET_S:.0f} s at the paper budget)")
    print(f"  evaluate (wall)                 {r['evaluate_s']:8.2f} s {pct(r['evaluate_s'])}")
    print(f"    fitness, {where}: {r['fitness_s']:.2f} s for {r['genomes_evaluated']} genomes")
    print(
        f"    network forward (+ build)     {r['network_s']:8.2f} s {pct(r['network_s'])}  ({r['forward_calls']} batch calls)"
    )
    print(f"    separation + search (geometry){r['geometry_s']:8.2f} s {pct(r['geometry_s'])}")
    print(
        f"    classifier (flyability)       {r['classifier_s']:8.2f} s {pct(r['classifier_s'])}  "
        f"({r['classifier_calls']} calls, {r['classifier_ms_per_call']:.1f} ms/call, "
        f"{r['classifier_rows'] / max(r['classifier_calls'], 1):.0f} rows/call)"
    )
    print(f"  evolution overhead              {r['overhead_s']:8.2f} s {pct(r['overhead_s'])}")
    if "breed_s" in r:
        print(f"    breeding (niches, selection, crossover, mutation) {r['breed_s']:.2f} s")
        print(f"    niching + diversity/mutation controllers          {r['record_s']:.2f} s")
        print(f"    checkpoints, history.csv, best.json               {r['checkpoint_s']:.2f} s")
        print(f"    other (initial population, executor start)        {r['other_s']:.2f} s")
    else:
        print("    (neat-python reproduction, speciation, genome compilation)")


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--config",
        default=str(DEFAULT_AGENT_TOML),
        help="AGENT TOML; its mean_range_weight is the objective of both methods",
    )
    p.add_argument("--population", type=int, default=100)
    p.add_argument("--generations", type=int, default=30)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--flyability", default="default")
    p.add_argument(
        "--baseline", choices=["none", "neat-python"], default="none", help="also run this baseline"
    )
    p.add_argument("--out", help="folder for the runs' files (default: a temporary folder)")
    p.add_argument("--json", help="also write the results to this JSON file")
    args = p.parse_args(argv)
    from drake_ca.learning.agent import load_agent_config

    args.mean_range_weight = load_agent_config(args.config).mean_range_weight
    tmp = None
    if args.out is None:
        tmp = tempfile.TemporaryDirectory(prefix="bench_training-")
        out = Path(tmp.name)
    else:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
    try:
        overhead = _classifier_overhead_ms(args.flyability)
        print(
            f"budget: population {args.population}, {args.generations} generations, seed {args.seed}, "
            f"workers {args.workers}, flyability {args.flyability!r}, config {args.config}"
        )
        if overhead is not None:
            print(f"classifier per-call overhead (10-row call): {overhead:.2f} ms")
        results = {
            "budget": vars(args),
            "classifier_call_ms": overhead,
            "runs": [bench_agent(args, out)],
        }
        print(f"objective: R_min + {args.mean_range_weight:g} x mean r*")
        _print_split(results["runs"][0], args.workers)
        if args.baseline == "neat-python":
            results["runs"].append(bench_neat(args, out))
            _print_split(results["runs"][1], args.workers)
            a, n = results["runs"]
            print()
            print(f"{'':28s}{'AGENT':>12s}{'NEAT':>12s}")
            rows = [
                ("objective (m)", "fitness", "{:.4f}"),
                ("R_min (m)", "r_min_m", "{:.4f}"),
                ("mean r* (m)", "mean_r_star_m", "{:.3f}"),
                ("first feasible generation", "first_feasible_generation", "{}"),
                ("hidden nodes", "hidden_nodes", "{}"),
                ("genomes evaluated", "genomes_evaluated", "{}"),
                ("wall time (s)", "wall_time_s", "{:.1f}"),
            ]
            for label, key, fmt in rows:
                print(f"{label:28s}{fmt.format(a[key]):>12s}{fmt.format(n[key]):>12s}")
        if args.json:
            Path(args.json).write_text(json.dumps(results, indent=1), encoding="utf-8")
        return results
    finally:
        if tmp is not None:
            tmp.cleanup()


if __name__ == "__main__":
    main()
