"""Where the committed experiment files live: configs, data, models and the report.

One definition, so every layer resolves the same folder.

* In a source checkout (editable install) ``training/`` sits beside the package and holds
  the configs, the classifier data, the committed models, the runs and the report.
* The committed models are also package data: ``drake_ca/data/models`` is a symlink to
  ``training/models`` in the checkout, and a built wheel carries copies of the files the
  commands need (``agent_best.json``, ``agent_history.csv``, ``agent_run.json``,
  ``flyability_*.skops`` + ``.json``, ``metrics.json``; the list is ``[tool.setuptools.
  package-data]`` in ``pyproject.toml``). :data:`MODELS_DIR` is ``training/models`` when the
  checkout has it, else the installed package data, so ``drake-ca demo`` works from any
  folder after ``pip install drake-ca-*.whl``.
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
"""The checkout's top folder (the parent of the ``drake_ca`` package)."""
TRAINING_DIR = REPO_ROOT / "training"
"""Experiment configs, classifier data, committed models, runs and the report (checkout only)."""
PACKAGE_MODELS_DIR = Path(str(importlib.resources.files("drake_ca"))) / "data" / "models"
"""The committed models as installed package data."""


def _models_dir() -> Path:
    checkout = TRAINING_DIR / "models"
    return checkout if checkout.is_dir() else PACKAGE_MODELS_DIR


MODELS_DIR = _models_dir()
"""The committed network, its history and the flyability classifiers (see the module doc)."""
DEFAULT_POLICY = MODELS_DIR / "agent_best.json"
"""The committed network: what ``evaluate``, ``demo``, ``required-range`` and a campaign without
``model`` fly."""
