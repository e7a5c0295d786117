"""The physical limit (drake_ca.evaluation.limit): bounds, the README path, verification."""

from __future__ import annotations

import contextlib
import io
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from drake_ca.core.config import EncounterConfig
from drake_ca.evaluation.limit import (
    START_FAMILIES,
    kinematic_bound,
    physical_limit,
    physical_limits,
)
from drake_ca.evaluation.limit_vertical import vertical_split_range

MODEL_R_STAR_HEAD_ON_M = 19.6
"""The smaller of the two models' head-on r* (pd 19.6 m, flatness 22.07 m; docs/agile.md)."""
VERTICAL_SPLIT_HEAD_ON_M = 10.22
"""Issue 16's closed form: one UAV climbs at 7 g, the other falls at 1 g, both level (head-on)."""
COLLOCATION_TOLERANCE_M = 0.01
"""Slack for the limit against the vertical split: the fallback flies at 1 mm more separation."""


@pytest.mark.parametrize("angle", [0.0, -5.0, 180.5, 360.0])
def test_angle_out_of_range_names_angle_and_range(angle):
    with pytest.raises(ValueError, match=r"angle_deg=.*\(0, 180\]"):
        physical_limit(angle)
    with pytest.raises(ValueError, match=r"angle_deg=.*\(0, 180\]"):
        physical_limits([90.0, angle])


def test_unknown_start_family_names_the_setting():
    with pytest.raises(ValueError, match=r"start_families=\('dc',\).*perpendicular"):
        physical_limit(90.0, start_families=("dc",))
    with pytest.raises(ValueError, match="start_families"):
        physical_limit(90.0, start_families=())


def test_kinematic_bound_closed_form():
    cfg = EncounterConfig()
    # Head-on, d_col and no margin: 33.34 m/s x (0.1 s + sqrt(1.42 / (sqrt(63) g))) = 7.84 m.
    assert kinematic_bound(180.0, separation_m=cfg.collision_distance_m) == pytest.approx(7.836, abs=1e-3)
    a = cfg.vehicle.gravity_m_s2 * math.sqrt(63.0)
    expected = 2 * cfg.speed_m_s * (cfg.reaction_time_s + math.sqrt(cfg.required_separation_m / a))
    assert kinematic_bound(180.0) == pytest.approx(expected, rel=1e-12)
    # Small angles: never below the separation kept through the reaction time.
    w5 = 2 * cfg.speed_m_s * math.sin(math.radians(2.5))
    assert kinematic_bound(5.0) == pytest.approx(cfg.required_separation_m + w5 * cfg.reaction_time_s)
    bounds = kinematic_bound(np.array([5.0, 90.0, 180.0]))
    assert np.all(np.diff(bounds) > 0.0)


@pytest.fixture(scope="module")
def head_on():
    """``drake-ca limit --angle 180 --json`` as the README runs it: every default start family.

    The kept solution need not be the last one solved: this is the path that once lost the
    winning start's plants.
    """
    from drake_ca.cli.main import main

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        status = main(["limit", "--angle", "180", "--json"])
    assert status == 0
    lines = out.getvalue().splitlines()
    assert len(lines) == 1
    return SimpleNamespace(**json.loads(lines[0]))


@pytest.mark.slow
def test_head_on_limit_between_bound_and_model(head_on):
    assert head_on.kinematic_bound_m <= head_on.r_limit_m < MODEL_R_STAR_HEAD_ON_M
    assert head_on.kinematic_bound_dcol_m < head_on.kinematic_bound_m
    assert head_on.start_family in START_FAMILIES


@pytest.mark.slow
def test_head_on_limit_at_most_the_vertical_split(head_on):
    # The vertical split is an achievable range (flown in Drake), so the limit may not exceed it.
    assert vertical_split_range(180.0) == pytest.approx(VERTICAL_SPLIT_HEAD_ON_M, abs=0.01)
    assert head_on.r_limit_m <= VERTICAL_SPLIT_HEAD_ON_M + COLLOCATION_TOLERANCE_M
    assert 0.0 <= head_on.max_tilt_deg <= 180.0
    assert head_on.tilt_bound_deg is None
    assert head_on.plan in ("collocation", "vertical_split")


@pytest.mark.slow
def test_head_on_solution_verified_in_drake(head_on):
    # The open-loop Drake flight of the optimised rotor inputs keeps the required separation,
    # and stays on the collocation trajectory.
    assert head_on.min_separation_verified_m >= head_on.required_separation_m
    assert head_on.min_separation_collocation_m >= head_on.required_separation_m
    # The vertical+lateral solution rolls through 176 deg in 20 ms steps: the flight leaves the
    # plan by 11 mm (measured; 0.7 mm for the perpendicular one), yet its flown separation is
    # within 0.1 mm of the plan's. The flown separation above is the test that counts.
    assert head_on.simulation_deviation_m < 0.02
    assert not head_on.pitch_bound_active


@pytest.mark.slow
def test_limit_never_below_kinematic_bound_nor_above_the_model_at_90():
    res = physical_limit(90.0, start_families=("perpendicular",))
    assert res.kinematic_bound_m <= res.r_limit_m < 16.47  # pd model's r* at 90 deg
    assert res.min_separation_verified_m >= res.required_separation_m


def test_cli_limit_bad_angle_is_one_line_exit_2(capsys):
    from drake_ca.cli.main import main

    assert main(["limit", "--angle", "200"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "angle_deg" in err and "(0, 180]" in err
    assert main(["limit"]) == 2


def test_range_comparison_figure_draws_the_limit_rows(tmp_path, monkeypatch):
    """The figure shows the limit rows' r_limit_m and kinematic_bound_m at their angles."""
    import drake_ca.evaluation.figures as figures

    drawn = {}
    real_save = figures.savefig_atomic

    def capture(fig, out, **kwargs):
        drawn.update({line.get_label(): (list(line.get_xdata()), list(line.get_ydata()))
                      for line in fig.axes[0].get_lines()})
        return real_save(fig, out, **kwargs)

    monkeypatch.setattr(figures, "savefig_atomic", capture)
    rows = [{"angle_deg": a, "model_r_star_m": a / 9, "offline_r_star_m": a / 10} for a in (5.0, 90.0, 180.0)]
    limits = [{"angle_deg": 90.0, "r_limit_m": 7.2, "kinematic_bound_m": 5.6},
              {"angle_deg": 180.0, "r_limit_m": 10.1, "kinematic_bound_m": 8.0}]
    out = figures.plot_range_comparison(
        rows, pd_rows=rows, orca=[{"angle_deg": 90.0, "required_range_m": 9.4}],
        orca_pd=[{"angle_deg": 5.0, "required_range_m": None}], limits=limits, out=tmp_path / "cmp.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert drawn["physical limit (DirectCollocation)"] == ([90.0, 180.0], [7.2, 10.1])
    assert drawn["kinematic bound"] == ([90.0, 180.0], [5.6, 8.0])
    assert drawn["ORCA on flatness"] == ([90.0], [9.4])
    assert drawn["ORCA on pd"] == ([], [])  # a row without a required range is not drawn
