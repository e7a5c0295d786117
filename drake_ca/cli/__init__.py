"""The ``drake-ca`` command line: argument parsing and subcommands only.

Each subcommand module parses its arguments and calls one function of a lower layer; the
entry point is :func:`drake_ca.cli.main.main`.
"""
