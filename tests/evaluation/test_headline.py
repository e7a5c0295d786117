"""The README's headline claims about the committed model, each with a test that can fail.

* No collision in Drake at the model's own r*, and every maneuver flown within the 0.355 m
  tracking-error limit, at a spread of angles that includes hidden, non-integer ones; the same
  for the previous (lateral) model, kept beside it.
* The head-on detection range: never below the closed-form kinematic bound (an independent
  derivation from the vehicle table), and for the vertical model the range that closed-form
  constant-acceleration kinematics give for its 5 g / 0.9 g push.
* r* within 1.2x and R_req within 1.6x of the vehicle's physical limit (the limit's table, an
  independent computation: trajectory optimisation on the Drake plants, docs/limit.md).

The expected numbers come from the vehicle table (d_col = 2 diameters, the tracking limit is
half a diameter), from closed-form kinematics and from the limit table, not from the code's
own output.
"""

import csv
import math

import numpy as np
import pytest

import drake_ca as dc
from drake_ca.core.config import VehicleConfig
from drake_ca.core.paths import MODELS_DIR

DIAMETER_M = 0.71
"""The paper's UAV diameter (the vehicle table)."""
D_COL_M = 2 * DIAMETER_M
TRACKING_LIMIT_M = DIAMETER_M / 2
README_R_STAR_180_M = {"vertical": 11.3, "lateral": 22.2}
"""The head-on r* of each model (11.26 m in the README, 22.07 m in docs/results.md), rounded up
(a regression guard)."""
ANGLES_DEG = [1.5, 7.3, 33.3, 61.7, 89.2, 118.9, 151.4, 179.6]
"""A spread of test angles, none of them a training angle and most not integers."""
LIMIT_M = {5.0: 1.737, 30.0: 3.110, 60.0: 5.208, 90.0: 7.091, 120.0: 8.705, 150.0: 9.819, 180.0: 10.096}
"""The vehicle's physical limit (docs/limit.md, the README's table, drake_ca.evaluation.demo_ranges)."""
MODEL_FILES = {"vertical": MODELS_DIR / "agent_best.json", "lateral": MODELS_DIR / "lateral" / "agent_best.json"}


@pytest.fixture(scope="module", params=sorted(MODEL_FILES))
def model(request):
    policy, config = dc.load_policy(MODEL_FILES[request.param])
    res = dc.detection_ranges(policy, ANGLES_DEG + [180.0], config=config, flyability=dc.load_flyability(
        encounter=config))
    return request.param, policy, config, res


def test_vehicle_table_is_the_papers():
    v = VehicleConfig()
    assert v.diameter_m == DIAMETER_M and v.collision_distance_m == pytest.approx(D_COL_M)


def test_the_committed_model_is_the_vertical_family(committed_model):
    _, config = committed_model
    assert config.maneuver_family == "vc" and config.vertical_profile == "step"


REPORTS = {"vertical": "report", "lateral": "report-lateral"}
"""Each model's committed report (``evaluate``), whose evaluation.csv holds its r* at the 180 test angles."""


@pytest.mark.parametrize("name", sorted(MODEL_FILES))
def test_the_committed_models_r_star_at_the_180_test_angles_is_its_report(name):
    # A golden across machines: the reports were written on another CPU with the arithmetic
    # before drake_ca.core.portable, so they are compared within 1e-9 m (measured: 7.6e-13 m);
    # today's r* is the same bits on every x86-64 (tests/test_portability.py).
    from drake_ca.core.config import TEST_ANGLES_DEG
    from drake_ca.core.paths import TRAINING_DIR

    policy, config = dc.load_policy(MODEL_FILES[name])
    res = dc.detection_ranges(policy, TEST_ANGLES_DEG, config=config, flyability=dc.load_flyability(encounter=config))
    rows = list(csv.DictReader((TRAINING_DIR / REPORTS[name] / "evaluation.csv").open()))
    assert [float(r["angle_deg"]) for r in rows] == TEST_ANGLES_DEG.tolist()
    recorded = np.array([float(r["model_r_star_m"]) for r in rows])
    assert np.max(np.abs(res.r_star_m[0] - recorded)) <= 1e-9


