"""The levels' own plans in traffic: who takes which level, whom a plan is checked against, and
the return to cruise (systems/level_decision, core/vertical/levels; docs/traffic.md, "The
levels' own plans").

Each flight is one that collided in a random-traffic campaign at 300 per km^2 (seed
``<campaign seed>:300:<flight>``) with a rule before. Each is clear now, and each collides
again when the piece of the rule that closes it is taken out (the test's power).
"""

from __future__ import annotations

import pytest

from drake_ca.core.paths import REPO_ROOT
from drake_ca.core.sensing import ProtocolConfig
from drake_ca.core.traffic import random_traffic
from drake_ca.core.vertical import levels
from drake_ca.evaluation.campaign.traffic import detection_range_of
from drake_ca.evaluation.campaign.traffic_config import load_traffic_config
from drake_ca.evaluation.generalisation import load_policy
from drake_ca.evaluation.traffic import fly_traffic
from drake_ca.systems import level_decision, level_escape

DESIGN = "training/campaign_traffic_escape/config.toml"  # seed 20261224
FRESH = "training/campaign_traffic_validation/config.toml"  # seed 20261225
PLANS = "training/campaign_traffic_plans/config.toml"  # seed 20261226
TARGETS = "training/campaign_traffic_targets/config.toml"  # seed 20261227
IN_TIME = "training/campaign_traffic_in_time/config.toml"  # seed 20261228
RETURNS = "training/campaign_traffic_returns/config.toml"  # seed 20261229


@pytest.fixture(scope="module")
def model():
    batch, _, _, config, _ = load_policy(None)
    return batch, config


def _flight(model, config_path: str, index: int):
    config = load_traffic_config(REPO_ROOT / config_path)
    batch, enc = model
    scenario = random_traffic(config.uavs, density_per_km2=300.0, flight_time_s=config.flight_time_s,
                              seed=config.scenario_seed(300.0, index), speed_m_s=enc.speed_m_s,
                              collision_distance_m=enc.collision_distance_m)
    return fly_traffic(scenario, policy=batch, config=enc, detection_range_m=detection_range_of(config),
                       protocol=ProtocolConfig(levels=True))


_CLUSTER_OF = levels.cluster_of
_CLEARANCE = level_escape.LevelEscape.clearance  # an escape scores its options with the escapes given


def _return_holding_too(self, view, i):  # the return in the envelope before: a member holding off cruise too
    z, vz = float(view.positions[i, 2]), float(view.velocities[i, 2])
    off = abs(z - self._altitude_m) > level_escape.AT_CRUISE_M
    return self._altitude_m if off and (z - self._altitude_m) * vz <= 0.0 else None


_AT_CRUISE_BY_PLAN_M = 1e-6  # the test before: the own plan within 1e-6 (m, m/s) of the cruise altitude and rest


