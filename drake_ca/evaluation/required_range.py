"""R_req of a network file: computed (:mod:`drake_ca.core.required_range`) and recorded in it.

``drake-ca required-range [--policy FILE] [--write]`` (:mod:`drake_ca.cli.required_range`)
calls :func:`model_required_range`; with ``write`` the file gains (or has replaced) its
``required_range`` section, written through a temporary file and a rename. The network itself
is untouched, so a training run's ``best.json`` plus this step reproduces the committed file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm import tqdm

from drake_ca.core.atomic import write_json_atomic
from drake_ca.core.family import family_of
from drake_ca.core.network import NetworkBatch, load_network
from drake_ca.core.network_io import encounter_config_from_document
from drake_ca.core.required_range import (
    DEFAULT_ANGLES_DEG,
    RequiredRange,
    SensorModel,
    required_ranges,
)

CHUNK_ANGLES = 3
"""Angles per computation step (the progress bar's unit); the draws are the same in each."""


def model_required_range(path, *, sensor: SensorModel | None = None, angles_deg=None, write: bool = False,
                         progress: bool = True) -> RequiredRange:
    """R_req of the network file at ``path`` (a ``vc`` model) at ``angles_deg`` (default
    :data:`~drake_ca.core.required_range.DEFAULT_ANGLES_DEG`); with ``write``, recorded in it."""
    path = Path(path)
    genome, doc = load_network(path)
    config = encounter_config_from_document(doc)
    if not family_of(config).has_required_range:
        raise ValueError(f"policy {str(path)!r}: R_req is defined for the vertical family (vc) only; "
                         f"this network is {config.maneuver_family}")
    sensor = SensorModel() if sensor is None else sensor
    angles = DEFAULT_ANGLES_DEG if angles_deg is None else np.atleast_1d(np.asarray(angles_deg, dtype=float))
    policy = NetworkBatch([genome])
    parts = []
    chunks = [angles[i:i + CHUNK_ANGLES] for i in range(0, angles.size, CHUNK_ANGLES)]
    for chunk in tqdm(chunks, desc="R_req", unit="step", disable=not progress):
        parts.append(required_ranges(policy, chunk, config=config, sensor=sensor))
    result = RequiredRange(angles, *(np.concatenate([getattr(p, k) for p in parts])
                                     for k in ("time_to_go_s", "r_req_nominal_m", "excluded")), sensor,
                           parts[0].floor_m)
    if write:
        doc = dict(doc)
        doc["required_range"] = result.as_dict()
        write_json_atomic(path, doc)
    return result


def load_required_range(path) -> RequiredRange | None:
    """The R_req a network file records (None if it has none)."""
    _, doc = load_network(path)
    data = doc.get("required_range")
    return None if data is None else RequiredRange.from_dict(data)


__all__ = ["CHUNK_ANGLES", "load_required_range", "model_required_range"]
