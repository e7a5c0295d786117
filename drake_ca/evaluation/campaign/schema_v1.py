"""The one reader of campaign files of schema version 1 (a file without ``schema_version``).

Version 1 is the layout of every campaign file written before the version was stated. Its keys
and their defaults are frozen here (:data:`V1_DEFAULTS`), so a change of the current defaults
never changes what a version-1 file means. :func:`upgrade` turns a version-1 document into the
current layout with every key written out; :func:`digest_document` is version 1's digest rule:
the factors added after the first campaigns were left out of the digest while at their
defaults (:data:`V1_OMITTED_AT_DEFAULT`), and ``max_time_to_closest_s`` while None, so that each
file kept its digest as factors were added. A version-1 file keeps the digest its runs
recorded; version 2 (:mod:`drake_ca.evaluation.campaign.config`) digests every setting.
"""

from __future__ import annotations

V1_DEFAULTS = {
    "campaign": {"name": "campaign", "seed": 0, "controller": "flatness", "model": "", "flyability": "default",
                 "chunk_size": 25, "lead_time_s": 1.0, "sensor_period_s": 0.01, "accuracy": 0.01,
                 "max_time_to_closest_s": None},
    "sampler": {"angle_deg": (0.0, 180.0), "speed_m_s": (10.0, 16.67), "near_miss_share": 0.2,
                "near_miss_max_factor": 3.0, "head_on_share": 0.0, "head_on_band_deg": (150.0, 180.0)},
    "offline": {"points": 101, "angle_step_deg": 1.0},
    "nominal": {"position_noise_std_m": 0.1, "velocity_noise_std_m_s": 0.1, "latency_s": 0.05,
                "position_bias_std_m": 0.0, "velocity_bias_std_m_s": 0.0, "dropout_probability": 0.0,
                "speed_mismatch": False, "peer": "cooperative", "detection": "multiple", "range_multiple": 1.0,
                "range_m": 50.0, "estimator": "none", "r_req_latency_s": None, "world_heading": False,
                "world_mirror": False, "monitor": False, "monitor_margin_m": 0.3, "monitor_hold_clear_m": 0.0,
                "monitor_early_vz_m_s": 0.0, "monitor_confirm_role": False, "controller": ""},
    "sweep": {"name": None, "samples": None, "policies": ("model", "none"), "set": {}, "vary": {}},
}
"""Every key of a version-1 file, by section, with its default (a sweep's name and samples are
required); the nominal factors in the order a version-1 digest lists them."""
V1_OMITTED_AT_DEFAULT = {"estimator": "none", "r_req_latency_s": None, "world_heading": False,
                         "world_mirror": False, "monitor": False, "monitor_margin_m": 0.3, "controller": "",
                         "monitor_hold_clear_m": 0.0, "monitor_early_vz_m_s": 0.0,
                         "monitor_confirm_role": False}
"""The factors version 1 left out of the digest while at these values."""


def _keys(raw: dict, where: str, section: str) -> dict:
    allowed = V1_DEFAULTS[section]
    names = "factors" if section == "nominal" else "keys"
    for key in raw:
        if key not in allowed:
            raise ValueError(f"campaign config: unknown key {where}.{key!s}; allowed {names}: "
                             f"{', '.join(sorted(allowed))}")
    return dict(raw)


def upgrade(raw: dict) -> dict:
    """A version-1 document in the current layout: every key given, the missing ones at their
    version-1 defaults, and ``campaign.schema_version = 1``. An unknown key is a one-line
    ValueError naming it and the allowed ones."""
    top = ("campaign", "sampler", "offline", "nominal", "sweep")
    for key in raw:
        if key not in top:
            raise ValueError(f"campaign config: unknown key {key}; allowed sections: {', '.join(sorted(top))}")
    out = {section: {**V1_DEFAULTS[section], **_keys(raw.get(section, {}), section, section)}
           for section in ("campaign", "sampler", "offline", "nominal")}
    out["campaign"]["schema_version"] = 1
    sweeps = []
    for i, sweep in enumerate(raw.get("sweep", [])):
        sweep = _keys(sweep, f"sweep[{i}]", "sweep")
        if "name" not in sweep or "samples" not in sweep:
            raise ValueError(f"campaign config: sweep[{i}] needs a name and samples")
        for part in ("set", "vary"):
            for key in sweep.get(part, {}):
                if key not in V1_DEFAULTS["nominal"]:
                    raise ValueError(f"campaign config: unknown key sweep {sweep['name']!r}.{part}.{key}; "
                                     f"allowed factors: {', '.join(V1_DEFAULTS['nominal'])}")
        sweeps.append({**V1_DEFAULTS["sweep"], **sweep})
    out["sweep"] = sweeps
    return out


def digest_document(doc: dict) -> dict:
    """The version-1 form of a config's plain data (``CampaignConfig.to_dict`` of version 2,
    which names every setting): what a version-1 digest hashes and its ``campaign.json``
    records (module docstring)."""
    out = {key: doc[key] for key in V1_DEFAULTS["campaign"]}
    if out["max_time_to_closest_s"] is None:
        out.pop("max_time_to_closest_s")
    out.update(sampler=doc["sampler"], offline=doc["offline"])
    out["nominal"] = {key: doc["nominal"][key] for key in V1_DEFAULTS["nominal"]
                      if key not in V1_OMITTED_AT_DEFAULT or doc["nominal"][key] != V1_OMITTED_AT_DEFAULT[key]}
    out["sweeps"] = doc["sweeps"]
    return out


__all__ = ["V1_DEFAULTS", "V1_OMITTED_AT_DEFAULT", "digest_document", "upgrade"]
