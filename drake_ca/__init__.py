"""drake-ca: cooperative reciprocal collision avoidance for quadcopters in Drake.

The public Python API is the handful of names below; everything else lives in the layered
subpackages (``core`` < ``systems`` < ``sim`` < ``flyability`` < ``learning`` <
``evaluation`` < ``cli``). The names are loaded on first use, so ``import drake_ca.core``
stays free of Drake.

Example:
    >>> import drake_ca as dc
    >>> policy, config = dc.load_policy()           # the committed network
    >>> flyable = dc.load_flyability(encounter=config)  # its veto (rotor thrusts of its family)
    >>> res = dc.detection_ranges(policy, [90.0, 180.0], config=config, flyability=flyable)
    >>> bool((res.r_star_m < config.r_max_m).all())  # r* (m), one per policy and angle
    True
    >>> sc5 = dc.FixedManeuver(dc.SC, 5.0)            # or a fixed maneuver: speed change 5 m/s
    >>> float(dc.detection_ranges(sc5, [180.0]).r_star_m[0, 0]) > 0
    True
    >>> enc = dc.simulate(angle_deg=180.0, range_m=float(res.r_star_m[0, 1]), policy=policy,
    ...                   encounter_config=config)   # fly it in Drake
    >>> enc.collided, enc.min_separation_m > enc.collision_distance_m
    (False, True)
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "EncounterConfig": "drake_ca.core.config",
    "VerticalEncounterConfig": "drake_ca.core.config",
    "RequiredRange": "drake_ca.core.required_range",
    "SensorModel": "drake_ca.core.required_range",
    "VehicleConfig": "drake_ca.core.config",
    "Encounter": "drake_ca.core.encounter",
    "standard_encounter": "drake_ca.core.encounter",
    "SearchConfig": "drake_ca.core.detection",
    "DetectionResult": "drake_ca.core.detection",
    "detection_ranges": "drake_ca.core.detection",
    "FixedManeuver": "drake_ca.core.policy",
    "SC": "drake_ca.core.policy",
    "DC": "drake_ca.core.policy",
    "simulate": "drake_ca.sim.simulation",
    "EncounterResult": "drake_ca.sim.simulation",
    "FlyabilitySpec": "drake_ca.flyability.spec",
}

__all__ = sorted([*_EXPORTS, "load_flyability", "load_policy", "load_required_range"])


def load_policy(path=None):
    """The committed network, or the network file at ``path``, ready to fly.

    Returns:
        ``(policy, config)``: a batch policy for :func:`detection_ranges` and
        :func:`simulate`, and the :class:`EncounterConfig` with the network's input scaling.

    Raises:
        ValueError: the file is missing or malformed.
    """
    from drake_ca.evaluation.generalisation import load_policy as _load

    batch, _genome, _doc, config, _path = _load(path)
    return batch, config


def load_required_range(path=None, *, peers="cooperative", coordination="observed"):
    """R_req the network file at ``path`` records (default: the committed network), or None.

    Args:
        path: a network JSON file (None: the committed network).
        peers: ``"cooperative"``, the table against a cooperating twin (the split), or ``"any"``,
            the hedge protocol's table covering a cooperating twin, a straight peer and an ORCA peer.
        coordination: with ``peers="any"``, the table of this coordination source
            (``"observed"`` or ``"broadcast_id"``).

    Returns:
        a :class:`RequiredRange`: ``.r_req_m(angle_deg, closing_speed_m_s)``, the table over the
        approach angle, and the :class:`SensorModel` it holds on.
    """
    from drake_ca.evaluation.generalisation import DEFAULT_POLICY
    from drake_ca.evaluation.required_range import load_required_range as _load

    return _load(DEFAULT_POLICY if path is None else path, peers=peers, coordination=coordination)


def load_flyability(spec="default", *, encounter=None):
    """The flyability veto ``spec`` names, as :func:`detection_ranges` takes it (``flyability=``).

    Args:
        spec: a :class:`FlyabilitySpec` or its name: ``"default"`` (= ``"flat"``, the exact
            rotor-thrust predicate), ``"classifier"`` (= ``"model"``, the committed
            classifiers of lateral plans), ``"none"`` (returns None: no veto) or a models folder.
        encounter: the configuration whose maneuver family the veto must cover (the second
            value of :func:`load_policy`); None: the paper's lateral family.

    Raises:
        ValueError: an unknown name, or a folder without the classifier files (one line).
    """
    from drake_ca.flyability.spec import load_flyability as _load

    return _load(spec, encounter=encounter)


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'drake_ca' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *_EXPORTS])
