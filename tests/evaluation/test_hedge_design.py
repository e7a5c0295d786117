"""The hedge protocol's closed-form timelines (drake_ca.evaluation.hedge_design).

Expected values are hand arithmetic from the committed model's constants (g = 9.81 m/s^2, pushes
5 g up and 0.9 g down, reaction 0.1 s, latency 0.05 s + sensor period 0.01 s, the 0.5 m/s climb
rate threshold, d_col 1.42 m + 0.1 m margin, the +-8 m band and brake ratio 6), the issue's
figures, and three independent implementations: late_recovery's timelines, the vertical split's
range (limit_vertical) and the committed model's measured R_req table."""

import math

import numpy as np
import pytest

from drake_ca.core.paths import REPO_ROOT
from drake_ca.core.vertical.escape import plan_escape
from drake_ca.evaluation.campaign.config import load_campaign_config, model_encounter_config
from drake_ca.evaluation.hedge_design import (
    ANGLES_DEG,
    Protocol,
    Timing,
    altitude,
    case_commands,
    case_times,
    design_table,
    held,
    learn_time,
    min_separation,
    sweep_levels,
    time_needed,
)
from drake_ca.evaluation.late_recovery import late_recoveries
from drake_ca.evaluation.limit_vertical import vertical_split_range
from drake_ca.evaluation.required_range import load_required_range
from tests.legacy_vc import legacy_vc

CFG = model_encounter_config(load_campaign_config(REPO_ROOT / "training/campaign_vertical/config.toml"))
RR = load_required_range(REPO_ROOT / "training/models/agent_best.json")
G, UP, DOWN, REACT = 9.81, 5.0 * 9.81, 0.9 * 9.81, 0.1
HEAD_ON = 2 * 16.67  # closing speed head-on at the cruise speed
IDEAL = Timing(monitor_lag_s=0.0)
ISSUE = dict(band_m=math.inf, speed_m_s=16.67, timing=IDEAL)  # the issue's convention
DESIGN = dict(band_m=(8.0, 20.0))  # R_req's speed range, the 30 ms monitor, a 20 m up band


def test_the_committed_constants_are_the_ones_the_hand_numbers_use():
    assert (CFG.max_push_g, CFG.descent_push_g, CFG.reaction_time_s, CFG.collision_distance_m) == (5.0, 0.9, 0.1, 1.42)
    assert (CFG.altitude_band_m, CFG.brake_ratio, CFG.required_separation_m, CFG.vehicle.gravity_m_s2) == (8.0, 6.0, 1.52, G)
    t = Timing()
    assert (t.latency_s, t.sensor_period_s, t.monitor_lag_s, t.threshold_m_s) == (0.05, 0.01, 0.03, 0.5)


def test_altitude_by_hand():
    t = np.array([0.0, 0.1, 0.3, 0.5])
    assert altitude([(0.0, UP)], t) == pytest.approx(0.5 * UP * t**2, abs=1e-12)
    assert altitude([(REACT, UP)], t) == pytest.approx(0.5 * UP * np.maximum(t - REACT, 0.0) ** 2, abs=1e-12)
    # 2.5 g from 0.1 s, then 5 g from 0.26 s: at 0.4 s
    z1, v1 = 0.5 * 2.5 * G * 0.16**2, 2.5 * G * 0.16
    assert altitude([(REACT, 2.5 * G), (0.26, UP)], 0.4) == pytest.approx(z1 + v1 * 0.14 + 0.5 * UP * 0.14**2, abs=1e-12)


