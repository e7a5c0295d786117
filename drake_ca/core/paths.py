"""Where the committed experiment files live: configs, data, models and the report.

One definition, so every layer resolves the same folder. ``training/`` sits beside the
package in a source checkout.
"""

from __future__ import annotations

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
"""The checkout's top folder (the parent of the ``drake_ca`` package)."""
TRAINING_DIR = REPO_ROOT / "training"
"""Experiment configs, classifier data, committed models, runs and the report."""
