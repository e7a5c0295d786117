"""Encounters of other vehicles in Drake (issue 25, items 1, 2 and 5): the Crazyflie preset.

The encounter flies at the preset's cruise speed; with the preset's rotor lag (72 ms) a vertical
step maneuver tracks worse than with instant rotors, and the feedforward preview (the lag led by
tau) takes most of that back.
"""

from __future__ import annotations

import functools
import math
from dataclasses import replace

import pytest

import drake_ca.systems.uav as uav_module
from drake_ca.core.config import VerticalEncounterConfig
from drake_ca.core.policy import FixedManeuver, strategy_code
from drake_ca.core.vehicle_choice import vehicle_choice
from drake_ca.core.vertical.plan import VerticalManeuverBatch
from drake_ca.sim.simulation import simulate

CRAZYFLIE = vehicle_choice("crazyflie")


def _fly(vehicle, push_g=0.5, range_m=1.0):
    config = VerticalEncounterConfig(altitude_band_m=5.0, vertical_profile="step")
    config = replace(config, **(CRAZYFLIE.encounter_fields() | {"vehicle": vehicle}))
    return simulate(angle_deg=180.0, range_m=range_m, policy=VerticalManeuverBatch([push_g], config=config),
                    encounter_config=config)


@pytest.fixture(scope="module")
def flights():
    lagged = CRAZYFLIE.vehicle
    instant = replace(lagged, motor_time_constant_s=0.0)
    out = {"instant": _fly(instant), "lagged": _fly(lagged)}
    with pytest.MonkeyPatch.context() as mp:  # the same UAV without the preview (MakeUavDiagram calls it)
        mp.setattr(uav_module, "AddUavToBuilder", functools.partial(uav_module.AddUavToBuilder, lag_preview=False))
        out["unled"] = _fly(lagged)
    return out


def test_crazyflie_flies_at_its_cruise_speed_and_its_d_col(flights):
    for flight in flights.values():
        v0 = flight.states["a"][0, 6:9]
        assert math.hypot(*v0) == pytest.approx(0.5, abs=1e-9)
        assert flight.collision_distance_m == pytest.approx(2 * 0.0792, abs=1e-4)
        assert not flight.collided and not flight.diverged


def test_rotor_lag_costs_tracking_and_the_preview_takes_most_of_it_back(flights):
    err = {k: max(f.max_tracking_error_m.values()) for k, f in flights.items()}
    assert err["instant"] < 0.005
    assert err["lagged"] > 3 * err["instant"]
    assert err["unled"] > 2 * err["lagged"]  # measured 0.036 m against 0.013 m
    assert flights["unled"].min_separation_m < flights["lagged"].min_separation_m < flights["instant"].min_separation_m


TRACKING_BOUND_M = 0.05
"""Half the planning margin (``separation_margin_m``, 0.1 m): a plan keeps d_col + 0.1 m, so two
UAVs each within 0.05 m of it keep d_col whichever way their errors point."""


def _fly_lateral(**uav_options):
    config = CRAZYFLIE.encounter_config()
    assert config.separation_margin_m == 2 * TRACKING_BOUND_M
    policy = FixedManeuver(strategy_code("dc"), 20.0)
    if not uav_options:
        return simulate(angle_deg=180.0, range_m=1.0, policy=policy, encounter_config=config)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(uav_module, "AddUavToBuilder", functools.partial(uav_module.AddUavToBuilder, **uav_options))
        return simulate(angle_deg=180.0, range_m=1.0, policy=policy, encounter_config=config)


def test_crazyflie_tracks_a_lateral_maneuver_with_its_lag_gains():
    """`drake-ca simulate --angle 180 --range 1 --strategy dc --magnitude 20 --vehicle crazyflie`:
    with the instant-rotor gains its 72 ms lag makes the attitude loop unstable (5.6 m); with the
    gains scaled for the lag (every lagged loop stable up to 3 tau) it tracks within the bound
    (measured 0.0045 m; 0.00002 m with instant rotors)."""
    flight = _fly_lateral()
    err = max(flight.max_tracking_error_m.values())
    assert err < TRACKING_BOUND_M
    assert not flight.collided
    assert flight.decisions["a"].strategy == "dc"
    unstable = _fly_lateral(lag_gains=False)
    assert max(unstable.max_tracking_error_m.values()) > 1.0


def test_a_lateral_maneuver_of_the_x500_tracks_with_the_lead():
    """x500 (30 ms), DC 30 head-on at 10 m: with the instant-rotor gains and the whole reference
    led by tau this diverged (13.6 m); with the scaled gains and the lead of the feedforward only it
    tracks within 0.05 m (measured 0.004 m)."""
    x500 = vehicle_choice("x500")
    flight = simulate(angle_deg=180.0, range_m=10.0, policy=FixedManeuver(strategy_code("dc"), 30.0),
                      encounter_config=x500.encounter_config())
    assert max(flight.max_tracking_error_m.values()) < TRACKING_BOUND_M
    assert not flight.collided
