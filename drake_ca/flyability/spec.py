"""The flyability spec: which veto the r* search uses, parsed once from its name.

One vocabulary for every entry point (the CLI's ``--flyability``, ``drake_ca.load_flyability``,
training and the campaign's ``flyability =``), parsed by :meth:`FlyabilitySpec.parse`:

* ``"flat"``: the closed-form rotor-thrust predicate of the flatness controller,
  :func:`drake_ca.core.lateral.flyability.committed_veto` (no margin). ``"default"`` is the same
  spec: it is what the committed model ``training/models/agent_best.json`` was trained with
  (its ``agent_run.json`` records ``"flyability": "default"`` and this predicate's hash).
* ``"classifier"``: the committed classifiers in
  :data:`drake_ca.flyability.store.DEFAULT_MODELS_DIR`. ``"model"`` is the same spec (the
  spelling of ``drake-ca range --flyability model``).
* ``"none"``: no veto.
* anything else: a models folder holding ``flyability_{dc,sc}.json`` and the model files they
  name (as written by ``drake-ca classifier fit``). A folder that resolves to
  ``DEFAULT_MODELS_DIR`` is the ``"classifier"`` spec. Names take precedence over folders:
  write ``./flat`` for a folder called ``flat``.

Every spelling of one veto parses to one (equal, hashable) spec, so the hash that provenance
records depends on the veto, not on how it was written: :meth:`FlyabilitySpec.sha256` is what
training checkpoints record (``flyability_sha256``) and ``resume`` compares;
:meth:`FlyabilitySpec.strategy_sha256` is what a campaign's provenance records per strategy.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

from drake_ca.core.config import EncounterConfig, VehicleConfig
from drake_ca.core.family import family_of
from drake_ca.core.lateral.flyability import FLAT_FLYABILITY_VERSION, FlatFlyability, committed_veto
from drake_ca.core.vertical.flyability import VerticalFlyability
from drake_ca.flyability.predict import FlyabilityModel
from drake_ca.flyability.store import (
    DEFAULT_MODELS_DIR,
    MODEL_STRATEGIES,
    ModelFileError,
    models_sha256,
    read_sidecar,
)

KINDS = ("none", "flat", "models")
"""What a spec names: no veto, the rotor-thrust predicate, or a folder of classifiers."""
NAMES = ("default", "flat", "classifier", "none")
"""The named specs; anything else is a models folder."""
ALIASES = {"default": "flat", "model": "classifier"}
"""Other accepted spellings and the canonical name each one means."""
ALLOWED = "default (= flat), flat, classifier (alias model), none or a models folder"
"""The allowed values, as every parse error names them."""


def _resolved(path) -> Path:
    return Path(path).expanduser().resolve()


@dataclass(frozen=True, kw_only=True)
class FlyabilitySpec:
    """One flyability veto (see the module docstring); build it with :meth:`parse`.

    Attributes:
        kind: ``"none"``, ``"flat"`` or ``"models"``.
        models_dir: The resolved models folder (``kind == "models"`` only, else None).
    """

    kind: str
    models_dir: Path | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind={self.kind!r} is not allowed; use one of {', '.join(KINDS)}")
        if (self.kind == "models") != (self.models_dir is not None):
            raise ValueError("models_dir is required for kind 'models' and only for it")

    @classmethod
    def parse(cls, text, *, setting: str = "flyability") -> FlyabilitySpec:
        """The spec ``text`` names (a spec is returned as it is).

        A folder must exist and hold both strategies' sidecars; the model files themselves
        are checked by :meth:`load`.

        Raises:
            ModelFileError: (a ValueError) one line naming ``setting``, the value and the
                allowed values, for an unknown name, a missing or incomplete folder.
        """
        if isinstance(text, FlyabilitySpec):
            return text
        if not isinstance(text, (str, os.PathLike)) or str(text) == "":
            raise ModelFileError(f"{setting}={text!r} is not allowed; use {ALLOWED}")
        name = ALIASES.get(str(text), str(text)) if isinstance(text, str) else None
        if name == "none":
            return cls(kind="none")
        if name == "flat":
            return cls(kind="flat")
        folder = DEFAULT_MODELS_DIR if name == "classifier" else Path(text)
        shown = f"{setting}={str(text)!r}"
        if folder.is_file():
            raise ModelFileError(f"{shown} is a file, not a models folder; use {ALLOWED}")
        if not folder.is_dir():
            raise ModelFileError(f"{shown} does not exist (neither a name nor a folder); use {ALLOWED}")
        for strategy in MODEL_STRATEGIES:
            meta = folder / f"flyability_{strategy}.json"
            if not meta.is_file():
                raise ModelFileError(f"{shown} has no {meta.name} (a folder written by `drake-ca "
                                     f"classifier fit` has one); use {ALLOWED}")
        return cls(kind="models", models_dir=_resolved(folder))

    @property
    def name(self) -> str:
        """The canonical spelling: ``"none"``, ``"flat"``, ``"classifier"`` or the folder."""
        if self.kind != "models":
            return self.kind
        return "classifier" if self.models_dir == _resolved(DEFAULT_MODELS_DIR) else str(self.models_dir)

    def files(self) -> tuple[Path, ...]:
        """The files :meth:`load` reads: each strategy's sidecar and the model file it names
        (none for ``"none"`` and ``"flat"``)."""
        if self.kind != "models":
            return ()
        out = []
        for strategy in MODEL_STRATEGIES:
            meta_path = self.models_dir / f"flyability_{strategy}.json"
            out += [meta_path, self.models_dir / read_sidecar(meta_path)["model_file"]]
        return tuple(out)

    def sha256(self) -> str:
        """What training provenance records as ``flyability_sha256`` (and ``resume`` compares).

        ``"none"`` for no veto; for ``"flat"`` the SHA-256 of the predicate's definition (its
        repr and :data:`~drake_ca.core.lateral.flyability.FLAT_FLYABILITY_VERSION`); for a folder
        :func:`drake_ca.flyability.store.models_sha256` of its classifier files.
        """
        if self.kind == "none":
            return "none"
        if self.kind == "flat":
            # A closed-form predicate: its identity is its definition (parameters and version).
            ident = f"{committed_veto()!r} version {FLAT_FLYABILITY_VERSION}"
            return hashlib.sha256(ident.encode()).hexdigest()
        return models_sha256(self.models_dir)

    def strategy_sha256(self) -> dict[str, str | None]:
        """What a campaign's provenance records as ``flyability_sha256``: per strategy, None
        for no veto, :meth:`sha256` for ``"flat"``, and for a folder the SHA-256 of its
        ``flyability_<s>.skops`` (None if that file cannot be read)."""
        return {s: self._strategy_sha256(s) for s in ("dc", "sc")}

    def _strategy_sha256(self, strategy: str) -> str | None:
        if self.kind == "none":
            return None
        if self.kind == "flat":
            return self.sha256()
        try:
            return hashlib.sha256((self.models_dir / f"flyability_{strategy}.skops").read_bytes()).hexdigest()
        except OSError:
            return None

    def load(self, encounter: EncounterConfig | None = None):
        """The veto :func:`drake_ca.core.detection.detection_ranges` takes as ``flyability=``
        (None for ``"none"``); loaded once per process and spec.

        For an ``encounter`` of the ``vc`` family, ``"flat"`` is the exact rotor predicate of
        vertical plans (:class:`~drake_ca.core.vertical.flyability.VerticalFlyability` of that
        configuration); the classifiers were fitted on lateral plans only, so a folder is refused.
        For an ``encounter`` whose vehicle is not the paper's (``--vehicle``), ``"flat"`` is the
        flat predicate of that vehicle and the classifiers (fitted on the paper's vehicle) are
        refused.
        """
        other_vehicle = encounter is not None and encounter.vehicle != VehicleConfig()
        if other_vehicle and self.kind == "models":
            raise ValueError(f"flyability={self.name!r}: the classifiers were fitted on the paper's vehicle; "
                             "another vehicle takes 'flat' (its exact rotor predicate) or 'none'")
        if encounter is not None and family_of(encounter).dimensions == 3:
            if self.kind == "models":
                raise ValueError(f"flyability={self.name!r}: the classifiers cover sc and dc only; the vc family "
                                 "takes 'flat' (its exact rotor predicate) or 'none'")
            if self.kind == "none":
                return None
            key = (self, encounter)
            if key not in _LOADED:
                lateral = FlatFlyability(encounter, margin_fraction=0.0) if other_vehicle else committed_veto()
                _LOADED[key] = VerticalFlyability(encounter, lateral=lateral)
            return _LOADED[key]
        if other_vehicle and self.kind == "flat":
            key = (self, encounter)
            if key not in _LOADED:
                _LOADED[key] = FlatFlyability(encounter, margin_fraction=0.0)
            return _LOADED[key]
        if self not in _LOADED:
            if self.kind == "none":
                _LOADED[self] = None
            elif self.kind == "flat":
                _LOADED[self] = committed_veto()
            else:
                _LOADED[self] = FlyabilityModel.load(self.models_dir)
        return _LOADED[self]


_LOADED: dict[FlyabilitySpec, object] = {}


def load_flyability(spec="default", *, encounter: EncounterConfig | None = None):
    """The veto ``spec`` names (a name, a models folder or a :class:`FlyabilitySpec`) for the
    maneuver family of ``encounter``: ``FlyabilitySpec.parse(spec).load(encounter)``."""
    return FlyabilitySpec.parse(spec).load(encounter)


def committed_classifier() -> FlyabilityModel:
    """The committed classifiers (the ``"classifier"`` spec), loaded once."""
    return load_flyability("classifier")
