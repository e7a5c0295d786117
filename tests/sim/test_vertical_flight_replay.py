"""Vertical (vc) flights in the replays and figures: plans drawn at their altitude, a side view."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.trajectories import PiecewisePolynomial

from drake_ca.core.paths import REPO_ROOT
from drake_ca.core.vertical.plan import VerticalManeuverBatch
from drake_ca.evaluation.figures import (
    ALTITUDE_PANEL_THRESHOLD_M,
    altitude_varies,
    plot_trajectories,
    read_trajectory,
    write_report_figures,
)
from drake_ca.sim.replay import EXTERNAL_URL, _plan_points
from drake_ca.sim.simulation import simulate
from drake_ca.systems.uav import DEFAULT_ALTITUDE_M
from tests.legacy_vc import legacy_vc

BAND = legacy_vc(altitude_band_m=5.0)
LATERAL_CSV = REPO_ROOT / "training" / "report-pd" / "trajectory_180deg.csv"


@pytest.fixture(scope="module")
def vertical_flight(tmp_path_factory):
    out = tmp_path_factory.mktemp("vc")
    res = simulate(angle_deg=180.0, range_m=25.70, policy=VerticalManeuverBatch([0.81], config=BAND),
                   encounter_config=BAND, log_csv=out / "log.csv")
    return res, out


def test_replay_plan_points_follow_a_3_row_plan_in_z(vertical_flight):
    res, _ = vertical_flight
    plan = res.plans["b"]  # the climber (role +1) of a head-on pair
    assert plan.rows() == 3
    pts = _plan_points(plan, 123.0, plan.start_time(), plan.end_time())  # the altitude is not used
    assert pts.shape == (3, 400)
    assert pts[2].max() == pytest.approx(DEFAULT_ALTITUDE_M + 0.81, abs=2e-3)
    assert pts[2, 0] == pytest.approx(DEFAULT_ALTITUDE_M, abs=1e-9)


def test_a_lateral_plan_is_still_drawn_at_the_cruise_altitude():
    line = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.array([[0.0, 16.67], [0.0, 0.0]]))
    pts = _plan_points(line, 10.0, 0.0, 1.0)
    assert np.all(pts[2] == 10.0)


def test_trajectory_figure_is_a_side_view_for_a_vertical_flight(vertical_flight, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    _, out = vertical_flight
    tr = read_trajectory(out / "log.csv")
    climb = max(tr["za"].max(), tr["zb"].max()) - DEFAULT_ALTITUDE_M  # the climber's 0.81 m
    assert climb == pytest.approx(0.81, abs=0.01) and altitude_varies({180.0: tr})
    axes = plot_trajectories({180.0: tr})
    fig = axes[0].figure
    assert len(fig.axes) == 1 and fig.axes[0].get_ylabel() == "altitude z (m)"
    assert "along-track" in fig.axes[0].get_xlabel()
    assert max(np.max(line.get_ydata()) for line in fig.axes[0].get_lines()) == pytest.approx(climb + DEFAULT_ALTITUDE_M)
    plt.close(fig)
    files = write_report_figures(tmp_path, [], trajectories={180.0: tr})
    assert any(f.endswith("trajectories_10_180.png") for f in files)


def test_lateral_trajectory_figure_keeps_its_one_row():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr = read_trajectory(LATERAL_CSV)  # the committed pd model's head-on flight (0.11 m ripple)
    assert 0.05 < np.ptp(tr["za"]) < ALTITUDE_PANEL_THRESHOLD_M
    assert not altitude_varies({180.0: tr})
    axes = plot_trajectories({180.0: tr})
    assert len(axes[0].figure.axes) == 1 and axes[0].get_ylabel() == "y (m)"
    plt.close(axes[0].figure)


def test_vertical_replay_html_is_written_self_contained(tmp_path):
    html = tmp_path / "vc.html"
    simulate(angle_deg=90.0, range_m=18.18, policy=VerticalManeuverBatch([0.81], config=BAND),
             encounter_config=BAND, html=html)
    text = html.read_text()
    assert len(text) > 10_000 and not EXTERNAL_URL.search(text)
