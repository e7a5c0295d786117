"""Offline optimum: the fixed maneuver (strategy, magnitude) that minimises r*_theta.

For one scenario (approach angle theta) the offline optimiser looks for the *constant*
maneuver with the smallest detection range r*_theta, with the same geometric model, search and
flyability veto as training (paper, "Comparison with Offline Optimized Maneuver"). Any
policy's decision at its own r* is such a maneuver, so the offline optimum is a lower bound
on every policy's r* at that angle (up to the search tolerance).

Three methods (``drake-ca offline --method``):

* ``grid`` (default, certifies the others): ``points`` magnitudes per strategy, evenly spaced
  over [0, dV_max] and [0, phi_max], all searched in one batched
  :func:`drake_ca.core.detection.detection_ranges` call (every angle at once), then the best cell
  is refined on a finer grid over its two neighbouring intervals (``refine_points``).
* ``pso``: particle swarm with the paper's settings (population 60, 20 iterations), in the
  unit square ``(s, f)``: ``s > 0.5`` picks DC and ``f`` is the magnitude as a fraction of its
  limit. Inertia 0.72, cognitive and social weights 1.49 (Clerc's constriction values),
  velocities clamped to 0.5 per step, positions clipped to the box; seeded with
  ``np.random.default_rng(seed)``; the whole swarm is one batched search per iteration.
* ``nlopt``: a ``pydrake.solvers.MathematicalProgram`` with one decision variable, the
  magnitude fraction ``f`` in [0, 1] (``AddBoundingBoxConstraint``) and a black-box cost
  ``r*(strategy, f * limit)`` (``AddCost`` with AutoDiffXd in and out), solved by NLopt's
  global derivative-free ``GN_DIRECT_L`` once per strategy (a continuous strategy variable
  would give DIRECT a cost discontinuous along s = 0.5, so the two 1-D problems are solved
  separately and the better one kept). ``max_evals`` per strategy.

Every method returns an :class:`OfflineResult` (the JSON of ``drake-ca offline --json``).
:func:`vertical_optimum` is the grid method for the vertical strategy (``vc``, docs/vertical.md).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np

from drake_ca.core.config import EncounterConfig, VerticalEncounterConfig, as_vertical_config
from drake_ca.core.detection import SearchConfig, detection_ranges
from drake_ca.core.encounter import check_angle
from drake_ca.core.errors import check_range
from drake_ca.core.input_bounds import MIN_TOLERANCE_M, max_tolerance_m
from drake_ca.core.policy import DC, SC, ManeuverBatch
from drake_ca.core.vertical.flyability import VerticalFlyability
from drake_ca.core.vertical.plan import VerticalManeuverBatch
from drake_ca.flyability.spec import load_flyability

METHODS = ("grid", "pso", "nlopt")
MAX_PAIRS_PER_CALL = 12_000
"""Largest (maneuver x angle) batch of one detection_ranges call (memory)."""


def magnitude_limit(strategy: int, config: EncounterConfig) -> float:
    """dV_max (m/s) for SC, phi_max (deg) for DC."""
    return config.max_speed_change_m_s if strategy == SC else config.max_heading_change_deg


def maneuver_ranges(strategy, magnitude, angles_deg, *, config: EncounterConfig | None = None,
                    search: SearchConfig | None = None, flyability=None) -> np.ndarray:
    """r* (m) of each fixed maneuver at each angle, ``(P, A)``, in memory-bounded batches."""
    config = EncounterConfig() if config is None else config
    strategy = np.asarray(strategy, dtype=int).ravel()
    magnitude = np.asarray(magnitude, dtype=float).ravel()
    angles = np.atleast_1d(check_angle(angles_deg)).astype(float)
    out = np.empty((strategy.size, angles.size))
    a_step = min(angles.size, MAX_PAIRS_PER_CALL)
    p_step = max(1, MAX_PAIRS_PER_CALL // a_step)
    for j in range(0, angles.size, a_step):
        for a in range(0, strategy.size, p_step):
            res = detection_ranges(ManeuverBatch(strategy[a:a + p_step], magnitude[a:a + p_step]),
                                   angles[j:j + a_step], config=config, search=search,
                                   flyability=flyability)
            out[a:a + p_step, j:j + a_step] = res.r_star_m
    return out


@dataclass(frozen=True)
class OfflineResult:
    """Best fixed maneuver for one angle."""

    angle_deg: float
    strategy: str
    magnitude: float
    r_star_m: float
    evaluations: int
    """Maneuvers whose r* was searched (each is one full r* search)."""
    wall_time_s: float
    method: str
    best_per_strategy: dict
    """``{"sc": {"magnitude", "r_star_m"}, "dc": {...}}``."""

    def to_dict(self) -> dict:
        return asdict(self)


def _name(code: int) -> str:
    return "dc" if code == DC else "sc"


def _flyability(flyability):
    if isinstance(flyability, str):

        return load_flyability(flyability)
    return flyability


def grid_optimum(angles_deg, *, points: int = 501, refine_points: int = 41,
                 config: EncounterConfig | None = None, search: SearchConfig | None = None,
                 flyability="default", extra=None) -> list[OfflineResult]:
    """Dense-grid optimum at every angle (one batched search over all angles).

    Args:
        angles_deg: approach angles.
        points: magnitudes per strategy on the coarse grid.
        refine_points: magnitudes per strategy on the refinement grid around the best cell
            (0: no refinement).
        extra: optional ``(strategy (A,), magnitude (A,))`` candidate per angle (e.g. a
            model's own decisions), searched too; the optimum is never worse than it.
    """
    check_range("points", points, 2, 100_000)
    check_range("refine_points", refine_points, 0, 100_000)
    config = EncounterConfig() if config is None else config
    fly = _flyability(flyability)
    angles = np.atleast_1d(check_angle(angles_deg)).astype(float)
    t0 = time.perf_counter()
    best = {}
    evaluations = 0
    for code in (SC, DC):
        limit = magnitude_limit(code, config)
        mags = np.linspace(0.0, limit, int(points))
        r = maneuver_ranges(np.full(mags.size, code), mags, angles, config=config, search=search,
                            flyability=fly)
        evaluations += mags.size
        k = np.argmin(r, axis=0)
        mag_best, r_best = mags[k], r[k, np.arange(angles.size)]
        if refine_points > 0:
            step = limit / (points - 1)
            frac = np.linspace(-1.0, 1.0, int(refine_points))
            cand = np.clip(mag_best[:, None] + step * frac[None, :], 0.0, limit)  # (A, R)
            # policy p flies cand[k, p] at angle k: one batched search for all angles
            rr = np.empty_like(cand)
            for j in range(0, angles.size, max(1, MAX_PAIRS_PER_CALL // int(refine_points))):
                sl = slice(j, j + max(1, MAX_PAIRS_PER_CALL // int(refine_points)))
                res = detection_ranges(ManeuverBatch(np.full(cand[sl].T.shape, code), cand[sl].T),
                                       angles[sl], config=config, search=search, flyability=fly)
                rr[sl] = res.r_star_m.T
            evaluations += int(refine_points)
            j = np.argmin(rr, axis=1)
            better = rr[np.arange(angles.size), j] < r_best
            mag_best = np.where(better, cand[np.arange(angles.size), j], mag_best)
            r_best = np.where(better, rr[np.arange(angles.size), j], r_best)
        best[code] = (mag_best, r_best)
    if extra is not None:
        ex_s, ex_m = (np.asarray(x).ravel() for x in extra)
        r_ex = detection_ranges(ManeuverBatch(ex_s[None, :], ex_m[None, :]), angles, config=config,
                                search=search, flyability=fly).r_star_m[0]
        evaluations += 1
        for code in (SC, DC):
            mag_best, r_best = best[code]
            use = (ex_s == code) & (r_ex < r_best)
            best[code] = (np.where(use, ex_m, mag_best), np.where(use, r_ex, r_best))
    wall = time.perf_counter() - t0
    results = []
    for i, a in enumerate(angles):
        per = {_name(c): {"magnitude": float(best[c][0][i]), "r_star_m": float(best[c][1][i])}
               for c in (SC, DC)}
        code = SC if best[SC][1][i] <= best[DC][1][i] else DC
        results.append(OfflineResult(
            angle_deg=float(a), strategy=_name(code), magnitude=float(best[code][0][i]),
            r_star_m=float(best[code][1][i]), evaluations=evaluations,
            wall_time_s=wall / angles.size, method="grid", best_per_strategy=per))
    return results


def _decode_unit(s, f, config: EncounterConfig):
    code = np.where(np.asarray(s) > 0.5, DC, SC)
    limit = np.where(code == DC, config.max_heading_change_deg, config.max_speed_change_m_s)
    return code, np.clip(f, 0.0, 1.0) * limit


def pso_optimum(angle_deg: float, *, population: int = 60, iterations: int = 20, seed: int = 0,
                config: EncounterConfig | None = None, search: SearchConfig | None = None,
                flyability="default", inertia: float = 0.72, c_cognitive: float = 1.49,
                c_social: float = 1.49, max_step: float = 0.5) -> OfflineResult:
    """Particle swarm over the unit square ``(s, f)`` (see the module docstring)."""
    check_range("population", population, 2, 100_000)
    check_range("iterations", iterations, 1, 100_000)
    config = EncounterConfig() if config is None else config
    fly = _flyability(flyability)
    angle = float(check_angle(angle_deg))
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    x = rng.uniform(0.0, 1.0, size=(int(population), 2))
    v = rng.uniform(-0.25, 0.25, size=x.shape)

    def cost(points):
        code, mag = _decode_unit(points[:, 0], points[:, 1], config)
        return maneuver_ranges(code, mag, [angle], config=config, search=search, flyability=fly)[:, 0]

    fx = cost(x)
    evaluations = x.shape[0]
    pbest, pbest_f = x.copy(), fx.copy()
    g = int(np.argmin(pbest_f))
    seen = {}
    for code in (SC, DC):
        seen[code] = (np.inf, 0.0)
    for _ in range(int(iterations)):
        r1, r2 = rng.uniform(size=x.shape), rng.uniform(size=x.shape)
        v = inertia * v + c_cognitive * r1 * (pbest - x) + c_social * r2 * (pbest[g] - x)
        v = np.clip(v, -max_step, max_step)
        x = np.clip(x + v, 0.0, 1.0)
        fx = cost(x)
        evaluations += x.shape[0]
        improved = fx < pbest_f
        pbest[improved], pbest_f[improved] = x[improved], fx[improved]
        g = int(np.argmin(pbest_f))
        # remember the best of each strategy met so far (reported beside the optimum)
        code_x, mag_x = _decode_unit(x[:, 0], x[:, 1], config)
        for code in (SC, DC):
            sel = np.flatnonzero(code_x == code)
            if sel.size:
                k = sel[np.argmin(fx[sel])]
                if fx[k] < seen[code][0]:
                    seen[code] = (float(fx[k]), float(mag_x[k]))
    code, mag = _decode_unit(pbest[g:g + 1, 0], pbest[g:g + 1, 1], config)
    per = {_name(c): {"magnitude": seen[c][1], "r_star_m": seen[c][0]} for c in (SC, DC)}
    code_i = int(code[0])
    if pbest_f[g] < per[_name(code_i)]["r_star_m"]:
        per[_name(code_i)] = {"magnitude": float(mag[0]), "r_star_m": float(pbest_f[g])}
    per = {k: {"magnitude": d["magnitude"], "r_star_m": d["r_star_m"] if np.isfinite(d["r_star_m"]) else None}
           for k, d in per.items()}
    return OfflineResult(angle_deg=angle, strategy=_name(code_i), magnitude=float(mag[0]),
                         r_star_m=float(pbest_f[g]), evaluations=int(evaluations),
                         wall_time_s=time.perf_counter() - t0, method="pso", best_per_strategy=per)


def nlopt_optimum(angle_deg: float, *, max_evals: int = 120, config: EncounterConfig | None = None,
                  search: SearchConfig | None = None, flyability="default") -> OfflineResult:
    """NLopt ``GN_DIRECT_L`` through MathematicalProgram, once per strategy (module docstring)."""
    from pydrake.autodiffutils import AutoDiffXd
    from pydrake.solvers import MathematicalProgram, NloptSolver, SolverOptions

    check_range("max_evals", max_evals, 5, 1_000_000)
    config = EncounterConfig() if config is None else config
    fly = _flyability(flyability)
    angle = float(check_angle(angle_deg))
    t0 = time.perf_counter()
    solver = NloptSolver()
    if not solver.available() or not solver.enabled():
        raise ValueError("NLopt is not available in this Drake build")
    per, evaluations = {}, 0
    for code in (SC, DC):
        limit = magnitude_limit(code, config)
        cache: dict[float, float] = {}

        def r_star(frac: float, code=code, limit=limit, cache=cache) -> float:
            frac = min(max(float(frac), 0.0), 1.0)
            if frac not in cache:
                cache[frac] = float(maneuver_ranges([code], [frac * limit], [angle], config=config,
                                                    search=search, flyability=fly)[0, 0])
            return cache[frac]

        def cost(x, r_star=r_star):
            value = r_star(x[0].value() if hasattr(x[0], "value") else x[0])
            if hasattr(x[0], "value"):
                return AutoDiffXd(value, np.zeros(x[0].derivatives().size))
            return value

        prog = MathematicalProgram()
        f = prog.NewContinuousVariables(1, "f")
        prog.AddBoundingBoxConstraint(0.0, 1.0, f)
        prog.AddCost(cost, vars=f)
        prog.SetInitialGuess(f, [0.5])
        options = SolverOptions()
        options.SetOption(NloptSolver.id(), NloptSolver.AlgorithmName(), "GN_DIRECT_L")
        options.SetOption(NloptSolver.id(), NloptSolver.MaxEvalName(), int(max_evals))
        result = solver.Solve(prog, None, options)
        frac = float(np.clip(result.GetSolution(f)[0], 0.0, 1.0))
        # NLopt returns its best point; the cache holds every evaluation (take the true best)
        best_frac = min(cache, key=cache.get) if cache else frac
        if r_star(frac) <= cache[best_frac]:
            best_frac = frac
        evaluations += len(cache)
        per[_name(code)] = {"magnitude": best_frac * limit, "r_star_m": cache[best_frac],
                            "solver_status": str(result.get_solution_result())}
    name = "sc" if per["sc"]["r_star_m"] <= per["dc"]["r_star_m"] else "dc"
    return OfflineResult(angle_deg=angle, strategy=name, magnitude=float(per[name]["magnitude"]),
                         r_star_m=float(per[name]["r_star_m"]), evaluations=int(evaluations),
                         wall_time_s=time.perf_counter() - t0, method="nlopt",
                         best_per_strategy=per)


def check_search(search: SearchConfig | None, config: EncounterConfig | None = None) -> None:
    """The r* bracket tolerance must be in [MIN_TOLERANCE_M, 0.1 d_col]: a coarser bracket
    can rank the strategies wrongly (at 90 deg a 1e9 m tolerance picked SC at 19.87 m over
    DC at 15.10 m), so it is refused rather than answered."""
    if search is not None:
        check_range("tol_m (r* bracket tolerance, m)", search.tol_m, MIN_TOLERANCE_M, max_tolerance_m(config))


def offline_optimum(angle_deg: float, *, method: str = "grid", seed: int = 0, **kwargs) -> OfflineResult:
    """Dispatch to :func:`grid_optimum`, :func:`pso_optimum` or :func:`nlopt_optimum`."""
    if method not in METHODS:
        raise ValueError(f"method={method!r} is not allowed; use one of {', '.join(METHODS)}")
    check_search(kwargs.get("search"), kwargs.get("config"))
    if method == "grid":
        return grid_optimum([angle_deg], **kwargs)[0]
    if method == "pso":
        return pso_optimum(angle_deg, seed=seed, **kwargs)
    return nlopt_optimum(angle_deg, **kwargs)


def format_offline(res: OfflineResult) -> str:
    per = res.best_per_strategy
    lines = [
        f"offline optimum at {res.angle_deg:g} deg ({res.method}): {res.strategy} {res.magnitude:.4f} "
        f"{'m/s' if res.strategy == 'sc' else 'deg'}, r* = {res.r_star_m:.4f} m",
        f"  best sc: {per['sc']['magnitude']:.4f} m/s -> {per['sc']['r_star_m']} m; "
        f"best dc: {per['dc']['magnitude']:.4f} deg -> {per['dc']['r_star_m']} m",
        f"  {res.evaluations} maneuvers searched in {res.wall_time_s:.2f} s",
    ]
    return "\n".join(lines)


def vertical_optimum(angles_deg, *, points: int = 201, refine_points: int = 21,
                     config: EncounterConfig | None = None, search: SearchConfig | None = None,
                     flyability=None) -> list[OfflineResult]:
    """The offline optimum of the vertical strategy (``vc``, docs/vertical.md) at every angle.

    As :func:`grid_optimum` for one strategy: ``points`` magnitudes over [0, magnitude_bound],
    all searched in one batched r* search, then ``refine_points`` around the best one. The veto
    is the exact rotor-thrust predicate of vertical plans
    (:class:`drake_ca.core.vertical.flyability.VerticalFlyability` of ``config``) unless given.

    Args:
        config: a :class:`drake_ca.core.config.VerticalEncounterConfig` (roles, timing, band);
            default: its defaults (the paper's timing).
    """
    check_range("points", points, 2, 100_000)
    check_range("refine_points", refine_points, 0, 100_000)
    config = VerticalEncounterConfig() if config is None else as_vertical_config(config)
    fly = VerticalFlyability(config) if flyability is None else flyability
    angles = np.atleast_1d(check_angle(angles_deg)).astype(float)
    band = config.magnitude_bound  # metres (bump) or g (step)
    t0 = time.perf_counter()
    mags = np.linspace(0.0, band, int(points))
    r = np.empty((mags.size, angles.size))
    step = max(1, MAX_PAIRS_PER_CALL // angles.size)
    for j in range(0, mags.size, step):
        r[j:j + step] = detection_ranges(VerticalManeuverBatch(mags[j:j + step], config=config), angles,
                                         config=config, search=search, flyability=fly).r_star_m
    k = np.argmin(r, axis=0)
    mag_best, r_best = mags[k], r[k, np.arange(angles.size)]
    evaluations = mags.size
    if refine_points > 0:
        frac = np.linspace(-1.0, 1.0, int(refine_points))
        cand = np.clip(mag_best[None, :] + band / (points - 1) * frac[:, None], 0.0, band)  # (R, A)
        rr = detection_ranges(VerticalManeuverBatch(cand, config=config), angles, config=config, search=search,
                              flyability=fly).r_star_m
        evaluations += int(refine_points)
        j = np.argmin(rr, axis=0)
        better = rr[j, np.arange(angles.size)] < r_best
        mag_best = np.where(better, cand[j, np.arange(angles.size)], mag_best)
        r_best = np.where(better, rr[j, np.arange(angles.size)], r_best)
    wall = time.perf_counter() - t0
    return [OfflineResult(angle_deg=float(a), strategy="vc", magnitude=float(mag_best[i]),
                          r_star_m=float(r_best[i]), evaluations=evaluations, wall_time_s=wall / angles.size,
                          method="grid",
                          best_per_strategy={"vc": {"magnitude": float(mag_best[i]), "r_star_m": float(r_best[i])}})
            for i, a in enumerate(angles)]


__all__ = ["METHODS", "ManeuverBatch", "OfflineResult", "grid_optimum", "maneuver_ranges", "nlopt_optimum",
           "offline_optimum", "pso_optimum", "vertical_optimum"]
