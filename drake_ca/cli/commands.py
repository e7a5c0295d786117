"""Subcommands that live beside the modules they drive, registered with ``drake-ca``.

Each registrar takes argparse's subparsers object and adds its subcommands with handlers.
"""

from __future__ import annotations

from drake_ca.evaluation.demo import add_demo_subcommands
from drake_ca.evaluation.generalisation import add_evaluate_subcommands
from drake_ca.evaluation.offline import add_offline_subcommands
from drake_ca.evaluation.orca import add_orca_subcommands
from drake_ca.flyability.classifier import add_classifier_subcommands
from drake_ca.learning.training import add_train_subcommands
from drake_ca.sim.diagrams import add_simulate_subcommands

REGISTRARS = [add_demo_subcommands, add_train_subcommands, add_simulate_subcommands, add_classifier_subcommands,
              add_offline_subcommands, add_evaluate_subcommands, add_orca_subcommands]