def test_the_band_cut_by_hand_and_as_the_escape_plans_it():
    # from rest: the push lasts sqrt(2 band / ((1 + kappa) a)) and braking at a / 6 stops at the band
    cmds = held([(REACT, UP)], 5.0, band_m=8.0, brake_ratio=6.0)
    cut = math.sqrt(2 * 8.0 / (7 * UP))
    assert cmds[1][0] == pytest.approx(REACT + cut, abs=1e-12) and cmds[1][1] == pytest.approx(-UP / 6)
    assert altitude(cmds, 10.0) == pytest.approx(8.0, abs=1e-9)
    # the escape planner cuts a push from a moving state (z 0.3 m, vz 4 m/s) at the same time;
    # 26.67 m/s^2 for 0.15 s from rest reaches that state
    esc = plan_escape(t0_s=0.0, z0_m=0.3, vz0_m_s=4.0, az0_m_s2=0.0, sense=1, push_m_s2=UP, brake_m_s2=UP / 6,
                      t_cpa_s=5.0, reaction_s=0.0, hold_s=0.5, cruise_altitude_m=0.0, band_m=8.0)
    mine = held([(0.0, 4.0 / 0.15), (0.15, UP)], 5.15, band_m=8.0, brake_ratio=6.0)
    assert mine[2][0] - 0.15 == pytest.approx(esc.brake_start_s, abs=1e-9)
    # the push ends at the closest approach when that comes first
    assert held([(REACT, UP)], 0.25, band_m=8.0, brake_ratio=6.0)[1][0] == pytest.approx(0.25)
    # a plan that already ends at rest is flown as it is, and the descending side has its own band
    plan = [(REACT, -DOWN), (0.3, DOWN / 6), (1.5, 0.0)]
    assert held(plan, 0.2, band_m=8.0, brake_ratio=6.0) == plan
    assert held([(REACT, -DOWN)], 9.0, band_m=(1.0, 30.0), brake_ratio=6.0)[1][0] == pytest.approx(
        REACT + math.sqrt(2 * 1.0 / (7 * DOWN)), abs=1e-12)


def test_min_separation_by_hand():
    # both level: the miss; the vertical-only convention: the altitude difference at the closest approach
    assert min_separation([], [], t_cpa_s=1.0, closing_m_s=10.0, miss_m=0.7) == pytest.approx(0.7, abs=1e-12)
    own = [(REACT, UP)]
    assert min_separation(own, [], t_cpa_s=0.4, closing_m_s=math.inf) == pytest.approx(0.5 * UP * 0.3**2, abs=1e-12)
    # 3-D: against a dense time grid (the exact minimum is never above it, and within its step)
    for w, t_cpa in ((33.34, 0.35), (5.0, 0.6), (0.9, 2.0)):
        cmds = held([(REACT, 2.5 * G), (0.26, UP)], t_cpa, band_m=8.0, brake_ratio=6.0)
        peer = held([(REACT, -DOWN)], t_cpa, band_m=8.0, brake_ratio=6.0)
        t = np.linspace(0.0, t_cpa + 20.0, 400_001)
        dense = np.sqrt((w * (t_cpa - t)) ** 2 + (altitude(cmds, t) - altitude(peer, t)) ** 2).min()
        exact = min_separation(cmds, peer, t_cpa_s=t_cpa, closing_m_s=w)
        assert exact <= dense + 1e-12 and dense - exact < 1e-5


def test_the_issues_figures_for_a_uav_alone_head_on():
    """Climbing alone at 5 g: 0.41 s to go, 13.6 m, 1.35 x the limit's 10.096 m; descending alone
    at 0.9 g: 0.73 s, 24.3 m, 2.41 x; both at d_col (1.42 m) in 3-D, the 60 ms of latency and period
    added. With the 0.1 m margin (R_req's requirement) the climb needs 0.417 s."""
    kw = dict(closing_m_s=HEAD_ON, band_m=math.inf, brake_ratio=6.0)
    climb = time_needed([([(REACT, UP)], [])], required_m=1.42, **kw) + 0.06
    fall = time_needed([([(REACT, -DOWN)], [])], required_m=1.42, **kw) + 0.06
    assert climb == pytest.approx(0.408, abs=0.002) and climb * HEAD_ON == pytest.approx(13.6, abs=0.05)
    assert climb * HEAD_ON / 10.096 == pytest.approx(1.35, abs=0.005)
    assert fall == pytest.approx(0.730, abs=0.002) and fall * HEAD_ON == pytest.approx(24.3, abs=0.1)
    assert fall * HEAD_ON / 10.096 == pytest.approx(2.41, abs=0.005)
    # at the closest approach alone it is the hand formula t_r + sqrt(2 d / a)
    only_cpa = time_needed([([(REACT, UP)], [])], required_m=1.42, closing_m_s=math.inf, band_m=math.inf,
                           brake_ratio=6.0)
    assert only_cpa == pytest.approx(REACT + math.sqrt(2 * 1.42 / UP), abs=1e-6)
    assert time_needed([([(REACT, UP)], [])], required_m=1.52, **kw) + 0.06 == pytest.approx(0.417, abs=0.002)


