"""The monitor's pieces without a flight (issue 17, items 1 and 3): the escape plan, the sense
rule, the prediction, the 3-D estimator channels, and bad settings."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.polynomial import polynomial as P

from drake_ca.core.config import EncounterConfig
from drake_ca.core.estimation import kalman_update, predict_update
from drake_ca.core.policy import DC, FixedManeuver
from drake_ca.core.sensing import MonitorConfig, ObservationModel
from drake_ca.core.vertical.escape import (
    choose_sense,
    closest_approach_time,
    escape_coefficients,
    plan_escape,
    predicted_min_separation,
)
from drake_ca.core.vertical.plan import VerticalManeuverBatch
from drake_ca.systems.pipeline import MakeUavPipelineDiagram
from drake_ca.systems.trajectory import straight_plan
from tests.legacy_vc import legacy_vc

G = 9.81
ALT, BAND = 10.0, 5.0
STEP = legacy_vc(altitude_band_m=BAND, vertical_profile="step")


def _segments(esc):
    """Physical-time ascending z coefficients per segment (own conversion, not the module's)."""
    out = []
    for seg, c in enumerate(esc.z_coefficients):
        h = esc.breaks_s[seg + 1] - esc.breaks_s[seg]
        out.append(c / h ** np.arange(len(c)))
    return out


def _escape(sense, z0, vz0, az0, t_cpa=1.6, push=None):
    push = push or (5.0 * G if sense > 0 else 0.9 * G)
    return plan_escape(t0_s=1.0, z0_m=z0, vz0_m_s=vz0, az0_m_s2=az0, sense=sense, push_m_s2=push,
                       brake_m_s2=push / 6.0, t_cpa_s=t_cpa, reaction_s=0.1, hold_s=0.2,
                       cruise_altitude_m=ALT, band_m=BAND)


@pytest.mark.parametrize("sense", [1, -1])
@pytest.mark.parametrize(("z0", "vz0", "az0", "t_cpa"), [
    (10.0, 0.0, 0.0, 1.3),     # at rest, closest approach soon: the push lasts until it
    (9.8, -1.5, -0.9 * G, 1.6),  # reversing a descent
    (10.4, 2.0, 5.0 * G, 2.5),   # a long encounter: the band cuts the push
    (12.0, 0.5, 0.0, 3.0),
])
def test_escape_is_continuous_keeps_the_band_and_ends_at_rest_at_cruise(sense, z0, vz0, az0, t_cpa):
    esc = _escape(sense, z0, vz0, az0, t_cpa)
    segs = _segments(esc)
    b = esc.breaks_s
    assert np.all(np.diff(b) > 0.0) and b[0] == 1.0
    # starts at the reference state (z, vz, az)
    assert P.polyval(0.0, segs[0]) == pytest.approx(z0, abs=1e-12)
    assert P.polyval(0.0, P.polyder(segs[0])) == pytest.approx(vz0, abs=1e-12)
    assert P.polyval(0.0, P.polyder(segs[0], 2)) == pytest.approx(az0, abs=1e-9)
    # z and vz continuous at every switch
    for i in range(len(segs) - 1):
        h = b[i + 1] - b[i]
        assert P.polyval(h, segs[i]) == pytest.approx(P.polyval(0.0, segs[i + 1]), abs=1e-9)
        assert P.polyval(h, P.polyder(segs[i])) == pytest.approx(P.polyval(0.0, P.polyder(segs[i + 1])), abs=1e-9)
    # ends at rest at the cruise altitude (z, vz, az)
    h = b[-1] - b[-2]
    assert P.polyval(h, segs[-1]) == pytest.approx(ALT, abs=1e-9)
    assert abs(P.polyval(h, P.polyder(segs[-1]))) < 1e-9 and abs(P.polyval(h, P.polyder(segs[-1], 2))) < 1e-9
    # the sense side of the band is kept (dense sampling of the own conversion)
    z = np.concatenate([P.polyval(np.linspace(0.0, b[i + 1] - b[i], 2001), c) for i, c in enumerate(segs)])
    assert np.max(sense * (z - ALT)) <= BAND + 1e-9
    # the push ends at the closest approach or earlier, braking at push / 6 after it
    assert esc.brake_start_s <= t_cpa + 1e-12
    pushing = [i for i, c in enumerate(segs) if len(c) > 2 and abs(2 * c[2] - sense * esc.push_m_s2) < 1e-9]
    assert pushing, "no push segment"


def test_the_band_cuts_a_long_push_exactly_at_its_edge():
    # from rest at cruise, 5 g, brake 5/6 g: the climb stops at the band edge when the closest
    # approach is late (push T: z = a T^2 / 2 (1 + 6) = 5 m -> T = sqrt(10 / (7 a)))
    esc = _escape(1, ALT, 0.0, 0.0, t_cpa=5.0)
    t_push = math.sqrt(2 * BAND / (7 * 5 * G))
    assert esc.brake_start_s - 1.1 == pytest.approx(t_push, abs=1e-9)
    hold = [c for c in _segments(esc) if np.all(c[1:] == 0.0)]
    assert hold and hold[-1][0] == pytest.approx(ALT + BAND, abs=1e-9)  # (the first: the reaction at rest)


def test_sense_rule():
    sep = {1: 3.0, -1: 1.0}
    # both climbing (the roles came out wrong): the non-reference reverses, the reference keeps
    assert choose_sense(own_vz_m_s=1.0, peer_vz_m_s=2.0, own_is_reference=False, separation_by_sense=sep) == -1
    assert choose_sense(own_vz_m_s=1.0, peer_vz_m_s=2.0, own_is_reference=True, separation_by_sense=sep) == 1
    assert choose_sense(own_vz_m_s=-1.0, peer_vz_m_s=-2.0, own_is_reference=False, separation_by_sense=sep) == 1
    # the peer moving: away from it
    assert choose_sense(own_vz_m_s=0.0, peer_vz_m_s=2.0, own_is_reference=True, separation_by_sense=sep) == -1
    assert choose_sense(own_vz_m_s=1.0, peer_vz_m_s=-2.0, own_is_reference=False, separation_by_sense=sep) == 1
    # the peer level (a straight, non-cooperating peer): the larger predicted separation
    assert choose_sense(own_vz_m_s=-1.5, peer_vz_m_s=0.1, own_is_reference=False, separation_by_sense=sep) == 1
    assert choose_sense(own_vz_m_s=-1.5, peer_vz_m_s=0.1, own_is_reference=False,
                        separation_by_sense={1: 1.0, -1: 2.0}) == -1


def test_prediction_of_two_straight_lines_is_the_closed_form():
    # own level line at 10 m along +x, peer head-on 2 m above, 0.3 m to the side: d_min =
    # hypot(2, 0.3) at t = 1 + 20 / 30
    breaks = np.array([1.0, 2.0])
    c = np.zeros((1, 8, 3))
    c[0, 0], c[0, 1] = [0.0, 0.0, 10.0], [15.0, 0.0, 0.0]
    d, t = predicted_min_separation(breaks, c, [20.0, 0.3, 12.0], [-15.0, 0.0, 0.0], 1.0, 4.0)
    # sampled: 5 ms, then 0.25 ms around the minimum, so d is within w^2 / (2 d) (0.125 ms)^2
    # = 3.5e-6 m of the exact minimum, and never below it
    assert math.hypot(2.0, 0.3) <= d <= math.hypot(2.0, 0.3) + 4e-6
    assert t == pytest.approx(1.0 + 20.0 / 30.0, abs=1e-3)
    assert closest_approach_time([0.0, 0.0], [15.0, 0.0], [20.0, 0.3], [-15.0, 0.0], 1.0) == pytest.approx(1.0 + 2 / 3)


def test_escape_coefficients_keep_the_line():
    esc = _escape(1, ALT, 0.0, 0.0)
    c = escape_coefficients(esc, [3.0, -1.0], [16.0, 2.0], 1.0)
    for i, t in enumerate(esc.breaks_s[:-1]):
        assert c[i, 0, :2] == pytest.approx([3.0 + 16.0 * (t - 1.0), -1.0 + 2.0 * (t - 1.0)])
        assert np.all(c[i, 2:, :2] == 0.0)


def test_vertical_channel_is_an_independent_axis_of_the_filter():
    # a 1-axis filter equals each axis of the 2-axis filter fed the same data on both axes
    rng = np.random.default_rng(3)
    est1 = est2 = None
    for k in range(30):
        p, v = rng.normal(size=1), rng.normal(size=1)
        est1 = kalman_update(est1, sample_time_s=0.01 * k, position=p, velocity=v, position_std_m=0.1,
                             velocity_std_m_s=0.2)
        est2 = kalman_update(est2, sample_time_s=0.01 * k, position=[p[0], p[0]], velocity=[v[0], v[0]],
                             position_std_m=0.1, velocity_std_m_s=0.2)
    p1, v1 = est1.at(0.5)
    p2, v2 = est2.at(0.5)
    assert p1[0] == pytest.approx(p2[0], abs=1e-12) and v1[0] == pytest.approx(v2[1], abs=1e-12)
    assert len(est1.state) == 2 and len(est2.state) == 4
    assert predict_update(None, sample_time_s=1.0, position=[5.0], velocity=[2.0]).at(1.5) == (
        pytest.approx([6.0]), pytest.approx([2.0]))


def _pipeline(monitor, trigger="external", config=STEP):
    policy = VerticalManeuverBatch([5.0], config=STEP) if config.maneuver_family == "vc" else FixedManeuver(DC, 20.0)
    return MakeUavPipelineDiagram(config=config, policy=policy, altitude_m=ALT, trigger=trigger, monitor=monitor,
                                  nominal_plan=straight_plan([0.0, 0.0], [16.67, 0.0]))


def test_bad_monitor_settings_are_one_line_errors():
    with pytest.raises(ValueError) as err:
        MonitorConfig(margin_m=-1.0)
    assert str(err.value) == "monitor_margin_m=-1 is outside the allowed range [0, 10]"
    with pytest.raises(ValueError, match=r"^monitor_margin_m=11 is outside the allowed range \[0, 10\]$"):
        MonitorConfig(margin_m=11.0)
    with pytest.raises(ValueError, match=r"^monitor='yes' must be a MonitorConfig or None$"):
        ObservationModel(monitor="yes")
    with pytest.raises(ValueError, match=r"^a monitor needs the decision trigger 'periodic' or 'external'"):
        _pipeline(True, trigger="witness")
    diagram, h = _pipeline(False, trigger="witness")
    with pytest.raises(ValueError, match="^uav: a monitor needs a pipeline built with monitors=True"):
        h.SetEncounter(diagram.CreateDefaultContext(), nominal_plan=straight_plan([0.0, 0.0], [16.67, 0.0]),
                       detection_range_m=20.0, observation=ObservationModel(monitor=MonitorConfig()))
    # "auto" with the monitor samples periodically; a lateral family has no monitor
    assert _pipeline(True, trigger="auto")[1].decision.trigger == "periodic"
    assert _pipeline(False, trigger="auto")[1].decision.trigger == "witness"
    _, lateral = _pipeline(True, trigger="witness", config=EncounterConfig())
    assert lateral.monitor is None and lateral.decision.trigger == "witness"


def test_records_before_the_decision():
    diagram, h = _pipeline(True)
    context = diagram.CreateDefaultContext()
    h.SetEncounter(context, nominal_plan=straight_plan([0.0, 0.0], [16.67, 0.0]), detection_range_m=20.0,
                   observation=ObservationModel(monitor=MonitorConfig()))
    assert h.record(context) is None and h.records(context) == ()
    assert h.needs_reports(context)
