"""Benchmark workbench sub-commands (benchmark, hidden, score) — registered by the CLI."""

from __future__ import annotations

import argparse


def add_subcommands(sub: argparse._SubParsersAction) -> None:
    """Register the workbench sub-commands on the ``dablib-fmi`` parser."""
