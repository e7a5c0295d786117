"""The one fly-and-measure function (sim.flight) on the one encounter diagram."""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_ca.core.airframe import yaw_reference_for_heading
from drake_ca.core.encounter import general_encounter, standard_encounter
from drake_ca.core.policy import DC, FixedManeuver
from drake_ca.sim.flight import Sensing, fly
from drake_ca.systems.controller import PdController
from drake_ca.systems.flatness_controller import FlatnessController
from drake_ca.systems.trajectory import straight_plan
from drake_ca.systems.uav import heading_of_plan
from drake_ca.systems.world import MakeEncounterDiagram, encounter_headings


def _fly(diagram, h, enc, r, **kw):
    simulator = Simulator(diagram)
    headings = h.SetEncounter(simulator.get_mutable_context(), encounter=enc, detection_range_m=r)
    return fly(simulator, h, headings_rad=headings, context_accuracy=1e-3, **kw)


@pytest.mark.parametrize("controller,cls", [("pd", PdController), ("flatness", FlatnessController)])
def test_the_recorded_controller_is_the_one_that_flew(controller, cls):
    _, h = MakeEncounterDiagram(policy=FixedManeuver(DC, 10.0), controller=controller)
    assert h.controller == controller
    for key in ("a", "b"):
        assert isinstance(h.uav[key].controller, cls)


def test_default_controller_is_recorded_as_flatness():
    _, h = MakeEncounterDiagram(policy=FixedManeuver(DC, 10.0))
    assert h.controller == "flatness" and isinstance(h.uav["a"].controller, FlatnessController)


@pytest.mark.slow
def test_own_frame_flight_equals_world_frame_flight():
    # The same encounter flown in each UAV's own frame (a reusable diagram) and in the world
    # frame (noses built for its headings) is the same physics: gravity is along z.
    enc = general_encounter(70.0, 40.0, speed_a_m_s=16.67, speed_b_m_s=13.0,
                            miss_distance_m=0.4, miss_side=1.0).at(-1.0)
    policy = FixedManeuver(DC, 25.0)
    own = _fly(*MakeEncounterDiagram(policy=policy, decision_trigger="witness"), enc, 40.0,
               t_end_s=6.0)
    world = _fly(*MakeEncounterDiagram(policy=policy, decision_trigger="witness", world_frame=True),
                 enc, 40.0, t_end_s=6.0)
    assert own.headings_rad == pytest.approx(encounter_headings(enc))
    assert world.headings_rad == {"a": 0.0, "b": 0.0}
    assert own.decisions["a"].time_s == pytest.approx(world.decisions["a"].time_s, abs=1e-6)
    assert own.min_separation_m == pytest.approx(world.min_separation_m, abs=1e-6)
    assert own.states["b"][-1, 0:3] == pytest.approx(world.states["b"][-1, 0:3], abs=1e-6)


def _state_hash(flight) -> str:
    parts = [flight.times_s.tobytes()] + [flight.states[k].tobytes() for k in sorted(flight.states)]
    return hashlib.sha256(b"".join(parts)).hexdigest()


def test_a_world_frame_diagram_flown_again_at_other_headings_is_one_built_for_them():
    # The yaw reference is the controller's context parameter, set per placement: the diagram
    # flown at 30 deg and then at 140 deg flies the 140 deg encounter bit for bit as a diagram
    # that never flew before, and its noses are along the new headings.
    policy = FixedManeuver(DC, 10.0)
    first = standard_encounter(30.0, 30.0, speed_m_s=16.67).at(-1.0)
    second = general_encounter(140.0, 30.0, speed_a_m_s=16.67, speed_b_m_s=13.0, miss_distance_m=0.3,
                               miss_side=-1.0).turned(0.7).at(-1.0)
    diagram, h = MakeEncounterDiagram(policy=policy, decision_trigger="witness", world_frame=True)
    simulator = Simulator(diagram)
    default = diagram.CreateDefaultContext()
    for enc in (first, second):
        context = simulator.get_mutable_context()
        context.SetTimeStateAndParametersFrom(default)
        headings = h.SetEncounter(context, encounter=enc, detection_range_m=30.0)
        again = fly(simulator, h, headings_rad=headings, context_accuracy=1e-3, t_end_s=4.0)
    fresh = _fly(*MakeEncounterDiagram(policy=policy, decision_trigger="witness", world_frame=True),
                 second, 30.0, t_end_s=4.0)
    assert _state_hash(again) == _state_hash(fresh)
    context = simulator.get_context()
    for key, p, v in (("a", second.p_a, second.v_a), ("b", second.p_b, second.v_b)):
        expected = yaw_reference_for_heading(heading_of_plan(straight_plan(p, v)))
        assert h.uav[key].YawReference(context) == expected
        assert abs(expected - yaw_reference_for_heading(0.0)) > 0.5  # not the built one



def test_straight_peer_flies_its_line_and_external_sensing_decides():
    # A decision UAV against a straight peer: only A decides, B stays on its line exactly.
    diagram, h = MakeEncounterDiagram(drivers=("decision", "straight"),
                                      policy=FixedManeuver(DC, 20.0))
    enc = standard_encounter(90.0, 30.0, speed_m_s=16.67).at(-1.0)
    flight = _fly(diagram, h, enc, 30.0, t_end_s=4.0,
                  sensing=Sensing(start_s=0.5, stop_s=3.0))
    assert set(flight.decisions) == {"a"} and flight.decisions["a"].active
    t = flight.times_s
    line = enc.p_b[None, :] + t[:, None] * enc.v_b[None, :]
    assert np.abs(flight.states["b"][:, 0:2] - line).max() < 1e-6


def test_divergence_is_an_outcome(small_encounter):
    # A run Drake stops (the plant's gimbal lock raises RuntimeError) is measured, not raised.
    encounter, policy = small_encounter
    diagram, h = MakeEncounterDiagram(policy=policy)
    simulator = Simulator(diagram)
    headings = h.SetEncounter(simulator.get_mutable_context(), encounter=encounter,
                              detection_range_m=30.0)

    class Failing:  # the real simulator, whose AdvanceTo stops at 1.5 s as Drake does on a flip
        def __getattr__(self, name):
            return getattr(simulator, name)

        def AdvanceTo(self, t):
            simulator.AdvanceTo(min(t, 1.5))
            if t > 1.5:
                raise RuntimeError("gimbal lock")

    flight = fly(Failing(), h, headings_rad=headings, t_end_s=5.0,
                 sensing=Sensing(start_s=0.0, stop_s=3.0))
    assert flight.diverged and flight.collided
    assert flight.max_tracking_error_m == {"a": math.inf, "b": math.inf}
    assert flight.sim_time_s == pytest.approx(1.5)


def test_bad_sensing():
    with pytest.raises(ValueError, match="period_s"):
        Sensing(period_s=0.5)
    with pytest.raises(ValueError, match="stop_s"):
        Sensing(start_s=2.0, stop_s=1.0)
