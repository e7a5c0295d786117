"""run_checks is Drake's forced update of the pipelines, bit for bit (drake_ca.systems.events)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from pydrake.trajectories import PiecewisePolynomial

import drake_ca.sim.flight as flight
from drake_ca.core.paths import REPO_ROOT
from drake_ca.evaluation.campaign.config import load_campaign_config, required_range_of
from drake_ca.evaluation.campaign.sampler import encounter_spec
from drake_ca.sim.campaign import fly_encounter
from drake_ca.sim.campaign_rows import CampaignSettings, ModelPolicy


def _canon(x):
    """``x`` as nested tuples of exact values (floats by their hex, arrays by their bytes)."""
    if isinstance(x, float):
        return ("f", x.hex())
    if isinstance(x, np.ndarray):
        return ("a", x.dtype.str, x.shape, x.tobytes())
    if isinstance(x, PiecewisePolynomial):
        return ("pp", _canon(np.array(x.get_segment_times())),
                tuple(_canon(np.array([[p.GetCoefficients() for p in row] for row in x.getPolynomialMatrix(s)],
                                      dtype=object).tolist()) for s in range(x.get_number_of_segments())))
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return (type(x).__name__,) + tuple(_canon(getattr(x, f.name)) for f in dataclasses.fields(x))
    if isinstance(x, (tuple, list)):
        return (type(x).__name__,) + tuple(_canon(v) for v in x)
    return x


def _states(handles, context) -> list:
    out = []
    for p in handles.pipelines().values():
        for system in p.checks:
            sub = system.GetMyContextFromRoot(context)
            out.append([_canon(sub.get_abstract_state(i).get_value()) for i in range(sub.num_abstract_states())])
    return out


@pytest.mark.slow  # three protocol flights tick by tick: about 9 s
@pytest.mark.parametrize(("case_name", "sample"), [("nominal_observed", 5), ("nominal_broadcast_id", 3), ("orca_observed", 2)])
def test_every_tick_of_a_protocol_flight_is_drakes_forced_update(monkeypatch, case_name, sample):
    cfg = load_campaign_config(REPO_ROOT / "training/campaign_protocol/config.toml")
    enc = cfg.model_file.encounter
    case = next(c for c in cfg.cases() if c.name == case_name)
    policy = case.policies[0]
    spec = encounter_spec(cfg, case, sample, enc, None, None, policy=policy,
                          required_range=required_range_of(cfg, case.factors))
    settings = CampaignSettings(
        policy=policy, config=enc, controller=cfg.controller, model_path=str(cfg.model_path),
        model=ModelPolicy(policy=cfg.model_file.policy, config=cfg.model_file.policy_config),
        monitor_watch_s=cfg.monitor_watch_s, sensor_period_s=cfg.sensor_period_s, lead_time_s=cfg.lead_time_s,
        accuracy=cfg.accuracy, max_time_to_closest_s=cfg.max_time_to_closest_s)
    ticks = []
    run_checks = flight.run_checks

    def checked(checks):
        handles, context = checked.handles, checked.simulator.get_mutable_context()
        drake = context.Clone()
        checked.simulator.get_system().ExecuteForcedEvents(drake, publish=False)
        run_checks(checks)
        assert _states(handles, context) == _states(handles, drake)
        assert np.array_equal(context.get_continuous_state_vector().CopyToVector(),
                              drake.get_continuous_state_vector().CopyToVector())
        ticks.append(context.get_time())

    sense = flight._sense

    def spy(simulator, handles, sensing):
        checked.handles, checked.simulator = handles, simulator
        return sense(simulator, handles, sensing)

    monkeypatch.setattr(flight, "run_checks", checked)
    monkeypatch.setattr(flight, "_sense", spy)
    out = fly_encounter(spec, settings)
    assert len(ticks) > 20 and out.a.decided
