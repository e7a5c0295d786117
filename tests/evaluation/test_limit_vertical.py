"""The vertical split (drake_ca.evaluation.limit_vertical), the limit's starts and its fallback.

Expected ranges are the issue's table (issue 16 item 4), derived independently of this code:
one UAV climbs at 7 g (rotors at 2 m g), the other falls at 1 g (rotors at 0), both level, from
the end of the 0.1 s reaction time, 16.67 m/s each, required separation 1.52 m.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import drake_ca.evaluation.limit as limit
from drake_ca.core.config import EncounterConfig
from drake_ca.evaluation.limit_flight import tilt_deg
from drake_ca.evaluation.limit_starts import START_FAMILIES, initial_guess, layout
from drake_ca.evaluation.limit_vertical import fly_vertical_split, vertical_split_range

ISSUE_TABLE_M = {5.0: 1.76, 30.0: 3.39, 60.0: 5.52, 90.0: 7.44, 120.0: 8.94, 150.0: 9.90, 180.0: 10.22}


@pytest.mark.parametrize(("angle", "expected"), sorted(ISSUE_TABLE_M.items()))
def test_vertical_split_range_matches_the_issue_table(angle, expected):
    assert vertical_split_range(angle) == pytest.approx(expected, abs=0.01)


def test_vertical_split_range_broadcasts_and_grows_with_angle():
    angles = np.array(sorted(ISSUE_TABLE_M))
    r = vertical_split_range(angles)
    assert r.shape == angles.shape
    assert np.allclose(r, [ISSUE_TABLE_M[a] for a in angles], atol=0.01)
    assert np.all(np.diff(r) > 0.0)


def test_vertical_split_range_head_on_by_brute_force_time_grid():
    # Independent check of the exact minimum: a dense time grid at the reported range and 1 cm
    # below it (8 g relative vertical acceleration, closing at 2 V).
    cfg = EncounterConfig()
    r = vertical_split_range(180.0)
    w, a = 2.0 * cfg.speed_m_s, 8.0 * 9.81
    tau = np.linspace(0.0, 1.0, 1_000_001)

    def min_sep(rr):
        return np.min(np.hypot(rr - w * (cfg.reaction_time_s + tau), 0.5 * a * tau**2))

    assert min_sep(r) == pytest.approx(1.52, abs=1e-5)
    assert min_sep(r - 0.01) < 1.52


def test_more_thrust_needs_less_range_and_bad_inputs_name_the_setting():
    assert vertical_split_range(180.0, climb_accel_m_s2=100.0) < vertical_split_range(180.0)
    with pytest.raises(ValueError, match=r"angle_deg=.*\(0, 180\]"):
        vertical_split_range(0.0)
    with pytest.raises(ValueError, match=r"separation_m=-1 is outside the allowed range \(0, inf\)"):
        vertical_split_range(90.0, separation_m=-1.0)


@pytest.mark.parametrize("angle", [5.0, 90.0, 180.0])
def test_vertical_split_flown_in_drake_keeps_the_separation(angle):
    cfg = EncounterConfig()
    r = vertical_split_range(angle, separation_m=cfg.required_separation_m + limit.FALLBACK_MARGIN_M)
    flight = fly_vertical_split(angle, r)
    assert flight.min_separation_verified_m >= cfg.required_separation_m
    assert flight.simulation_deviation_m < 1e-6  # level, equal rotors: the closed form exactly
    assert flight.max_tilt_deg < 1e-6
    assert flight.separation_growing_at_end
    # 2 cm closer and the same maneuver is not enough.
    assert fly_vertical_split(angle, r - 0.02).min_separation_verified_m < cfg.required_separation_m


def test_start_families_are_the_four():
    assert START_FAMILIES == ("perpendicular", "braking", "vertical", "vertical+lateral")


def _guess(family, max_tilt_deg=None, angle=180.0):
    cfg = EncounterConfig()
    theta = math.radians(angle)
    headings, start = layout(theta, cfg.speed_m_s, cfg.reaction_time_s, False)
    times = np.linspace(0.0, 0.5, 26)
    return cfg, initial_guess(family, headings, start, 20.0, cfg, times, 1.0, max_tilt_deg)


def test_vertical_guess_is_level_with_a_climbing_and_b_descending():
    cfg, (states, inputs) = _guess("vertical")
    hover = cfg.vehicle.mass_kg * cfg.vehicle.gravity_m_s2 / 4.0
    for x in states:
        assert np.allclose(x[3:5], 0.0)  # level: roll and pitch zero at every knot
    assert inputs[0][:, 1] == pytest.approx(np.full(4, 0.9 * 2.0 * cfg.vehicle.mass_kg * 9.81))
    assert np.all(inputs[1][:, 1] < 0.5 * hover)
    assert np.allclose(inputs[0][:, -1], hover) and np.allclose(inputs[1][:, -1], hover)
    assert states[0][8, -1] > 0.0 > states[1][8, -1]  # A climbs, B descends


@pytest.mark.parametrize("family", START_FAMILIES)
def test_every_guess_respects_a_tilt_bound(family):
    _, (states, inputs) = _guess(family, max_tilt_deg=30.0, angle=90.0)
    for x in states:
        assert tilt_deg(x).max() <= 30.0 + 1e-9
    for u in inputs:
        assert np.all((u >= 0.0) & (u <= 2.0 * 9.81 + 1e-12))


def test_vertical_lateral_guess_tilts_apart_and_climbs_apart():
    _, (states, _) = _guess("vertical+lateral")
    assert 40.0 < tilt_deg(states[0][:, 1:2])[0] < 50.0
    assert states[0][2, -1] > states[1][2, -1]
    # A pushes to one side of the relative velocity, B to the other (head-on: along world y).
    assert states[0][1, -1] * states[1][1, -1] < 0.0


@pytest.mark.parametrize("bad", [0.0, -5.0, 90.0, 95.0, math.nan])
def test_bad_tilt_bound_names_the_setting_and_range(bad):
    with pytest.raises(ValueError, match=r"max_tilt_deg=.*(\(0, 90\)|finite)"):
        limit.physical_limit(180.0, max_tilt_deg=bad)


@pytest.mark.parametrize("bad", ["0", "95"])
def test_cli_bad_tilt_bound_is_one_line_exit_2(capsys, bad):
    from drake_ca.cli.main import main

    assert main(["limit", "--angle", "180", "--max-tilt-deg", bad]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "max_tilt_deg" in err and "(0, 90)" in err


def test_fallback_reports_the_verified_vertical_split_when_no_start_succeeds(monkeypatch):
    def no_plan(*args, **kwargs):
        raise RuntimeError("gimbal lock")  # what a failed start raises inside the solver loop

    monkeypatch.setattr(limit, "solve_once", no_plan)
    res = limit.physical_limit(180.0, max_tilt_deg=30.0)
    assert res.plan == "vertical_split" and res.start_family == "vertical"
    assert res.r_limit_m == pytest.approx(ISSUE_TABLE_M[180.0], abs=0.01)
    assert res.r_limit_m >= res.vertical_split_range_m
    assert res.min_separation_verified_m >= res.required_separation_m
    assert res.max_tilt_deg == 0.0 and res.tilt_bound_deg == 30.0
    assert set(res.as_dict()) >= {"r_limit_m", "start_family", "max_tilt_deg", "tilt_bound_deg",
                                  "max_tilt_flown_deg", "plan", "vertical_split_range_m"}
