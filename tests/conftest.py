"""Fixtures shared by the layers' tests: the committed model, a small encounter, a tiny campaign.

Markers: ``slow`` marks a test that takes more than a few seconds on 2 cores; the fast lane is
``pytest -m "not slow"`` (README, "Development and layout"), CI runs everything.
"""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
"""The repository root (the README's commands run from here)."""

TINY_CAMPAIGN = """
[campaign]
name = "ci"
seed = 3
chunk_size = 5

[sampler]
near_miss_share = 0.25

[nominal]
speed_mismatch = true

[[sweep]]
name = "nominal"
samples = 30
policies = ["model", "none"]

[[sweep]]
name = "straight"
samples = 10
policies = ["model"]
set = { peer = "straight" }
"""
"""About 40 Drake encounters (30 cooperative with noise and latency, 10 with a straight peer)."""


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def committed_model():
    """``(policy, config)`` of the committed network (``drake_ca.load_policy()``)."""
    import drake_ca as dc

    return dc.load_policy()


@pytest.fixture(scope="session")
def small_encounter():
    """A 90 deg standard encounter at 30 m, moved back 1 s, and a DC 20 deg maneuver for it."""
    from drake_ca.core.encounter import standard_encounter
    from drake_ca.core.policy import DC, FixedManeuver

    return standard_encounter(90.0, 30.0, speed_m_s=16.67).at(-1.0), FixedManeuver(DC, 20.0)


@pytest.fixture(scope="session")
def tiny_config(tmp_path_factory) -> Path:
    """The tiny campaign file (:data:`TINY_CAMPAIGN`)."""
    path = tmp_path_factory.mktemp("cfg") / "tiny.toml"
    path.write_text(TINY_CAMPAIGN)
    return path


@pytest.fixture(scope="session")
def tiny_campaign(tiny_config, tmp_path_factory) -> Path:
    """The tiny campaign, run once on a one-worker LocalCluster: its output folder."""
    from drake_ca.evaluation.campaign.config import load_campaign_config
    from drake_ca.evaluation.campaign.runner import run_campaign

    out = tmp_path_factory.mktemp("ref") / "run"
    summary = run_campaign(load_campaign_config(tiny_config), out, workers=1, progress=False)
    assert summary["encounters"] == 70  # 30 x (model, none) + 10
    return out
