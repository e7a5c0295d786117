"""The hedge's any-peer R_req at another sensor latency (evaluation/required_range.py,
``any_peer_at_latency``; the campaign's ``r_req_latency_s``).

The expectation is derived here independently of :mod:`drake_ca.evaluation.hedge_design`: the
head-on twin whose lower level learns last, flown by a brute-force integrator (1e-4 s steps, the
separation taken on that grid, the closest approach found by bisection) from the protocol's
timeline written out by hand (docs/protocol.md, "The model"): both UAVs decide at 0; the upper
pushes 5 g from the reaction time 0.1 s, cut where braking at 5 / 6 g just reaches the 20 m
climb band, then brakes to rest; the lower climbs at its level from 0.1 s, learns the upper's
level at 0.1 + 0.5 m/s / da + latency + the 30 ms monitor period (da the smallest difference
of candidate accelerations that call for another action) and descends at 0.9 g a reaction time
later. The time to go is the time to the closest approach + latency + the 10 ms sensor period,
at R_req's slowest closing speed (both at 10 m/s: 20 m/s head-on), zero miss, 1.52 m required.
"""

from __future__ import annotations

import numpy as np
import pytest

from drake_ca.core.paths import MODELS_DIR, REPO_ROOT
from drake_ca.evaluation.campaign.config import load_campaign_config, required_range_of
from drake_ca.evaluation.required_range import PROTOCOLS, any_peer_at_latency, load_required_range

G = 9.81
MODEL = MODELS_DIR / "agent_best.json"
CONFIG = REPO_ROOT / "training" / "campaign_protocol" / "config.toml"


def _altitude(pushes, t):
    """Altitude on the grid ``t`` (from rest at 0) of piecewise constant accelerations
    ``[(start_s, m/s^2)]``, each step exact for its constant acceleration."""
    dt = t[1] - t[0]
    a = np.zeros_like(t)
    for start, acc in sorted(pushes):  # the latest command started is in force
        a = np.where(t >= start, acc, a)
    v = np.concatenate([[0.0], np.cumsum(a[:-1] * dt)])
    return np.concatenate([[0.0], np.cumsum(v[:-1] * dt + 0.5 * a[:-1] * dt * dt)])


def _upper(t_cpa):
    """The upper's 5 g push from 0.1 s, cut at the 20 m band (z + v^2 / (2 b) = 20 m, b = 5 / 6 g:
    0.5 a s^2 (1 + 6) = 20 m), braking to rest; only what starts before the closest approach."""
    a, brake = 5.0 * G, 5.0 * G / 6.0
    s = min(np.sqrt(2.0 * 20.0 / (7.0 * a)), t_cpa - 0.1)
    return [(0.1, a), (0.1 + s, -brake), (0.1 + s + a * s / brake, 0.0)]


def _time_to_go(level_g, da_g, latency_s):
    """The twin's time to go (s) head-on at 20 m/s closing (module docstring)."""
    switch = 0.1 + 0.5 / (da_g * G) + latency_s + 0.03 + 0.1

    def separation(t_cpa):
        t = np.arange(0.0, t_cpa + 1.0, 1e-4)
        lower = [(0.1, level_g * G)] + ([(switch, -0.9 * G)] if switch < t_cpa else [])
        dz = _altitude(_upper(t_cpa), t) - _altitude(lower, t)
        return float(np.min(np.hypot(20.0 * (t_cpa - t), dz)))

    lo, hi = 0.2, 1.5
    while hi - lo > 1e-5:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if separation(mid) >= 1.52 else (mid, hi)
    return hi + latency_s + 0.01


@pytest.fixture(scope="module")
def tables():
    from drake_ca.core.network import load_network
    from drake_ca.core.network_io import encounter_config_from_document

    config = encounter_config_from_document(load_network(MODEL)[1])
    return {source: (load_required_range(MODEL, peers="any", coordination=source), config) for source in PROTOCOLS}


# three levels: the middle (3.4 g) tells the top (5 g) from the bottom (1.8 g) or a level peer, 3.2 g
# apart; two levels: the lower (2.5 g) tells the upper (5 g) from a level peer, 5 g apart
@pytest.mark.slow  # a 1e-4 s integrator per angle: about 8 s
@pytest.mark.parametrize(("source", "level_g", "da_g"), [("observed", 3.4, 3.2), ("broadcast_id", 2.5, 5.0)])
def test_the_table_at_200_ms_is_the_twin_flown_by_hand(tables, source, level_g, da_g):
    table, config = tables[source]
    late = any_peer_at_latency(table, config, PROTOCOLS[source], 0.2)
    assert late.sensor.latency_s == 0.2 and late.angles_deg[-1] == 180.0
    # at its own 50 ms the recorded table is this twin (three levels) or a straight peer 5 ms
    # worse (two levels: its lower climbs alone after the 2.5 g hedge, docs/protocol.md)
    at_50 = _time_to_go(level_g, da_g, 0.05)
    worse = {"observed": 0.0, "broadcast_id": 0.0054}[source]
    assert table.time_to_go_s[-1] == pytest.approx(at_50 + worse, abs=1e-3)
    want = _time_to_go(level_g, da_g, 0.2)
    assert late.time_to_go_s[-1] == pytest.approx(want, abs=1e-3)
    # the plain shift (+150 ms for the decision alone) falls short by the lower level's late switch
    short = want - (table.time_to_go_s[-1] + 0.15)
    assert short == pytest.approx({"observed": 0.092, "broadcast_id": 0.023}[source], abs=0.003)
    assert late.r_req_nominal_m[-1] == pytest.approx(late.time_to_go_s[-1] * 2 * 16.67, rel=1e-9)


def test_the_tables_own_latency_is_the_table_itself(tables):
    table, config = tables["observed"]
    assert any_peer_at_latency(table, config, PROTOCOLS["observed"], 0.05) is table


@pytest.mark.slow  # 2-5 s: keeps the fast lane under 90 s
def test_the_campaign_holds_only_its_latency_cases_at_the_new_tables():
    cfg = load_campaign_config(CONFIG)
    cases = {c.name: c for c in cfg.cases()}
    for source in PROTOCOLS:
        recorded = load_required_range(MODEL, peers="any", coordination=source)
        nominal = required_range_of(cfg, cases[f"nominal_{source}"].factors)
        # r_req_latency_s unset: the file's table, bit for bit (the nominal flights do not change)
        assert np.array_equal(nominal.time_to_go_s, recorded.time_to_go_s)
        assert nominal.sensor == recorded.sensor
        late = required_range_of(cfg, cases[f"latency_200ms_{source}"].factors)
        assert late.sensor.latency_s == 0.2
        # at least the plain shift at every angle: latency never makes the lower levels learn sooner
        assert np.all(late.time_to_go_s >= recorded.time_to_go_s + 0.15 - 1e-6)
