"""The drake-ca command line."""

from drake_ca.cli.main import main

__all__ = ["main"]
