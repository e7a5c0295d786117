"""The vertical strategy's offline optimum (evaluation/offline.py, vertical_optimum)."""

import numpy as np
import pytest

from drake_ca.core.detection import detection_ranges
from drake_ca.core.vertical.flyability import VerticalFlyability
from drake_ca.core.vertical.plan import VerticalManeuverBatch
from drake_ca.evaluation.offline import vertical_optimum
from tests.legacy_vc import legacy_vc


@pytest.mark.slow
def test_vertical_optimum_is_the_best_searched_magnitude_and_refines():
    cfg = legacy_vc(push_fraction=0.25, return_factor=3.0)
    coarse = vertical_optimum([90.0, 180.0], points=11, refine_points=0, config=cfg)
    mags = np.linspace(0.0, cfg.altitude_band_m, 11)
    r = detection_ranges(VerticalManeuverBatch(mags, config=cfg), [90.0, 180.0], config=cfg,
                         flyability=VerticalFlyability(cfg)).r_star_m
    assert [c.r_star_m for c in coarse] == r.min(axis=0).tolist()
    assert [c.magnitude for c in coarse] == mags[r.argmin(axis=0)].tolist()
    fine = vertical_optimum([90.0, 180.0], points=11, refine_points=11, config=cfg)
    assert all(f.r_star_m <= c.r_star_m for f, c in zip(fine, coarse, strict=True))
    assert all(f.strategy == "vc" and 0.0 <= f.magnitude <= 10.0 for f in fine)


@pytest.mark.slow
def test_readme_head_on_vertical_optimum_between_the_one_g_bound_and_the_committed_family():
    """docs/vertical.md: the vertical bump's offline optimum is 19.05 m head-on. A regression guard with
    independent bounds: no plan within +-1 g beats |w| (t_r + sqrt(d_req / g)) (docs/vertical.md,
    "Smoothing"), and the vertical family beats the committed family's 22.07 m head-on."""
    cfg = legacy_vc()
    w = 2 * cfg.speed_m_s  # closing speed head-on
    floor = w * (cfg.reaction_time_s + np.sqrt(cfg.required_separation_m / cfg.vehicle.gravity_m_s2))
    assert floor == pytest.approx(16.46, abs=0.01)
    timings = ((0.05, 3.0), (0.05, 4.0), (0.1, 4.0), (0.25, 3.0), (0.25, 4.0), (0.4, 3.0), (0.6, 3.0))
    best = min(vertical_optimum([180.0], points=201, refine_points=21,
                                config=legacy_vc(push_fraction=f, return_factor=k)
                                )[0].r_star_m for f, k in timings)  # benchmarks/bench_vertical.py
    assert floor <= best <= 19.06
    assert best < 22.07