@pytest.mark.slow
@pytest.mark.parametrize("k", range(len(ANGLES_DEG)))
def test_committed_model_flies_its_r_star_without_collision(model, k):
    _, policy, config, res = model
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
    needs half the required separation. r* can be no smaller; the README gives its upper end."""
    name, _, config, res = model
    g = 9.81
    a = math.sqrt((4 * 2 * g) ** 2 - g**2)
    half = (D_COL_M + config.separation_margin_m) / 2
    t = config.reaction_time_s + math.sqrt(2 * half / a)
    bound = 2 * config.speed_m_s * t
    r_180 = float(res.r_star_m[0, -1])
    assert bound < r_180 <= README_R_STAR_180_M[name]
    assert np.isclose(bound, 7.99, atol=0.02)  # the hand computation with the 0.1 m margin


def test_vertical_head_on_r_star_is_the_constant_push_kinematics(committed_model):
    """Head-on, the climber pushes at 5 g and the descender at 0.9 g from t_r through the
    closest approach t3 = r / (2 V), then both brake at 1/6 of that: the smallest r whose
    minimum of sqrt((2 V (t3 - t))^2 + dz(t)^2) is d_col + 0.1 m, by bisection on the formula."""
    policy, config = committed_model
    g, v, t_r, k = 9.81, config.speed_m_s, config.reaction_time_s, config.brake_ratio
    acc = (5.0 + 0.9) * g

    def d_min(r):
        t3 = r / (2 * v)
        tau = t3 - t_r
        t = np.linspace(t_r, t3 + k * tau, 100_001)
        s = np.maximum(t - t3, 0.0)
        dz = 0.5 * acc * (np.minimum(t, t3) - t_r) ** 2 + acc * tau * s - 0.5 * acc / k * s**2
        return np.sqrt((2 * v * (t3 - t)) ** 2 + dz**2).min()

    lo, hi = 5.0, 20.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if d_min(mid) >= D_COL_M + config.separation_margin_m else (mid, hi)
    r = dc.detection_ranges(policy, [180.0], config=config, flyability=dc.load_flyability(encounter=config))
    assert float(r.r_star_m[0, 0]) == pytest.approx(hi, abs=0.02)


def test_r_star_within_1_2_and_r_req_within_1_6_of_the_limit(committed_model):
    policy, config = committed_model
    angles = sorted(LIMIT_M)
    limit = np.array([LIMIT_M[a] for a in angles])
    r = dc.detection_ranges(policy, angles, config=config, flyability=dc.load_flyability(encounter=config))
    assert np.all(r.r_star_m[0] <= 1.2 * limit), r.r_star_m[0] / limit
    required = dc.load_required_range()
    if required is None:
        pytest.skip("the committed model records no R_req yet (drake-ca required-range --write)")
    closing = 2 * config.speed_m_s * np.sin(np.radians(angles) / 2)
    r_req = required.r_req_m(angles, closing)
    assert np.all(r_req >= r.r_star_m[0])
    assert np.all(r_req <= 1.6 * limit), r_req / limit


def test_readme_safety_numbers_are_the_committed_campaigns():
    """The README's nominal P(collision) at R_req and its interval (the vertical campaign), and
    docs/results.md's for the lateral model at its r*, are recomputed with scipy from the
    committed reports' counts (an independent Clopper-Pearson), and must be the ones printed."""
    import json
    from pathlib import Path

    from scipy.stats import binomtest

    root = Path(__file__).resolve().parents[2]
    for folder, page, n_min in (("campaign_vertical", "docs/safety.md", 10_000),
                                ("campaign", "docs/results.md", 10_000)):
        report = json.loads((root / "training" / folder / "report.json").read_text())
        by = {(g["case"], g["policy"]): g for g in report["groups"]}
        model = by[("nominal", "model")]["p_collision"]
        assert model["n"] >= n_min
        ci = binomtest(model["k"], model["n"]).proportion_ci(confidence_level=0.95, method="exact")
        assert f"{model['k'] / model['n']:.4f} [{ci.low:.4f}, {ci.high:.4f}]" in (root / page).read_text(), folder


