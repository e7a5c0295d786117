"""The README's headline claims about the committed model, each with a test that can fail.

* No collision in Drake at the model's own r*, and every maneuver flown within the 0.355 m
  tracking-error limit, at a spread of angles that includes hidden, non-integer ones.
* The head-on detection range: never below the closed-form kinematic bound (an independent
  derivation from the vehicle table), and no worse than the README states.

The expected numbers come from the vehicle table (d_col = 2 diameters, the tracking limit is
half a diameter) and from closed-form kinematics, not from the code's own output.
"""

import math

import numpy as np
import pytest

import drake_ca as dc
from drake_ca.core.config import VehicleConfig

DIAMETER_M = 0.71
"""The paper's UAV diameter (the vehicle table)."""
D_COL_M = 2 * DIAMETER_M
TRACKING_LIMIT_M = DIAMETER_M / 2
README_R_STAR_180_M = 22.2
"""The README's head-on r* of the committed model (22.07 m), rounded up (a regression guard)."""
ANGLES_DEG = [1.5, 7.3, 33.3, 61.7, 89.2, 118.9, 151.4, 179.6]
"""A spread of test angles, none of them a training angle and most not integers."""


@pytest.fixture(scope="module")
def model(committed_model):
    policy, config = committed_model
    res = dc.detection_ranges(policy, ANGLES_DEG + [180.0], config=config, flyability=dc.load_flyability())
    return policy, config, res


def test_vehicle_table_is_the_papers():
    v = VehicleConfig()
    assert v.diameter_m == DIAMETER_M and v.collision_distance_m == pytest.approx(D_COL_M)


@pytest.mark.slow
@pytest.mark.parametrize("k", range(len(ANGLES_DEG)))
def test_committed_model_flies_its_r_star_without_collision(model, k):
    policy, config, res = model
    r_star = float(res.r_star_m[0, k])
    assert bool(res.feasible[0, k]) and r_star < config.r_max_m
    enc = dc.simulate(angle_deg=ANGLES_DEG[k], range_m=r_star, policy=policy, encounter_config=config)
    assert enc.controller == "flatness"
    assert enc.min_separation_m >= D_COL_M, (ANGLES_DEG[k], enc.min_separation_m)
    assert not enc.collided
    assert max(enc.max_tracking_error_m.values()) <= TRACKING_LIMIT_M


def test_head_on_range_between_kinematic_bound_and_readme(model):
    """Kinematic bound: both UAVs push apart at the largest horizontal acceleration the rotors
    allow with unlimited rotation, sqrt((8 m g / m)^2 - g^2), after the reaction time; each
    needs half the required separation. r* can be no smaller; the README says at most 22.2 m."""
    _, config, res = model
    g = 9.81
    a = math.sqrt((4 * 2 * g) ** 2 - g**2)
    half = (D_COL_M + config.separation_margin_m) / 2
    t = config.reaction_time_s + math.sqrt(2 * half / a)
    bound = 2 * config.speed_m_s * t
    r_180 = float(res.r_star_m[0, -1])
    assert bound < r_180 <= README_R_STAR_180_M
    assert np.isclose(bound, 7.99, atol=0.02)  # the hand computation with the 0.1 m margin


def test_readme_safety_numbers_are_the_committed_campaigns():
    """The README's nominal P(collision), its interval and the risk ratio are recomputed with
    scipy from the committed report's counts (an independent Clopper-Pearson), and must be the
    ones the README prints."""
    import json
    from pathlib import Path

    from scipy.stats import binomtest

    root = Path(__file__).resolve().parents[2]
    report = json.loads((root / "training" / "campaign" / "report.json").read_text())
    readme = (root / "README.md").read_text()
    by = {(g["case"], g["policy"]): g for g in report["groups"]}
    model, none = by[("nominal", "model")]["p_collision"], by[("nominal", "none")]["p_collision"]
    assert model["n"] >= 10_000
    ci = binomtest(model["k"], model["n"]).proportion_ci(confidence_level=0.95, method="exact")
    assert f"**{model['k'] / model['n']:.3f} [{ci.low:.3f}, {ci.high:.3f}]**" in readme
    ratio = (model["k"] / model["n"]) / (none["k"] / none["n"])
    assert f"**{ratio:.3f} [" in readme
