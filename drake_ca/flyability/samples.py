"""Flyability samples: closed-loop Drake simulations of one UAV flying one maneuver.

Each sample draws one maneuver shape ``(V1, strategy, magnitude, tau, SC role)``, builds its
min-snap reference with :func:`drake_ca.core.maneuvers.single_uav_maneuver` (t1 = 0 ... t5 =
t_r + 3 tau, reaction time t_r from :class:`EncounterConfig`) and simulates one UAV tracking
it with :func:`drake_ca.sim.tracking.simulate_tracking` until one second after t5. The label is
1 (*unflyable*) when the run diverged or its maximum 3-D tracking error exceeded 0.355 m.

Sampling (all parameters drawn up front from ``np.random.default_rng(seed)``, so a seed
fixes the CSV whatever the executor or its worker count):

* ``v1_m_s`` uniform in [5, 25] m/s;
* ``magnitude`` uniform in [0, 30] deg (DC) or [0, 5] m/s (SC);
* ``tau_s`` log-uniform in [0.05, 9.9] s (9.9 s = t_H - t_r, the longest tau the model can
  produce);
* ``role`` 0 for DC; +1 (speeds up first) or -1 (slows down first) with equal probability
  for SC.

With ``strategy="both"`` the DC samples are drawn first, then the SC samples, from the same
generator; each strategy is written to its own CSV.
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import io
import math
import os
from pathlib import Path

import numpy as np

from drake_ca.core.atomic import write_text_atomic
from drake_ca.core.config import EncounterConfig
from drake_ca.core.errors import check_range
from drake_ca.core.maneuvers import single_uav_maneuver
from drake_ca.core.paths import TRAINING_DIR
from drake_ca.core.policy import DC, SC
from drake_ca.flyability.features import peak_planned_derivatives
from drake_ca.sim.tracking import simulate_tracking, unflyable
from drake_ca.systems.min_snap import to_piecewise_polynomial
from drake_ca.systems.uav import CONTROLLERS, DEFAULT_CONTROLLER

SPEED_RANGE_M_S = (5.0, 25.0)
"""Range of the sampled initial speed V1."""
TAU_RANGE_S = (0.05, 9.9)
"""Range of the log-uniformly sampled maneuver half-length tau."""
DEFAULT_SAMPLES = 1000
"""Samples per strategy (paper)."""
DEFAULT_WORKERS = 2
"""Local worker processes by default (the project machine has 2 cores)."""
DEFAULT_DATA_DIR = TRAINING_DIR / "data"
"""Where the committed CSVs live."""
COLUMNS = (
    "index", "strategy", "v1_m_s", "magnitude", "tau_s", "role", "label",
    "max_tracking_error_m", "peak_planned_accel_m_s2", "peak_rotor_fraction",
    "saturated_time_fraction", "seed", "controller",
)
"""CSV columns, in order."""
_STRATEGY_NAMES = ("dc", "sc")


def magnitude_range(strategy: str, config: EncounterConfig | None = None) -> tuple[float, float]:
    """Full magnitude range: [0, max heading change] deg (DC), [0, max speed change] m/s (SC)."""
    config = config or EncounterConfig()
    if strategy == "dc":
        return 0.0, float(config.max_heading_change_deg)
    if strategy == "sc":
        return 0.0, float(config.max_speed_change_m_s)
    raise ValueError(f"strategy={strategy!r} is not allowed; use 'dc' or 'sc'")


def check_strategy(strategy: str, *, allow_both: bool = False) -> str:
    """Normalise a strategy name; ValueError naming the allowed values otherwise."""
    key = str(strategy).lower()
    allowed = _STRATEGY_NAMES + (("both",) if allow_both else ())
    if key not in allowed:
        raise ValueError(f"strategy={strategy!r} is not allowed; use one of {', '.join(allowed)}")
    return key


def draw_parameters(strategy: str, samples: int, rng: np.random.Generator,
                    config: EncounterConfig | None = None) -> list[dict]:
    """Draw ``samples`` maneuver parameter sets for one strategy (see the module docstring)."""
    strategy = check_strategy(strategy)
    lo, hi = magnitude_range(strategy, config)
    v1 = rng.uniform(*SPEED_RANGE_M_S, size=samples)
    mag = rng.uniform(lo, hi, size=samples)
    tau = np.exp(rng.uniform(math.log(TAU_RANGE_S[0]), math.log(TAU_RANGE_S[1]), size=samples))
    if strategy == "sc":
        role = rng.choice(np.array([1, -1]), size=samples)
    else:
        role = np.zeros(samples, dtype=int)
    return [
        {"index": i, "strategy": strategy, "v1_m_s": float(v1[i]), "magnitude": float(mag[i]),
         "tau_s": float(tau[i]), "role": int(role[i])}
        for i in range(samples)
    ]


BOUNDARY_ACCEL_BAND_M_S2 = (8.0, 45.0)
"""Peak planned accelerations where the uniform samples' labels are mixed (from the 2nd
percentile of unflyable to beyond the 98th of flyable ones): boundary sampling draws here."""


def draw_boundary_parameters(strategy: str, samples: int, rng: np.random.Generator,
                             config: EncounterConfig | None = None,
                             band: tuple[float, float] = BOUNDARY_ACCEL_BAND_M_S2) -> list[dict]:
    """Like :func:`draw_parameters`, kept only where the peak planned acceleration is in ``band``.

    Training pushes every maneuver onto the classifier's boundary, so that is where its
    errors count: these samples resolve it (rejection sampling from the uniform draw).
    """

    kept: list[dict] = []
    while len(kept) < samples:
        cand = draw_parameters(strategy, 4 * samples, rng, config)
        acc, _ = peak_planned_derivatives(
            strategy, *(np.array([c[k] for c in cand]) for k in ("v1_m_s", "magnitude", "tau_s"))
        )
        kept += [c for c, a in zip(cand, acc, strict=True) if band[0] <= a <= band[1]]
    return [{**c, "index": i} for i, c in enumerate(kept[:samples])]


def peak_planned_acceleration(breaks: np.ndarray, coeffs: np.ndarray, points: int = 2001) -> float:
    """Largest |second derivative| of the planned trajectory on a fine grid per segment."""
    breaks = np.asarray(breaks, dtype=float)
    coeffs = np.asarray(coeffs, dtype=float)
    h = np.diff(breaks)
    s = np.linspace(0.0, 1.0, points)
    j = np.arange(coeffs.shape[1])
    # d2/ds2 of sum c_j s^j = sum j (j-1) c_j s^(j-2)
    factor = (j * (j - 1)).astype(float)
    powers = np.where(j[None, :] >= 2, s[:, None] ** np.maximum(j - 2, 0)[None, :], 0.0)
    rows = powers * factor[None, :]  # (S, 8)
    acc = np.einsum("sc,kcd->ksd", rows, coeffs) / (h[:, None, None] ** 2)
    return float(np.max(np.linalg.norm(acc, axis=-1)))


def simulate_sample(params: dict, *, seed: int | None = None) -> dict:
    """Simulate one sample; returns the CSV row (a dict keyed by :data:`COLUMNS`)."""

    config = EncounterConfig()
    code = DC if params["strategy"] == "dc" else SC
    breaks, coeffs = single_uav_maneuver(
        speed_m_s=params["v1_m_s"], strategy=code, magnitude=params["magnitude"],
        tau_s=params["tau_s"], role=params["role"], reaction_time_s=config.reaction_time_s,
    )
    controller = params.get("controller", DEFAULT_CONTROLLER)
    result = simulate_tracking(to_piecewise_polynomial(breaks, coeffs), vehicle=config.vehicle,
                               controller=controller)
    row = dict(params)
    row["controller"] = controller
    row.update(
        label=int(unflyable(result)),
        max_tracking_error_m=float(result.max_error_m),
        peak_planned_accel_m_s2=peak_planned_acceleration(breaks, coeffs),
        peak_rotor_fraction=float(result.peak_rotor_fraction),
        saturated_time_fraction=float(result.saturated_time_fraction),
        seed=seed,
    )
    return row


def _run_all(param_sets: list[dict], seed: int, executor: cf.Executor, progress: bool,
             desc: str) -> list[dict]:
    futures = {executor.submit(simulate_sample, p, seed=seed): i for i, p in enumerate(param_sets)}
    rows: list[dict | None] = [None] * len(param_sets)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(param_sets), desc=desc, unit="sim")
    try:
        for fut in cf.as_completed(futures):
            rows[futures[fut]] = fut.result()
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return rows  # type: ignore[return-value]


def write_csv(rows: list[dict], path: str | os.PathLike) -> Path:
    """Write rows atomically (temp file in the same directory, then rename)."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
    return write_text_atomic(path, buf.getvalue())


