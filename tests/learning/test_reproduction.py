"""Reproduction across CPUs: a small training run gives the same network and the same recorded
numbers when numpy's SIMD code paths and OpenBLAS's kernel are those of other x86-64 CPUs.

Each run is a subprocess, because numpy and OpenBLAS read NPY_DISABLE_CPU_FEATURES and
OPENBLAS_CORETYPE when they load. "avx2" stands for a CPU without AVX-512 (such as the AMD
EPYC of the issue), "sse3" for a baseline x86-64 one. What docs/training.md promises is what is
checked: the network and the whole run exactly (every checkpoint's population, RNG state,
rates and counters; every history column but the objective's and the wall time); the recorded
fitness, R_min and mean r* on the 1e-9 m grid and within one step of it (unrounded, they differ
in their last bits, so the grid check fails without the rounding).
"""

import csv
import io
import json
import os
import subprocess
import sys
from decimal import Decimal
from pathlib import Path

import pytest
from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

from drake_ca.core.paths import TRAINING_DIR

# Population 20: the scan's calls (20 x 36 plans) go through the flat predicate's excess
# tables (>= 500 plans), the refinement's smaller calls through its exact path.
RUN = dict(seed=0, population=20, generations=3)
AVX512 = ("X86_V4", "AVX512_SKX", "AVX512F", "AVX512_CLX", "AVX512_CNL", "AVX512_ICL", "AVX512_SPR")
AVX2 = ("X86_V3", "AVX2", "FMA3", "F16C", "AVX")
# The names this numpy build dispatches on (it ignores any other, with only an ImportWarning).
CPUS = {
    "default": (None, None),
    "avx2": (" ".join(f for f in AVX512 if f in __cpu_dispatch__), "Haswell"),
    "sse3": (" ".join(f for f in AVX512 + AVX2 if f in __cpu_dispatch__), "Prescott"),
}

CHILD = r"""
import json, os, sys
from numpy._core._multiarray_umath import __cpu_features__
from drake_ca.core.network import NetworkBatch, load_network
from drake_ca.learning.training import RminTieBreakFitness, train

out, run, model = sys.argv[1], json.loads(sys.argv[2]), sys.argv[3]
with open(os.devnull, "w") as devnull:
    train(out_dir=out, progress=False, log_stream=devnull, **run)
# The lateral model's objective before rounding (its family is the default TOML's): shows whether this process's arithmetic
# differs from the default's in the last bits.
fitness = RminTieBreakFitness(mean_range_weight=0.03)
res = fitness.search_ranges(NetworkBatch([load_network(model)[0]]))
raw = res.r_min()[0] + 0.03 * res.r_star_m[0].mean()
print(json.dumps({"raw": float(raw), "features": {k: bool(v) for k, v in __cpu_features__.items()}}))
"""


def run_as(cpu: str, out: Path) -> dict:
    disable, coretype = CPUS[cpu]
    env = {k: v for k, v in os.environ.items()
           if k not in ("NPY_DISABLE_CPU_FEATURES", "OPENBLAS_CORETYPE")}
    if disable:
        env["NPY_DISABLE_CPU_FEATURES"] = disable
    if coretype:
        env["OPENBLAS_CORETYPE"] = coretype
    done = subprocess.run(
        [sys.executable, "-c", CHILD, str(out), json.dumps(RUN), str(TRAINING_DIR / "models" / "lateral" / "agent_best.json")],
        env=env, capture_output=True, text=True, timeout=900,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def files(folder: Path) -> dict:
    """The run's JSON and CSV files, parsed."""
    got = {str(p.relative_to(folder)): p.read_text() for p in sorted(folder.rglob("*"))
           if p.is_file() and p.suffix in (".json", ".csv")}
    return {name: (json.loads(text) if name.endswith(".json") else list(csv.DictReader(io.StringIO(text))))
            for name, text in got.items()}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("cpus")
    return {cpu: (run_as(cpu, root / cpu), files(root / cpu)) for cpu in CPUS}


def on_grid(x: float) -> bool:
    """On the 1e-9 m grid (Decimal, independent of the code's rounding)."""
    return x == float(Decimal(repr(x)).quantize(Decimal("1e-9")))


def recorded(run: dict) -> list[float]:
    """The numbers a run records: best.json's fitness, run.json's three, history's bests."""
    summary = run["run.json"]
    return [run["best.json"]["metadata"]["fitness"], summary["fitness"], summary["r_min_m"],
            summary["mean_r_star_m"], *(float(row["best"]) for row in run["history.csv"])]


STATE = ("generation", "seed", "config", "provenance", "rng_state", "innovation", "rates",
         "tournament_ratio", "population")


@pytest.mark.slow
@pytest.mark.parametrize("cpu", ["avx2", "sse3"])
def test_emulated_cpu_gives_the_same_run(runs, cpu):
    (info, got), (_, ref) = runs[cpu], runs["default"]
    disabled = CPUS[cpu][0].split()
    assert disabled and not any(info["features"].get(f, False) for f in disabled), info["features"]
    assert sorted(got) == sorted(ref)
    checkpoints = [f"checkpoints/gen_{g:04d}.json" for g in range(RUN["generations"])]
    assert checkpoints == [f for f in sorted(got) if f.startswith("checkpoints")]
    # exact: the network and the run that led to it
    for key in ("nodes", "edges"):
        assert got["best.json"][key] == ref["best.json"][key]
    for name in checkpoints:
        assert {k: got[name][k] for k in STATE} == {k: ref[name][k] for k in STATE}, name
    exact = [c for c in ref["history.csv"][0] if c not in ("best", "mean", "wall_time_s")]
    assert [[r[c] for c in exact] for r in got["history.csv"]] == [[r[c] for c in exact] for r in ref["history.csv"]]
    assert got["best.json"]["metadata"]["objective"] == ref["best.json"]["metadata"]["objective"]
    # the recorded numbers: rounded, and within one rounding step of the default run's
    for a, b in zip(recorded(got), recorded(ref), strict=True):
        assert on_grid(a) and on_grid(b) and abs(a - b) <= 1.01e-9, (a, b)
    for a, b in zip(got["history.csv"], ref["history.csv"], strict=True):
        assert abs(float(a["mean"]) - float(b["mean"])) <= 1e-6  # docs/training.md: veto boundaries


@pytest.mark.slow
def test_emulation_changes_the_unrounded_arithmetic(runs):
    """The test above could fail: where this machine's AVX-512 code paths change the committed
    model's unrounded objective, they change it in its last bits only. Whether they change it at
    all depends on the CPU: on an Intel AVX-512 machine they did; on an AMD EPYC with AVX-512
    (Zen 4) all three runs agree bit for bit, and then there is nothing for the grid to absorb."""
    if not any(__cpu_features__.get(f, False) for f in CPUS["avx2"][0].split()):
        pytest.skip("this CPU has no AVX-512: the avx2 emulation is this CPU")
    raw = {cpu: info["raw"] for cpu, (info, _) in runs.items()}
    if raw["avx2"] == raw["default"]:
        pytest.skip(f"this CPU's AVX-512 paths leave the unrounded objective bit for bit ({raw['default']!r})")
    assert abs(raw["avx2"] - raw["default"]) < 1e-11, raw  # ulp-level, far below 1e-9 m
