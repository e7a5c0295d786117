"""The vertical strategy's offline optimum (evaluation/offline.py, vertical_optimum)."""

import numpy as np

from drake_ca.core.config import VerticalEncounterConfig
from drake_ca.core.detection import detection_ranges
from drake_ca.core.vertical import VerticalManeuverBatch
from drake_ca.core.vertical_flyability import VerticalFlyability
from drake_ca.evaluation.offline import vertical_optimum


def test_vertical_optimum_is_the_best_searched_magnitude_and_refines():
    cfg = VerticalEncounterConfig(push_fraction=0.25, return_factor=3.0)
    coarse = vertical_optimum([90.0, 180.0], points=11, refine_points=0, config=cfg)
    mags = np.linspace(0.0, cfg.altitude_band_m, 11)
    r = detection_ranges(VerticalManeuverBatch(mags, config=cfg), [90.0, 180.0], config=cfg,
                         flyability=VerticalFlyability(cfg)).r_star_m
    assert [c.r_star_m for c in coarse] == r.min(axis=0).tolist()
    assert [c.magnitude for c in coarse] == mags[r.argmin(axis=0)].tolist()
    fine = vertical_optimum([90.0, 180.0], points=11, refine_points=11, config=cfg)
    assert all(f.r_star_m <= c.r_star_m for f, c in zip(fine, coarse, strict=True))
    assert all(f.strategy == "vc" and 0.0 <= f.magnitude <= 10.0 for f in fine)