def read_csv(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a flyability CSV into column arrays (numbers as float/int, strategy as str)."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    out: dict[str, np.ndarray] = {}
    for col in COLUMNS:
        if col == "controller" and rows and col not in rows[0]:
            # Files from before the controller column were all flown by the pd controller.
            out[col] = np.array(["pd"] * len(rows), dtype=str)
            continue
        vals = [r[col] for r in rows]
        if col in ("strategy", "controller"):
            out[col] = np.array(vals, dtype=str)
        elif col in ("index", "role", "label", "seed"):
            out[col] = np.array([int(v) for v in vals], dtype=int)
        else:
            out[col] = np.array([float(v) for v in vals], dtype=float)
    return out


SAMPLINGS = ("uniform", "boundary")
"""Sampling designs: the paper's uniform one, and boundary refinement (``_boundary`` CSVs)."""


def default_csv_path(strategy: str, out: str | os.PathLike | None = None, sampling: str = "uniform") -> Path:
    """``out`` if it names a .csv file, else ``<out or training/data>/flyability_<s>[_boundary].csv``."""
    if out is not None and str(out).endswith(".csv"):
        return Path(out)
    suffix = "" if sampling == "uniform" else f"_{sampling}"
    return Path(out or DEFAULT_DATA_DIR) / f"flyability_{strategy}{suffix}.csv"


def generate(
    strategy: str,
    samples: int = DEFAULT_SAMPLES,
    *,
    seed: int = 0,
    workers: int | None = None,
    executor: cf.Executor | None = None,
    out: str | os.PathLike | None = None,
    progress: bool = True,
    sampling: str = "uniform",
    controller: str = DEFAULT_CONTROLLER,
    band: tuple[float, float] | None = None,
) -> dict[str, list[dict]]:
    """Simulate ``samples`` maneuvers per strategy and (optionally) write the CSVs.

    Args:
        strategy: ``"dc"``, ``"sc"`` or ``"both"``.
        samples: Samples per strategy (> 0).
        seed: Seed of ``np.random.default_rng``; fixes every parameter.
        workers: Local processes when no ``executor`` is given (default 2).
        executor: Any ``concurrent.futures.Executor`` (e.g. a Dask client's
            ``get_executor()``); used as given and not shut down.
        out: Output: a ``.csv`` path (single strategy only) or a directory (default
            ``training/data``); ``None`` writes to the default directory. Pass ``False``
            to write nothing.
        progress: Show a tqdm progress bar.
        sampling: ``"uniform"`` (the paper's design) or ``"boundary"`` (only maneuvers whose
            peak planned acceleration is in ``band``).
        controller: Which tracking controller flies the samples (``"pd"`` or ``"flatness"``).
        band: Boundary sampling's planned-acceleration band (m/s^2); default
            :data:`BOUNDARY_ACCEL_BAND_M_S2` (the same for both controllers: on the flatness
            controller's uniform samples the band is 9.1 to 38.9 m/s^2 for DC, 8.6 to 27.2 for
            SC, against pd's 9.1 to 33.6 and 8.5 to 25.9).

    Returns:
        ``{strategy: rows}`` with rows in sample-index order.
    """
    strategy = check_strategy(strategy, allow_both=True)
    check_range("samples (N)", samples, 1, math.inf)
    if int(samples) != samples:
        raise ValueError(f"samples (N)={samples!r} is not an integer in the allowed range [1, inf)")
    samples = int(samples)
    if workers is not None:
        check_range("workers", workers, 1, math.inf)
    names = list(_STRATEGY_NAMES) if strategy == "both" else [strategy]
    if out is not None and out is not False and str(out).endswith(".csv") and len(names) > 1:
        raise ValueError(f"out={str(out)!r} names one CSV file; use a directory for strategy 'both'")
    if sampling not in SAMPLINGS:
        raise ValueError(f"sampling={sampling!r} is not allowed; use one of {', '.join(SAMPLINGS)}")
    if controller not in CONTROLLERS:
        raise ValueError(f"controller={controller!r} is not allowed; use one of {', '.join(CONTROLLERS)}")
    band = BOUNDARY_ACCEL_BAND_M_S2 if band is None else band
    rng = np.random.default_rng(seed)
    if sampling == "uniform":
        params = {name: draw_parameters(name, samples, rng) for name in names}
    else:
        params = {name: draw_boundary_parameters(name, samples, rng, band=band) for name in names}
    params = {name: [{**p, "controller": controller} for p in ps] for name, ps in params.items()}
    own = executor is None
    if own:
        executor = cf.ProcessPoolExecutor(max_workers=int(workers or DEFAULT_WORKERS))
    results = {}
    try:
        for name in names:  # each CSV is written as soon as its strategy is done
            results[name] = _run_all(params[name], seed, executor, progress, f"flyability {name}")
            if out is not False:
                write_csv(results[name], default_csv_path(name, out, sampling))
    finally:
        if own:
            executor.shutdown()
    return results
