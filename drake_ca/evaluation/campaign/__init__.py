"""Monte Carlo encounter campaigns: config, sampler, Dask runner and report (docs/campaign.md)."""

from drake_ca.evaluation.campaign.config import CampaignConfig, load_campaign_config
from drake_ca.evaluation.campaign.runner import read_results, run_campaign

__all__ = ["CampaignConfig", "load_campaign_config", "read_results", "run_campaign"]