@pytest.mark.parametrize("angle", [30.0, 90.0, 180.0])
def test_the_vertical_split_range_of_limit_vertical(angle):
    """7 g up against a 1 g fall from the reaction time: w x t_cpa is limit_vertical's range."""
    w = 2 * 16.67 * math.sin(math.radians(angle) / 2)
    t = time_needed([([(REACT, 7 * G)], [(REACT, -G)])], closing_m_s=w, required_m=1.52, band_m=math.inf,
                    brake_ratio=6.0)
    assert w * t == pytest.approx(vertical_split_range(angle), abs=2e-3)


def test_the_committed_cases_are_late_recoverys_timelines():
    """late_recovery's convention: vertical separation at the closest approach, d_col, no lag, no band."""
    rec = late_recoveries(CFG, latency_s=0.05)
    times = case_times(Protocol(kind="committed", source="observed"), [180.0], config=CFG, timing=IDEAL,
                       band_m=math.inf, required_m=1.42, speed_m_s=math.inf)
    pairs = {"twin": "coherent", "straight_upper": "straight_peer_climber", "twin_both_upper": "roles_both_climb",
             "twin_both_lower": "roles_both_descend", "straight_lower": "straight_peer_descender"}
    for mine, theirs in pairs.items():
        assert times[mine][0] == pytest.approx(rec[theirs].separated_s, abs=1e-6), mine


def test_the_split_as_flown_escapes_after_the_monitors_grace_in_its_best_sense():
    """``split``: the lower role against a straight peer descends at 0.9 g from the reaction time;
    its monitor's first escape can come at its grace (0.1 s reaction + 2 x 0.5 m/s / 0.9 g + 50 ms
    latency + 5 sensor periods), one 30 ms check later, and pushes after the 0.1 s reaction, either
    way. Head-on at an infinite closing speed with no band, by hand: descending on reaches 1.52 m
    at 0.1 + sqrt(2 x 1.52 / 0.9 g); for 4 m, the climb from the escape wins."""
    split = Protocol(kind="split", source="observed", lower_g=0.0)
    sw = 0.1 + 2.0 * 0.5 / DOWN + 0.05 + 5 * 0.01 + 0.03 + 0.1
    alternatives = case_commands(split, CFG, timing=Timing(), band_m=math.inf)["straight_lower"]
    assert sorted(alternatives) == sorted([([(0.1, -DOWN), (pytest.approx(sw, abs=1e-12), UP)], []),
                                           ([(0.1, -DOWN), (pytest.approx(sw, abs=1e-12), -DOWN)], []),
                                           ([(0.1, -DOWN)], [])])
    head_on = dict(config=CFG, timing=Timing(), band_m=math.inf, speed_m_s=math.inf)
    t = case_times(split, [180.0], required_m=1.52, **head_on)
    assert t["straight_lower"][0] == pytest.approx(0.1 + math.sqrt(2 * 1.52 / DOWN), abs=1e-6)
    assert t["straight_upper"][0] == pytest.approx(0.1 + math.sqrt(2 * 1.52 / UP), abs=1e-6)
    # required 4 m: at the escape z = -DOWN (sw - 0.1)^2 / 2, vz = -DOWN (sw - 0.1); then 5 g up to +4 m
    z_s, v_s = -0.5 * DOWN * (sw - 0.1) ** 2, -DOWN * (sw - 0.1)
    h = (-v_s + math.sqrt(v_s * v_s + 2.0 * UP * (4.0 - z_s))) / UP
    assert sw + h < 0.1 + math.sqrt(2 * 4.0 / DOWN)  # the climb is sooner than the descent
    assert case_times(split, [180.0], required_m=4.0, **head_on)["straight_lower"][0] == pytest.approx(sw + h, abs=1e-6)
    committed = case_times(Protocol(kind="committed", source="observed"), ANGLES_DEG, config=CFG)
    assert case_times(split, ANGLES_DEG, config=CFG)["twin"] == pytest.approx(committed["twin"], abs=0.0)


