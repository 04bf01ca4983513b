"""Command-line commands that talk to a granflow server (serve, submit, jobs, watch, fetch)."""

from __future__ import annotations

import argparse


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register the server and client subcommands on the ``granflow`` parser."""
