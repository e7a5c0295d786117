"""Encounter runner: collisions, tracking, agreement with the geometric model, replay, CLI."""

from __future__ import annotations

import csv
import json
import math
import re

import numpy as np
import pytest

from drake_ca.cli.main import main as cli_main
from drake_ca.core.config import EncounterConfig
from drake_ca.core.network import random_initial_genome, save_network
from drake_ca.core.policy import DC, SC, FixedManeuver
from drake_ca.sim.diagrams import write_diagrams
from drake_ca.sim.simulation import simulate

CONFIG = EncounterConfig()


def _geo(angle, r, strategy, magnitude):
    from drake_ca.core.encounter import standard_encounter
    from drake_ca.core.maneuvers import decision_context, plan_encounter
    from drake_ca.core.separation import minimum_separation

    enc = standard_encounter(angle, r, speed_m_s=CONFIG.speed_m_s)
    ctx = decision_context(enc, detection_range_m=r, config=CONFIG)
    return float(minimum_separation(plan_encounter(ctx, strategy, magnitude)))


def test_far_too_small_detection_range_collides():
    r = simulate(angle_deg=90.0, range_m=2.0, policy=FixedManeuver(DC, 30.0))
    assert r.collided and r.min_separation_m < 0.1
    assert r.t_closest_s == pytest.approx(1.0 + 2.0 / (2 * math.sin(math.pi / 4)) / 16.67,
                                          abs=1e-3)


def test_dc_30_flyable_maneuver_tracked_within_10_cm():
    # 90 deg, r = 60 m: t3 = 42.4 m / V = 2.55 s, tau = 2.45 s.
    r = simulate(angle_deg=90.0, range_m=60.0, policy=FixedManeuver(DC, 30.0))
    tau = r.decisions["a"].breaks_s[2] - r.decisions["a"].breaks_s[1]
    assert tau >= 2.0
    assert max(r.max_tracking_error_m.values()) < 0.1
    assert not r.collided


# Drake-vs-geometry agreement (m). Measured over the cases below: flatness 1.1e-4 m, pd up to
# 0.122 m (DC 20 deg head-on). The default controller's must be tighter than the 0.1 m planning
# margin it justifies; pd's is not (the margin would have to grow to 0.13 m for pd, docs/agile.md).
AGREEMENT_M = {"flatness": 1e-3, "pd": 0.13}


def test_default_controller_agreement_is_tighter_than_the_planning_margin():
    from drake_ca.systems.uav import DEFAULT_CONTROLLER

    assert DEFAULT_CONTROLLER == "flatness"
    assert AGREEMENT_M[DEFAULT_CONTROLLER] < EncounterConfig().separation_margin_m


@pytest.mark.parametrize("controller", ["flatness", "pd"])
@pytest.mark.parametrize("angle,strategy,magnitude", [
    (90.0, DC, 30.0), (45.0, SC, 5.0), (180.0, DC, 20.0)])
@pytest.mark.slow
def test_agrees_with_geometric_model(angle, strategy, magnitude, controller):
    r = simulate(angle_deg=angle, range_m=60.0, policy=FixedManeuver(strategy, magnitude), controller=controller)
    assert max(r.max_tracking_error_m.values()) < 0.355  # flyable
    assert r.min_separation_m == pytest.approx(_geo(angle, 60.0, strategy, magnitude), abs=AGREEMENT_M[controller])


@pytest.mark.slow
@pytest.mark.parametrize("angle", [10.0, 45.0, 90.0, 135.0, 180.0])
@pytest.mark.parametrize("strategy,magnitude", [(DC, 30.0), (SC, 5.0)])
@pytest.mark.parametrize("controller", ["flatness", "pd"])
def test_agrees_with_geometric_model_table(angle, strategy, magnitude, controller):
    r = simulate(angle_deg=angle, range_m=60.0, policy=FixedManeuver(strategy, magnitude), controller=controller)
    assert max(r.max_tracking_error_m.values()) < 0.355
    assert r.min_separation_m == pytest.approx(_geo(angle, 60.0, strategy, magnitude), abs=AGREEMENT_M[controller])


@pytest.mark.slow
def test_replay_html_is_self_contained(tmp_path):
    path = tmp_path / "replay.html"
    simulate(angle_deg=90.0, range_m=30.0, policy=FixedManeuver(DC, 20.0), html=path)
    html = path.read_text(encoding="utf-8")
    assert len(html) > 1_000_000
    assert "data:" in html or "base64" in html
    assert not re.search(r"<script[^>]+src\s*=\s*[\"']?(https?:)?//", html, re.I)
    assert not re.search(r"<link[^>]+href\s*=\s*[\"']?(https?:)?//", html, re.I)
    assert not list(tmp_path.glob("*.tmp"))


def test_log_csv_columns(tmp_path):
    path = tmp_path / "log.csv"
    r = simulate(angle_deg=60.0, range_m=30.0, policy=FixedManeuver(SC, 2.0), t_end_s=2.0,
                 log_csv=path)
    rows = list(csv.reader(path.open()))
    assert rows[0] == ["t"] + [f"{k}_{q}" for k in "ab" for q in ("x", "y", "z", "vx", "vy", "vz")]
    assert len(rows) - 1 == len(r.times_s)
    assert float(rows[-1][0]) == pytest.approx(2.0)


def test_cli_json_prints_one_object(capsys, tmp_path):
    net = tmp_path / "net.json"
    save_network(net, random_initial_genome(1))
    for args in (["--strategy", "dc", "--magnitude", "15"], ["--policy", str(net)]):
        assert cli_main(["simulate", "--angle", "90", "--range", "40", "--t-end", "3",
                         "--json", *args]) == 0
        doc = json.loads(capsys.readouterr().out)
        assert {"min_separation_m", "collided", "t_closest_s", "max_tracking_error_m",
                "decisions", "sim_time_s", "wall_time_s"} <= set(doc)
        assert set(doc["max_tracking_error_m"]) == {"a", "b"}


