"""Samples of the committed protocol campaign that once collided, flown as the campaign flies
them (training/campaign_protocol/config.toml, its seed, the case's sample index).

In the first five, the pair decided a sensor tick or more apart (at small angles the noisy range
crosses R_req at instants far apart): the later one saw the earlier one's push before its own
could show, and climbed after it. In the last three, an ORCA peer climbed as it turned, and the
top reversed its push for it. These fail if a lower level climbs into an early climber again, or
if the top gives up its push for one.

At 200 ms of latency the middle of three levels learned its peer's level 0.35 s after the decision
and switched 0.1 s later, 30-80 ms before the closest approach, at a range that added only the
decision's latency (1.22-1.36 m in closed form, 1.29-1.41 m flown); the range held at that latency
(``any_peer_at_latency``) gives it 80 ms more.

Four nominal samples collided at the code the committed campaign first flew: two courses 0.6-3.7
deg apart, both within ``wrap_deg`` of the 0/360 wrap, so both UAVs took the middle level and each
read the other's 3.4 g push at the midpoint between the bottom's 1.8 g and the top's 5 g, so both
climbed on. The middle is now a shared level when the peer's course is near the wrap too: a middle
twin is a tie, which the push order or the SC reference rule breaks.
"""

from __future__ import annotations

import pytest

from drake_ca.core.paths import REPO_ROOT
from drake_ca.evaluation.campaign.config import load_campaign_config, required_range_of
from drake_ca.evaluation.campaign.runner import campaign_settings
from drake_ca.evaluation.campaign.sampler import encounter_spec
from drake_ca.sim.campaign import fly_encounter
from drake_ca.sim.campaign_rows import result_row

CONFIG = REPO_ROOT / "training" / "campaign_protocol" / "config.toml"


def _fly(case_name: str, index: int) -> dict:
    cfg = load_campaign_config(CONFIG)
    case = next(c for c in cfg.cases() if c.name == case_name)
    spec = encounter_spec(cfg, case, index, cfg.model_file.encounter, None, None, policy="model",
                          required_range=required_range_of(cfg, case.factors))
    return result_row(spec, fly_encounter(spec, campaign_settings(cfg, "model", case.factors.controller or cfg.controller)))


@pytest.mark.slow
@pytest.mark.parametrize(("case_name", "index"), [
    ("nominal_observed", 16),  # 5.7 deg: the bottom climbed after its top, to 30 m with it
    ("nominal_broadcast_id", 22),  # 3.9 deg
    ("sigma_p_1m_broadcast_id", 61),  # 4.6 deg, 1 m position noise
    ("sigma_p_1m_observed", 29),  # 13.1 deg
    ("orca_on_flatness_broadcast_id", 52),  # the ORCA peer that climbs as it turns
    ("orca_on_flatness_broadcast_id", 23),  # the top reversed from that climber
    ("orca_broadcast_id", 9),  # the ORCA peer on pd climbs 2 m as it turns: the top reversed
    ("orca_broadcast_id", 17),
])
def test_a_pair_that_decided_ticks_apart_separates(case_name, index):
    row = _fly(case_name, index)
    assert row["decided_a"] and row["conflict"]
    assert not row["collided"]
    assert row["min_separation_m"] > 1.42  # d_col of the paper's vehicle, the campaign's


@pytest.mark.slow
@pytest.mark.parametrize(("index", "pair"), [(862, ("top", "middle")), (466, ("bottom", "middle"))])
def test_the_middle_level_at_200_ms_separates_at_the_range_for_that_latency(index, pair):
    row = _fly("latency_200ms_observed", index)
    levels = {1: "top", 2: "middle", -1: "bottom"}
    assert (levels[row["role_a"]], levels[row["role_b"]]) == pair
    assert not row["collided"]
    assert row["min_separation_m"] > 1.52  # d_col + the margin R_req keeps (1.29 / 1.32 m before)


@pytest.mark.slow
@pytest.mark.parametrize(("index", "min_m"), [(4933, 2.5), (5765, 2.5), (8918, 1.5), (19770, 2.4)])
def test_two_middles_at_the_wrap_break_their_tie_and_separate(index, min_m):
    """The residual the campaign found (docs/safety.md, "Failures left"): 0.6-3.7 deg apart, both
    courses within wrap_deg (2.9 deg) of 0/360, so each UAV takes the middle level. The flights at
    the earlier rule kept the miss distance (0.83, 0.93, 0.07, 0.23 m); with the middle a shared
    level the tie is broken and they pass at 1.61-2.77 m (``min_m`` a little below each)."""
    row = _fly("nominal_observed", index)
    assert (row["role_a"], row["role_b"]) == (2, 2) and row["angle_deg"] < 2 * 2.9
    assert row["miss_distance_m"] < 1.0
    assert not row["collided"] and row["min_separation_m"] > min_m