PIECES = {
    # the pair meeting first takes the lowest and the highest level (by course, 692 and 1109
    # gave it two neighbouring levels)
    "urgent ranks": (lambda mp: mp.setattr(level_decision, "urgent_ranks",
                                           lambda members, keys, edges: levels.ranks(members, keys)),
                     [(FRESH, 692, ("u01", "u03")), (FRESH, 1109, ("u01", "u09"))]),
    # (a member that joined the cluster through others is checked when its trigger with the own UAV
    # holds: its flights, 395 and 540, no longer need it with the rule as it stands, and
    # tests/systems/test_level_targets.py tests it alone)
    # the cluster is grown from every member, as the growth's witness watches them (1694: a
    # member whose link with the own UAV had passed brought in a UAV that the re-decision then
    # did not find, and the witness, below zero, hid the next trigger)
    "grown from every member": (lambda mp: mp.setattr(level_decision, "cluster_of",
                                                      lambda own, edges, n, members=(): _CLUSTER_OF(own, edges, n)),
                                [(FRESH, 1694, ("u08", "u09"))]),
    # the check of a new threat's plan includes the threat's escape from the own UAV (the
    # trigger holds for both at once: 1543's u06 climbing on to the band's top while u03 above
    # escapes up to it)
    "the threat's escape in the check": (
        lambda mp: mp.setattr(level_escape.LevelEscape, "clearance",
                              lambda self, *a, escaping=True, escapes=None: _CLEARANCE(
                                  self, *a, escaping=escaping and escapes is not None, escapes=escapes)),
        [(DESIGN, 1543, ("u03", "u06"))]),
    # a return to cruise is checked when it begins and waits while it is not clear (1027 and
    # 20261229:300:1161: a UAV coming back down from 18 m through one that escaped up to below it;
    # 1830, its first flight, is clear without it since the hold between two threats)
    "return": (lambda mp: mp.setattr(level_decision.LevelDecider, "return_start", lambda self, b, c: None),
               [(DESIGN, 1027, ("u01", "u08")), (RETURNS, 1161, ("u01", "u08"))]),
    # the escape is from a member whose line conflicts with the own (1109, 2337, 2533: a pair at cruise
    # escaped from a UAV that had joined through the other one and never met its own line)
    "escape target": (lambda mp: mp.setattr(level_decision.LevelDecider, "escape_target",
                                            staticmethod(lambda view, threat, members, edges: view.index_of(threat))),
                      [(PLANS, 1109, ("u04", "u05")), (PLANS, 2337, ("u04", "u05")), (PLANS, 2533, ("u06", "u08"))]),
    # the own UAV decides again while it is at cruise by its members' test (3920: a newcomer
    # planned levels for a pair 0.1 s into its push, which had checked the newcomer and flown on;
    # 1262, its other flight, is clear without it since a return waits for either sense)
    "at cruise by the members' test": (
        lambda mp: mp.setattr(level_decision.LevelDecider, "still_at_cruise", lambda self, view: bool(
            abs(view.positions[0, 2] - self._altitude_m) <= _AT_CRUISE_BY_PLAN_M
            and abs(view.velocities[0, 2]) <= _AT_CRUISE_BY_PLAN_M)),
        [(PLANS, 3920, ("u05", "u09"))]),
    # levels only while they are in time (221, 1905, 2021, 2521: a pair 0.1 s into its push
    # planned levels with a newcomer 0.3 s before its closest approach, from rest, whose top and
    # bottom were 1.2-1.4 m apart there, and met 1.2-1.4 m apart)
    "levels in time": (lambda mp: mp.setattr(level_decision.LevelDecider, "in_time", lambda self, shapes: True),
                       [(TARGETS, 221, ("u03", "u09")), (TARGETS, 1905, ("u00", "u08")),
                        (TARGETS, 2021, ("u00", "u02")), (TARGETS, 2521, ("u01", "u02"))]),
    # (a member off cruise on its way back is returning, its cruise altitude in its envelope: its
    # flights, 3959, 4052 and 4425, an escape into a UAV whose return accelerated down through it,
    # are clear without it since a return waits for either sense, and no flight known needs it;
    # tests/systems/test_level_targets.py tests it alone)
    # ... but only once it has begun: a member holding off cruise checks its return before it begins
    # (1841, 3679: a UAV at cruise between two holders escaped into one of them from the other's
    # return; 540, which the return in the envelope had broken again; 713 and 820, its other
    # flights, are clear with a holder's return predicted since a return waits for either sense)
    "a return only once begun": (lambda mp: mp.setattr(level_escape.LevelEscape, "return_to", _return_holding_too),
                                 [(TARGETS, 1841, ("u01", "u08")), (TARGETS, 3679, ("u00", "u08")),
                                  (FRESH, 540, ("u04", "u05"))]),
    # a return waits for a peer at cruise that could escape towards it either way (20261229:300:1161,
    # 1650: a UAV at cruise escaped up towards a holder, its sense set by a third UAV, as the
    # holder's return began; 2468, its third flight, is clear without it with the hold below)
    "a return checked against either sense": (
        lambda mp: mp.setattr(level_decision.LevelDecider, "either_way",
                              lambda self, view, peers, t, climb_band_m: {i: () for i in peers}),
        [(RETURNS, 1161, ("u01", "u08")), (TARGETS, 1650, ("u03", "u08"))]),
    # a UAV at cruise between a threat passing above and one passing below holds its altitude
    # (20261229:300:319, 20261226:300:434: a pair's UAV escaped from a third UAV in the sense that
    # crossed its partner's escape)
    "a hold between two threats": (
        lambda mp: mp.setattr(level_escape.LevelEscape, "between", lambda self, *a, **k: False),
        [(RETURNS, 319, ("u07", "u08")), (PLANS, 434, ("u01", "u05"))]),
}


@pytest.mark.slow  # twenty-one 10-UAV flights, then each again with a piece out: about 60 s
def test_the_levels_own_plans_clear_the_flights_that_collided_and_each_piece_is_needed(model):
    d_col = model[1].collision_distance_m
    for _, (_, flights) in PIECES.items():
        for path, index, _ in flights:
            res = _flight(model, path, index)
            assert min(res.pair_separation_m.values()) > d_col, (path, index)
            assert res.max_climb_m <= 20.01 and res.max_descent_m <= 8.01
    for name, (patch, flights) in PIECES.items():
        with pytest.MonkeyPatch.context() as mp:
            patch(mp)
            for path, index, pair in flights:
                assert _flight(model, path, index).pair_separation_m[pair] < d_col, (name, index)