@pytest.mark.parametrize("kwargs,match", [
    (dict(angle_deg=float("nan")), "angle_deg"),
    (dict(angle_deg=0.0), "angle_deg"),
    (dict(angle_deg=190.0), "angle_deg"),
    (dict(range_m=0.0), "range_m"),
    (dict(range_m=-3.0), "range_m"),
    (dict(range_m=float("nan")), "range_m"),
    (dict(policy="/nonexistent/net.json"), "does not exist"),
    (dict(policy=42), "policy"),
    (dict(t_end_s=-1.0), "t_end_s"),
])
def test_bad_inputs_raise_value_error(kwargs, match):
    args = dict(angle_deg=90.0, range_m=30.0, policy=FixedManeuver(DC, 10.0))
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        simulate(**args)


def test_malformed_policy_file(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="bad.json"):
        simulate(angle_deg=90.0, range_m=30.0, policy=bad)
    bad.write_text(json.dumps({"schema": "something else"}))
    with pytest.raises(ValueError, match="schema"):
        simulate(angle_deg=90.0, range_m=30.0, policy=str(bad))


def test_cli_rejects_bad_policy_arguments(capsys):
    assert cli_main(["simulate", "--angle", "90", "--range", "30"]) == 2
    assert "policy is required" in capsys.readouterr().err
    assert cli_main(["simulate", "--angle", "90", "--range", "30", "--strategy", "dc",
                     "--magnitude", "45"]) == 2
    assert "magnitude" in capsys.readouterr().err


def test_write_diagrams(tmp_path):
    paths = write_diagrams(tmp_path)
    names = {p.name for p in paths}
    assert {"uav.dot", "encounter.dot"} <= names
    text = (tmp_path / "encounter.dot").read_text()
    assert "uav_a_decision" in text and "uav_b_decision" in text


def test_logged_tracking_error_equals_a_per_step_monitor():
    # The per-step loggers sample exactly where a monitor would, with the same arithmetic.
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import EventStatus

    from drake_ca.core.encounter import standard_encounter
    from drake_ca.sim.flight import fly
    from drake_ca.systems.world import MakeEncounterDiagram

    # pd: its tracking error is large enough (> 5 cm) for the comparison to mean something.
    diagram, h = MakeEncounterDiagram(controller="pd", policy=FixedManeuver(DC, 30.0),
                                      decision_trigger="witness")
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    headings = h.SetEncounter(context, encounter=standard_encounter(90.0, 40.0, speed_m_s=16.67).at(-1.0),
                              detection_range_m=40.0)
    seen = {"a": 0.0, "b": 0.0}
    samples = [0]

    def monitor(root):
        samples[0] += 1
        for key, uav in h.uav.items():
            x = uav.plant.GetMyContextFromRoot(root).get_continuous_state_vector()
            ref = uav.reference_port.Eval(uav.source.GetMyContextFromRoot(root))
            e = math.sqrt((x[0] - ref[0]) ** 2 + (x[1] - ref[1]) ** 2 + (x[2] - ref[2]) ** 2)
            seen[key] = max(seen[key], e)
        return EventStatus.Succeeded()

    simulator.set_monitor(monitor)
    flight = fly(simulator, h, headings_rad=headings, t_end_s=6.0, context_accuracy=1e-3)
    assert flight.max_tracking_error_m == seen
    assert seen["a"] > 0.05  # the maneuver is under way
    times = h.logger["a"].FindLog(context).sample_times()
    assert len(times) == samples[0]
    assert np.all(np.diff(times) > 0.0)


def test_samples_are_at_most_the_log_period_apart():
    r = simulate(angle_deg=90.0, range_m=40.0, policy=FixedManeuver(DC, 30.0), t_end_s=4.0)
    gaps = np.diff(r.times_s)
    assert r.times_s[0] == 0.0 and r.times_s[-1] == pytest.approx(4.0)
    assert gaps.max() <= 0.05 + 1e-12
    assert np.median(gaps) < 0.02  # the maneuver is sampled at every (short) step


def test_default_accuracy_agrees_with_1e_3():
    # Integrator accuracy 1e-2 (default) vs 1e-3: same decision instant (witness isolation at
    # 1e-3 either way), d_min and tracking error to well under a millimetre.
    kw = dict(angle_deg=135.0, range_m=60.0, policy=FixedManeuver(DC, 30.0))
    fast, tight = simulate(**kw), simulate(**kw, accuracy=1e-3)
    assert fast.decisions["a"].time_s == pytest.approx(tight.decisions["a"].time_s, abs=1e-5)
    assert fast.min_separation_m == pytest.approx(tight.min_separation_m, abs=1e-3)
    for key in ("a", "b"):
        assert fast.max_tracking_error_m[key] == pytest.approx(tight.max_tracking_error_m[key],
                                                               abs=1e-3)


def test_bad_driver_and_trigger():
    from drake_ca.systems.world import MakeEncounterDiagram

    with pytest.raises(ValueError, match="driver_b='sometimes'"):
        MakeEncounterDiagram(drivers=("decision", "sometimes"), policy=FixedManeuver(DC, 30.0))
    with pytest.raises(ValueError, match="decision_trigger"):
        MakeEncounterDiagram(policy=FixedManeuver(DC, 30.0), decision_trigger="sometimes")
    with pytest.raises(ValueError, match="policy"):
        MakeEncounterDiagram(drivers=("decision", "straight"))
