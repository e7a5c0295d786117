"""Reproduction across CPUs: a small training run gives the same network and the same recorded
numbers when numpy's SIMD code paths and OpenBLAS's kernel are those of other x86-64 CPUs.

Each run is a subprocess, because numpy and OpenBLAS read NPY_DISABLE_CPU_FEATURES and
OPENBLAS_CORETYPE when they load. "avx2" stands for a CPU without AVX-512 (such as the AMD
EPYC of the issue), "sse3" for a baseline x86-64 one. Every file of the run is compared byte
for byte (the checkpoints hold every genome's fitness, history.csv the best and mean per
generation, best.json the network), wall times from a counter.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

from drake_ca.core.paths import TRAINING_DIR

# Population 20: the scan's calls (20 x 36 plans) go through the flat predicate's excess
# tables (>= 500 plans), the refinement's smaller calls through its exact path.
RUN = dict(seed=0, population=20, generations=3)
AVX512 = ("X86_V4", "AVX512_SKX", "AVX512F", "AVX512_CLX", "AVX512_CNL", "AVX512_ICL", "AVX512_SPR")
AVX2 = ("X86_V3", "AVX2", "FMA3", "F16C", "AVX")
# The names this numpy build dispatches on (numpy refuses to disable any other).
CPUS = {
    "default": (None, None),
    "avx2": (" ".join(f for f in AVX512 if f in __cpu_dispatch__), "Haswell"),
    "sse3": (" ".join(f for f in AVX512 + AVX2 if f in __cpu_dispatch__), "Prescott"),
}

CHILD = r"""
import itertools, json, os, sys
import numpy as np
from numpy._core._multiarray_umath import __cpu_features__
from drake_ca.core.network import NetworkBatch, load_network
from drake_ca.learning import evolution
from drake_ca.learning.training import RminTieBreakFitness, train

ticks = itertools.count()
evolution._clock = lambda: float(next(ticks))
out, run, model = sys.argv[1], json.loads(sys.argv[2]), sys.argv[3]
with open(os.devnull, "w") as devnull:
    train(out_dir=out, progress=False, log_stream=devnull, **run)
# The committed model's objective before rounding: shows whether this process's arithmetic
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
        [sys.executable, "-c", CHILD, str(out), json.dumps(RUN), str(TRAINING_DIR / "models" / "agent_best.json")],
        env=env, capture_output=True, text=True, timeout=900,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def files(folder: Path) -> dict[str, bytes]:
    """Every file of the run but the figures, run.json without the paths that name the folder."""
    got = {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
           if p.is_file() and p.suffix != ".png"}
    summary = json.loads(got.pop("run.json"))
    for key in ("out_dir", "best", "figures"):
        summary.pop(key)
    got["run.json"] = json.dumps(summary, sort_keys=True).encode()
    return got


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("cpus")
    return {cpu: (run_as(cpu, root / cpu), files(root / cpu)) for cpu in CPUS}


@pytest.mark.slow
@pytest.mark.parametrize("cpu", ["avx2", "sse3"])
def test_emulated_cpu_gives_the_same_run_files(runs, cpu):
    (info, got), (_, ref) = runs[cpu], runs["default"]
    disabled = CPUS[cpu][0].split()
    assert disabled and not any(info["features"].get(f, False) for f in disabled), info["features"]
    assert sorted(got) == sorted(ref)
    assert [f"checkpoints/gen_{g:04d}.json" for g in range(3)] == [f for f in got if f.startswith("checkpoints")]
    for name in ref:
        assert got[name] == ref[name], f"{name} differs on the emulated {cpu} CPU"
    best = json.loads(got["best.json"])["metadata"]
    assert best["fitness"] == round(best["fitness"], 9)  # recorded at the 1e-9 m resolution


@pytest.mark.slow
def test_emulation_changes_the_unrounded_arithmetic(runs):
    """The test above could fail: where this machine has the code paths that the emulation
    disables, the committed model's unrounded objective differs in its last bits."""
    if not any(__cpu_features__.get(f, False) for f in CPUS["avx2"][0].split()):
        pytest.skip("this CPU has no AVX-512: the avx2 emulation is this CPU")
    raw = {cpu: info["raw"] for cpu, (info, _) in runs.items()}
    assert raw["avx2"] != raw["default"], raw
    assert abs(raw["avx2"] - raw["default"]) < 1e-11, raw  # ulp-level, far below 1e-9 m