def _alert_groups() -> dict:
    """The README's safety campaign: the alert rule's groups, the nominal ones from its full run
    (training/campaign_alert_nominal), the rest from training/campaign_alert."""
    import json
    from pathlib import Path

    root = Path(__file__).resolve().parents[2] / "training"
    by = {}
    for folder in ("campaign_alert", "campaign_alert_nominal"):  # the second's nominal groups replace the first's
        report = json.loads((root / folder / "report.json").read_text())
        by.update({(g["case"], g["policy"]): g for g in report["groups"]})
    return by


PROTOCOL_CELLS = {"cooperating twin (nominal)": "nominal", "straight, non-cooperating peer": "straight",
                  "ORCA peer": "orca", "200 ms latency, cooperating twin": "latency_200ms"}
"""The README's safety table: its rows and the protocol campaign's case of each, per source."""


def test_readme_safety_table_is_the_protocol_campaigns():
    """Every cell of the README's safety table (the hedge protocol at its any-peer R_req, both
    coordination sources) is recomputed with scipy from the committed report's counts (an
    independent Clopper-Pearson) and must be the one printed, in its row."""
    from pathlib import Path

    from scipy.stats import binomtest

    root = Path(__file__).resolve().parents[2]
    by = {k: g["p_collision"] for k, g in _alert_groups().items()}
    assert by[("nominal_observed", "model")]["n"] == 30_000  # the full nominal run
    lines = (root / "README.md").read_text().splitlines()
    for label, case in PROTOCOL_CELLS.items():
        row = next(line for line in lines if line.startswith(f"| {label} |"))
        cells = [c.strip() for c in row.strip("|").split("|")][1:]
        for cell, source in zip(cells, ("observed", "broadcast_id"), strict=True):
            pc = by[(f"{case}_{source}", "model")]
            ci = binomtest(pc["k"], pc["n"]).proportion_ci(confidence_level=0.95, method="exact")
            assert cell == f"{pc['k']} in {pc['n']:,}: {pc['k'] / pc['n']:.4f} [{ci.low:.4f}, {ci.high:.4f}]", label


PROTOCOL_TARGETS = {("nominal", "observed"): 1e-3, ("nominal", "broadcast_id"): 3e-4,
                    ("straight", "observed"): 1e-2, ("straight", "broadcast_id"): 1e-2,
                    ("orca", "observed"): 1e-2, ("orca", "broadcast_id"): 1e-2,
                    ("latency_200ms", "observed"): 1e-2, ("latency_200ms", "broadcast_id"): 1e-2}
"""The README's "all met": each safety cell's target on the upper end of its 95 % interval
(docs/safety.md, "The hedge protocol at its any-peer R_req")."""


def test_readme_safety_targets_are_met_by_the_committed_counts():
    """The upper bound of every cell, recomputed with scipy from the committed counts, is within its
    target, as the README says; a campaign that adds a collision past a target fails here."""
    from pathlib import Path

    from scipy.stats import binomtest

    root = Path(__file__).resolve().parents[2]
    assert "all met:" in (root / "README.md").read_text()
    by = {k: g["p_collision"] for k, g in _alert_groups().items()}
    for (case, source), target in PROTOCOL_TARGETS.items():
        pc = by[(f"{case}_{source}", "model")]
        high = binomtest(pc["k"], pc["n"]).proportion_ci(confidence_level=0.95, method="exact").high
        assert high <= target, (case, source, pc["k"], pc["n"], high)
