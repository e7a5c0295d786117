"""The alert confirmation on the committed protocol campaign's own draws (training/campaign_alert, issue 24).

training/campaign_alert has the committed protocol campaign's seed, sampler and case names, so sample i of a
case is the same draw in both: with 3 reports two near misses that maneuvered there no longer do, and two
conflicts decided at the first check in range fly bit for bit as there.
"""

from __future__ import annotations

import json

import pytest

from drake_ca.core.paths import REPO_ROOT
from drake_ca.evaluation.campaign.config import (
    load_campaign_config,
    model_encounter_config,
    required_range_of,
)
from drake_ca.evaluation.campaign.runner import campaign_settings
from drake_ca.evaluation.campaign.sampler import encounter_spec
from drake_ca.sim.campaign import fly_encounter

NEAR_MISSES = (68, 253)  # nominal_observed: true misses 2.125 and 2.052 m, in the committed rows both maneuvered
CONFLICTS = (0, 3)  # nominal_observed: misses 1.371 and 0.850 m, decided at the first check in range


def _fly(config_path: str, samples) -> dict:
    config = load_campaign_config(REPO_ROOT / config_path)
    case = {c.name: c for c in config.cases()}["nominal_observed"]
    settings = campaign_settings(config, "model", config.controller, cases=[case])
    table, enc = required_range_of(config, case.factors), model_encounter_config(config)
    out = {}
    for i in samples:
        spec = encounter_spec(config, case, i, enc, None, None, policy="model", required_range=table)
        out[i] = (spec, fly_encounter(spec, settings))
    return out


@pytest.mark.slow
def test_three_reports_drop_near_miss_maneuvers_and_keep_conflicts_bit_for_bit():
    before = _fly("training/campaign_protocol/config.toml", NEAR_MISSES + CONFLICTS)
    after = _fly("training/campaign_alert/config.toml", NEAR_MISSES + CONFLICTS)
    for i in NEAR_MISSES:
        (spec, old), (spec_new, new) = before[i], after[i]
        assert not spec.conflict and spec.miss_distance_m == spec_new.miss_distance_m  # the same draw
        assert spec.observation_a.protocol.alert_reports == 1 and spec_new.observation_a.protocol.alert_reports == 3
        assert old.maneuvered and not new.maneuvered
        assert new.min_separation_m == pytest.approx(spec.miss_distance_m, abs=0.01)  # flown straight
    for i in CONFLICTS:
        (spec, old), (_, new) = before[i], after[i]
        assert spec.conflict and not old.collided
        assert (new.a.time_s, new.b.time_s) == (old.a.time_s, old.b.time_s)
        assert new.min_separation_m == old.min_separation_m  # the same flight, bit for bit


def _groups(folder: str = "campaign_alert") -> dict:
    report = json.loads((REPO_ROOT / "training" / folder / "report.json").read_text())
    return {g["case"]: g for g in report["groups"] if g["policy"] == "model"}


@pytest.mark.parametrize("case", ["nominal_observed", "nominal_broadcast_id"])
def test_the_committed_alert_campaign_meets_the_near_miss_target_and_docs_give_its_counts(case):
    """Issue 24: unnecessary maneuvers among near misses <= 27 % (the interval's upper end too),
    no collision among the first nominal encounters, and docs/safety.md prints the report's counts."""
    g = _groups()[case]
    rate, p = g["unnecessary_maneuver_rate"], g["p_collision"]
    assert rate["p"] <= 0.27 and rate["ci95"][1] <= 0.27
    assert p["k"] == 0
    docs = (REPO_ROOT / "docs/safety.md").read_text()
    assert f"{rate['k']} of {rate['n']:,}: {100 * rate['p']:.1f} %" in docs
    assert f"0 in {p['n']:,}" in docs


@pytest.mark.parametrize("case, target", [("nominal_observed", 1e-3), ("nominal_broadcast_id", 3e-4)])
def test_the_full_nominal_run_meets_every_nominal_target_and_readme_and_docs_give_it(case, target):
    """The alert rule's nominal cases at 30,000 each (training/campaign_alert_nominal; issue 24's count):
    the near-miss rate's upper end <= 27 %, P's upper end within its target (both recomputed with
    scipy's exact Clopper-Pearson from the counts), the collisions those of the rule without the
    confirmation on its 20,000 draws (the first 20,000 here) and none in the 10,000 after, and the
    README and docs/safety.md print the rate."""
    from scipy.stats import binomtest

    g, before = _groups("campaign_alert_nominal")[case], _groups("campaign_protocol")[case]
    rate, p = g["unnecessary_maneuver_rate"], g["p_collision"]
    assert p["n"] == 30_000 and before["p_collision"]["n"] == 20_000
    assert binomtest(rate["k"], rate["n"]).proportion_ci(method="exact").high <= 0.27
    assert binomtest(p["k"], p["n"]).proportion_ci(method="exact").high <= target
    assert [s["sample"] for s in g["collision_seeds"]] == [s["sample"] for s in before["collision_seeds"]]
    assert rate["p"] < before["unnecessary_maneuver_rate"]["p"]
    both = [100 * _groups("campaign_alert_nominal")[c]["unnecessary_maneuver_rate"]["p"]
            for c in ("nominal_observed", "nominal_broadcast_id")]
    readme = " ".join((REPO_ROOT / "README.md").read_text().split())
    assert f"near misses maneuver {both[0]:.1f} % / {both[1]:.1f} %" in readme
    assert f"{rate['k']:,} of {rate['n']:,}: {100 * rate['p']:.1f} %" in (REPO_ROOT / "docs/safety.md").read_text()
