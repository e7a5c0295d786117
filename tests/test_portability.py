"""The golden numbers are the same bits on every x86-64 (docs/architecture.md, "Portability").

The goldens compared across machines (the committed models' r* at the 180 test angles, the
committed campaign's golden rows, the monitor's decide-once flights) are computed again in a
subprocess under a second OpenBLAS kernel, and in another with numpy's AVX-512 and AVX2 code
paths switched off (numpy and OpenBLAS read NPY_DISABLE_CPU_FEATURES and OPENBLAS_CORETYPE when
they load). Each must give the same bits as the default process. Before drake_ca.core.portable
the second kernel moved r* by 4e-14 m and the golden rows' separations by up to 0.05 m.

Where the environment sets OPENBLAS_CORETYPE or OPENBLAS_L2_SIZE already, this machine needs
them (older OpenBLAS builds compute wrong results or crash on some processors without them), so
the kernel run is skipped rather than overriding them.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from numpy._core._multiarray_umath import __cpu_dispatch__

from drake_ca.core.paths import REPO_ROOT

pytestmark = pytest.mark.slow

CHILD = r"""
import hashlib, json, math, sys
sys.path.insert(0, sys.argv[1])
import numpy as np
import drake_ca as dc
from drake_ca.core.config import TEST_ANGLES_DEG
from drake_ca.core.paths import MODELS_DIR
from tests.evaluation.test_campaign_vertical import _rows_of_committed_slice
from tests.sim.test_monitor_flight import BEFORE, V, _digest, _fly, _noisy
from drake_ca.core.encounter import standard_encounter
from drake_ca.core.sensing import ObservationModel

def digest(values):
    return hashlib.sha256(repr(values).encode()).hexdigest()

out = {}
for name in ("agent_best.json", "lateral/agent_best.json"):
    policy, config = dc.load_policy(MODELS_DIR / name)
    res = dc.detection_ranges(policy, TEST_ANGLES_DEG, config=config,
                              flyability=dc.load_flyability(encounter=config))
    out["r_star " + name] = digest(res.r_star_m.tolist())
rows = [{k: v for k, v in r.items() if k not in ("wall_time_s", "worker_pid")} for r in _rows_of_committed_slice()]
out["campaign rows"] = digest([sorted((k, repr(v)) for k, v in r.items()) for r in rows])
for name, config, policy, angle, r, estimator, trigger, _ in BEFORE:
    enc = standard_encounter(angle, r, speed_m_s=V).at(-1.0)
    obs = _noisy(estimator) if estimator else {"a": ObservationModel(), "b": ObservationModel()}
    f = _fly(config, policy, enc, r, obs, trigger=trigger, t_end_s=6.0, start_s=1.0)
    out["flight " + name] = (repr(f.min_separation_m), repr(f.t_closest_s), _digest(f))
print(json.dumps(out))
"""

AVX512 = ("X86_V4", "AVX512_SKX", "AVX512F", "AVX512_CLX", "AVX512_CNL", "AVX512_ICL", "AVX512_SPR")
AVX2 = ("X86_V3", "AVX2", "FMA3", "F16C", "AVX")
OPENBLAS_VARS = ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")


def _default_kernel() -> str:
    from threadpoolctl import threadpool_info

    return next((i.get("architecture") or "" for i in threadpool_info() if i.get("internal_api") == "openblas"), "")


def _run(env_changes: dict) -> dict:
    env = dict(os.environ)
    env.update(env_changes)
    done = subprocess.run([sys.executable, "-c", CHILD, str(REPO_ROOT)], env=env, capture_output=True,
                          text=True, timeout=900, cwd=REPO_ROOT)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def default_run():
    return _run({})


def test_a_second_openblas_kernel_gives_the_same_bits(default_run):
    if any(v in os.environ for v in OPENBLAS_VARS):
        pytest.skip("OPENBLAS_CORETYPE or OPENBLAS_L2_SIZE is set: this machine needs them, so "
                    "the run under a second kernel is left out")
    second = "Nehalem" if _default_kernel().lower() == "sandybridge" else "Sandybridge"
    assert _run({"OPENBLAS_CORETYPE": second}) == default_run


def test_numpy_baseline_code_paths_give_the_same_bits(default_run):
    disable = " ".join(f for f in AVX512 + AVX2 if f in __cpu_dispatch__)
    if not disable:
        pytest.skip("this numpy build dispatches on no AVX2 or AVX-512 feature")
    assert _run({"NPY_DISABLE_CPU_FEATURES": disable}) == default_run