def test_the_committed_twin_reproduces_the_measured_r_req_table():
    """The closed form at R_req's slowest speeds (10 m/s each) against the committed model's table
    (200 noisy draws per angle): within 1 % at 60-180 deg and 4 % at 30 deg, and above it at 5 deg,
    where R_req excludes 68 of 200 draws that no range saves."""
    t_go = design_table(Protocol(kind="committed", source="observed"), config=CFG)["twin"]["time_to_go_s"]
    measured = np.interp(ANGLES_DEG, RR.angles_deg, RR.time_to_go_s)
    rel = t_go / measured - 1.0
    assert np.all(np.abs(rel[2:]) < 0.01) and 0.0 < rel[1] < 0.04 and rel[0] > 0.0


def test_learn_times_by_hand():
    # broadcast roles: a 5 g climber against a level peer, 0.160 s ideal, 0.190 s with the 30 ms monitor
    assert learn_time([UP], reaction_s=REACT, timing=IDEAL) == pytest.approx(0.1 + 0.5 / UP + 0.05, abs=1e-12)
    assert learn_time([UP], reaction_s=REACT, timing=Timing()) == pytest.approx(0.1 + 0.5 / UP + 0.08, abs=1e-12)
    # observed roles, hedge 2.5 g: 5 g, 2.5 g and level are 2.5 g apart: 0.170 s (the issue's 0.16-0.17 s)
    assert learn_time([UP - 2.5 * G, 2.5 * G, UP], reaction_s=REACT, timing=IDEAL) == pytest.approx(0.1704, abs=1e-4)
    assert learn_time([0.0, UP], reaction_s=REACT, timing=IDEAL) == math.inf
    cases = case_commands(Protocol(lower_g=2.5), CFG, timing=IDEAL, band_m=8.0)
    assert cases["twin"][0][1] == [(REACT, 2.5 * G), (pytest.approx(0.1 + 0.5 / UP + 0.05 + 0.1), -DOWN)]


def test_the_issues_hedge_figures():
    """Two-level hedge 5 / 2.5 g, ideal monitor: about 0.48 s to go (16.1 m head-on, 1.60 x the limit;
    1.63 x at 90 deg); the three-level 5 / 3.3 / 1.7 g about 0.515 s (17.2 m, 1.70 x)."""
    two = design_table(Protocol(lower_g=2.5), [90.0, 180.0], config=CFG, limit_m=(7.091, 10.096), **ISSUE)["worst"]
    assert two["time_to_go_s"][1] == pytest.approx(0.48, abs=0.005) and two["r_req_m"][1] == pytest.approx(16.1, abs=0.1)
    assert two["ratio"] == pytest.approx([1.63, 1.60], abs=0.005)
    three = design_table(Protocol(kind="three_level", source="observed", middle_g=3.3, lower_g=1.7), [180.0],
                         config=CFG, limit_m=(10.096,), **ISSUE)["worst"]
    assert three["time_to_go_s"][0] == pytest.approx(0.515, abs=0.005)
    assert three["r_req_m"][0] == pytest.approx(17.2, abs=0.15) and three["ratio"][0] == pytest.approx(1.70, abs=0.01)


def test_each_30_ms_of_monitor_lag_costs_about_0_03():
    ratios = [design_table(Protocol(), [180.0], config=CFG, limit_m=(10.096,), band_m=(8.0, 20.0),
                           timing=Timing(monitor_lag_s=lag))["worst"]["ratio"][0] for lag in (0.0, 0.03, 0.06)]
    assert 0.02 < ratios[1] - ratios[0] < 0.04 and 0.02 < ratios[2] - ratios[1] < 0.04


def test_safety_only_grows_with_the_time_to_go():
    """The time needed is the smallest safe one: every larger time on a grid is safe, and 1 ms less is not."""
    alts = case_commands(Protocol(), CFG, timing=Timing(), band_m=8.0)["twin"]
    w = 2 * 10.0 * math.sin(math.radians(60.0) / 2)
    t_req = time_needed(alts, closing_m_s=w, required_m=1.52, band_m=8.0, brake_ratio=6.0)

    def sep(t):
        return max(min_separation(held(o, t, band_m=8.0, brake_ratio=6.0), held(p, t, band_m=8.0, brake_ratio=6.0),
                                  t_cpa_s=t, closing_m_s=w) for o, p in alts)
    assert all(sep(t) >= 1.52 - 1e-6 for t in t_req + np.linspace(0.0, 2.0, 81))
    assert sep(t_req - 1e-3) < 1.52


