"""The subcommand registrars of ``drake-ca``, one per ``cli`` module, in help order.

Each registrar takes argparse's subparsers object and adds its subcommands with handlers;
each handler parses its arguments and calls one function of a lower layer.
"""

from __future__ import annotations

from drake_ca.cli.campaign import add_campaign_subcommands
from drake_ca.cli.classifier import add_classifier_subcommands
from drake_ca.cli.demo import add_demo_subcommands
from drake_ca.cli.evaluate import add_evaluate_subcommands
from drake_ca.cli.limit import add_limit_subcommands
from drake_ca.cli.offline import add_offline_subcommands
from drake_ca.cli.orca import add_orca_subcommands
from drake_ca.cli.required_range import add_required_range_subcommands
from drake_ca.cli.simulate import add_simulate_subcommands
from drake_ca.cli.traffic import add_traffic_subcommands
from drake_ca.cli.train import add_train_subcommands
from drake_ca.cli.vehicles import add_vehicles_subcommands

REGISTRARS = [add_demo_subcommands, add_train_subcommands, add_simulate_subcommands, add_classifier_subcommands,
              add_offline_subcommands, add_evaluate_subcommands, add_orca_subcommands, add_traffic_subcommands,
              add_campaign_subcommands, add_limit_subcommands,
              add_required_range_subcommands, add_vehicles_subcommands]
