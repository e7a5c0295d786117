"""Offline optimum: the three methods agree, and it bounds every policy's r* from below."""

import json

import numpy as np
import pytest

from drake_ca.cli.main import main
from drake_ca.core.detection import detection_ranges
from drake_ca.core.policy import DC, SC, FixedManeuver
from drake_ca.evaluation.offline import (
    ManeuverBatch,
    grid_optimum,
    nlopt_optimum,
    offline_optimum,
    pso_optimum,
)
from drake_ca.flyability.spec import load_flyability

AGREE_M = 0.02
"""The three methods' optima agree to 2 cm (measured: < 2 mm at 10, 90, 170 deg)."""


@pytest.fixture(scope="module")
def grid():
    return {r.angle_deg: r for r in grid_optimum([10.0, 90.0, 170.0], points=201)}


def test_maneuver_batch_matches_fixed_maneuver():
    fly = load_flyability("default")
    angles = np.array([30.0, 120.0])
    batch = detection_ranges(ManeuverBatch([SC, DC], [2.0, 12.0]), angles, flyability=fly).r_star_m
    for p, (s, m) in enumerate([(SC, 2.0), (DC, 12.0)]):
        single = detection_ranges(FixedManeuver(s, m), angles, flyability=fly).r_star_m[0]
        np.testing.assert_allclose(batch[p], single, rtol=0, atol=1e-12)


def test_per_angle_magnitudes():
    fly = load_flyability("default")
    angles = np.array([30.0, 120.0])
    diag = detection_ranges(ManeuverBatch(np.full((1, 2), DC), [[12.0, 6.0]]), angles, flyability=fly).r_star_m[0]
    assert diag[0] == detection_ranges(FixedManeuver(DC, 12.0), [30.0], flyability=fly).r_star_m[0, 0]
    assert diag[1] == detection_ranges(FixedManeuver(DC, 6.0), [120.0], flyability=fly).r_star_m[0, 0]


@pytest.mark.slow
@pytest.mark.parametrize("angle", [10.0, 90.0, 170.0])
def test_pso_and_nlopt_agree_with_grid(grid, angle):
    g = grid[angle]
    pso = pso_optimum(angle, seed=0)
    nl = nlopt_optimum(angle, max_evals=60)
    for other in (pso, nl):
        assert abs(other.r_star_m - g.r_star_m) <= AGREE_M, (other, g)
    assert pso.evaluations == 60 * 21
    assert g.r_star_m < 400.0


@pytest.mark.slow
def test_grid_is_a_lower_bound_of_fixed_maneuvers(grid):
    fly = load_flyability("default")
    for angle, g in grid.items():
        for s, m in ((SC, 1.0), (SC, 4.0), (DC, 5.0), (DC, 20.0)):
            r = detection_ranges(FixedManeuver(s, m), [angle], flyability=fly).r_star_m[0, 0]
            assert g.r_star_m <= r + 1e-9


@pytest.mark.slow
def test_pso_is_deterministic():
    a, b = pso_optimum(45.0, seed=3, population=10, iterations=3), pso_optimum(45.0, seed=3, population=10, iterations=3)
    assert (a.strategy, a.magnitude, a.r_star_m) == (b.strategy, b.magnitude, b.r_star_m)


def test_bad_inputs():
    with pytest.raises(ValueError, match="method="):
        offline_optimum(90.0, method="simplex")
    with pytest.raises(ValueError, match="angle_deg=200"):
        offline_optimum(200.0)
    with pytest.raises(ValueError, match="points="):
        grid_optimum([90.0], points=1)


@pytest.mark.slow
def test_cli_json(capsys):
    assert main(["offline", "--angle", "90", "--method", "grid", "--points", "51", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= {"angle_deg", "strategy", "magnitude", "r_star_m", "evaluations", "wall_time_s", "method"}
    assert out["method"] == "grid" and out["strategy"] in ("sc", "dc")


@pytest.mark.parametrize("args,needle", [(["--angle", "0"], "angle_deg=0"), (["--angle", "90", "--method", "x"], "method=")])
def test_cli_errors(capsys, args, needle):
    assert main(["offline", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]