@pytest.mark.slow  # about 2 s
def test_a_straight_peer_bounds_every_protocol_and_the_hedge_beats_the_committed_lower_role():
    """Climbing alone from the reaction time is what any vertical protocol needs against a straight
    peer (in R_req's convention 1.66 / 1.64 x the limit at 5 / 30 deg: the 1.6 target is out of reach
    there for every protocol of this family); the hedge's lower role needs far less than the
    committed descender's."""
    committed = design_table(Protocol(kind="committed", source="observed"), config=CFG, **DESIGN)
    hedge = design_table(Protocol(), config=CFG, **DESIGN)
    alone = hedge["straight_upper"]["ratio"]
    assert np.all(alone[:2] > 1.6)
    for prot in (Protocol(), Protocol(source="observed"), Protocol(kind="three_level", source="observed")):
        tab = design_table(prot, config=CFG, **DESIGN)
        assert np.all(tab["worst"]["ratio"] >= alone - 1e-9)
    gain = committed["straight_lower"]["ratio"] - hedge["straight_lower"]["ratio"]
    assert gain[0] > 0.05 and np.all(gain[1:] > 0.45)
    assert np.all(hedge["worst"]["ratio"] == pytest.approx([1.70, 1.83, 1.76, 1.73, 1.69, 1.66, 1.67], abs=0.005))


@pytest.mark.slow  # a sweep of hedge levels: about 6 s
def test_the_best_hedge_level_is_one_constant_unless_the_band_binds():
    """With a climber's band that does not bind (20 m above) the best level is 2.5-2.6 g at every
    angle and a per-angle level gains under 0.01 x; with the committed +-8 m band it falls to about
    2.2 g at 120-180 deg and a per-angle level gains 0.03-0.06 x there (the worst angle, 30 deg, not)."""
    levels = np.arange(2.0, 3.01, 0.1)
    free = sweep_levels(Protocol(), levels, config=CFG, **DESIGN)
    assert 2.45 <= free["best_constant"] <= 2.65 and np.all(np.abs(free["best_per_angle"] - 2.55) <= 0.11)
    assert np.max(free["best_constant_ratio"] - free["best_per_angle_ratio"]) < 0.01
    tight = sweep_levels(Protocol(), levels, config=CFG, band_m=8.0)
    gain = tight["best_constant_ratio"] - tight["best_per_angle_ratio"]
    assert np.all(tight["best_per_angle"][4:] <= 2.3) and 0.03 < gain.max() < 0.08 and gain[1] < 0.005


def test_role_disagreements_and_lost_identities_are_rare_cases_out_of_the_worst():
    obs = design_table(Protocol(source="observed"), config=CFG, **DESIGN)
    rare = np.maximum(obs["twin_both_upper"]["ratio"], obs["twin_both_lower"]["ratio"])
    assert np.all(rare[1:] > 2.0) and np.all(obs["worst"]["ratio"] < rare)
    full = design_table(Protocol(source="observed"), config=CFG, include_rare=True, **DESIGN)
    assert full["worst"]["ratio"] == pytest.approx(rare)
    assert "unheard_twin" in design_table(Protocol(), [90.0], config=CFG, limit_m=(7.091,))
    assert not any(c.startswith("twin_both") for c in Protocol(kind="three_level", source="observed").cases)


def test_bad_inputs_are_one_line_errors():
    with pytest.raises(ValueError, match="kind='three_level', source='broadcast_id' is not one of"):
        Protocol(kind="three_level", source="broadcast_id")
    with pytest.raises(ValueError, match="on_peer_above='climb' is not allowed"):
        Protocol(on_peer_above="climb")
    with pytest.raises(ValueError, match=r"lower_g=6 is outside the allowed range \[-1, 5\]"):
        Protocol(lower_g=6.0)
    with pytest.raises(ValueError, match=r"monitor_lag_s=-1 is outside the allowed range \[0, 1\]"):
        Timing(monitor_lag_s=-1.0)
    with pytest.raises(ValueError, match=r"miss_m=2 is outside the allowed range \[0, 1.52\)"):
        case_times(Protocol(), [90.0], config=legacy_vc(), miss_m=2.0)
