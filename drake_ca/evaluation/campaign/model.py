"""The campaign's network file, read once: what the campaign flies and detects with.

:func:`load_campaign_model` reads the file through the one loader
(:func:`drake_ca.core.network_io.load_network`, parsed once per process) and keeps, typed, what
the campaign takes from it: the encounter configuration it flies (the defaults with the file's
maneuver family and ``vc`` settings), the policy with the file's input scaling, its R_req table
and the file's hash. The campaign config validates with it and the driver passes its parts down,
so no later step reads the file again.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

from drake_ca.core.config import EncounterConfig, VerticalEncounterConfig
from drake_ca.core.network import NetworkBatch
from drake_ca.core.network_genome import Genome
from drake_ca.core.network_io import encounter_config_from_document, load_network
from drake_ca.core.required_range import RequiredRange


@dataclass(frozen=True)
class CampaignModel:
    """A campaign's network file (module docstring)."""

    path: Path
    sha256: str
    """SHA-256 of the file's bytes (the provenance's ``model_sha256``)."""
    genome: Genome = field(repr=False)
    document: dict = field(repr=False)
    encounter: EncounterConfig
    """What the campaign flies: the defaults with the file's maneuver family and ``vc`` settings
    (``EncounterConfig()`` itself for a file without a ``maneuver`` section, the paper's sc/dc)."""
    policy_config: EncounterConfig
    """:attr:`encounter` with the file's input scaling: the configuration the network decides in
    (as :func:`drake_ca.sim.simulation.load_policy_file` gives it)."""
    required_range: RequiredRange | None
    """The file's ``required_range`` section (None without one)."""

    @property
    def policy(self) -> NetworkBatch:
        """The network as a batch policy."""
        return NetworkBatch([self.genome])


def flown_encounter(doc: dict) -> EncounterConfig:
    """The encounter configuration a campaign flies with the network document ``doc``: the
    defaults with its maneuver family and ``vc`` settings
    (:func:`drake_ca.core.network_io.encounter_config_from_document`)."""
    if doc.get("maneuver") is None:
        return EncounterConfig()
    model = encounter_config_from_document(doc)
    base = {f.name: getattr(EncounterConfig(), f.name) for f in fields(EncounterConfig)}
    base["maneuver_family"] = model.maneuver_family
    if isinstance(model, VerticalEncounterConfig):
        extra = {f.name: getattr(model, f.name) for f in fields(VerticalEncounterConfig) if f.name not in base}
        return VerticalEncounterConfig(**base, **extra)
    return EncounterConfig(**base)


def load_campaign_model(path, *, shown: str) -> CampaignModel:
    """The campaign's model at ``path``; a missing or malformed file is a one-line ValueError
    naming ``campaign.model`` (``shown``: the file as the config gives it)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"campaign config: campaign.model={shown!r} is not allowed; the network file does not exist")
    try:
        genome, doc = load_network(path)
        data = path.read_bytes()
    except (OSError, ValueError) as exc:
        raise ValueError(f"campaign config: campaign.model: {str(exc).splitlines()[0]}") from None
    encounter = flown_encounter(doc)
    scaling = doc["input_scaling"]
    policy_config = replace(encounter, position_bound_m=float(scaling["position_bound_m"]),
                            velocity_bound_m_s=float(scaling["velocity_bound_m_s"]))
    table = doc.get("required_range")
    return CampaignModel(path=path, sha256=hashlib.sha256(data).hexdigest(), genome=genome, document=doc,
                         encounter=encounter, policy_config=policy_config,
                         required_range=None if table is None else RequiredRange.from_dict(table))


__all__ = ["CampaignModel", "flown_encounter", "load_campaign_model"]
