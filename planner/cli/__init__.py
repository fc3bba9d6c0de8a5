"""The ``tendril`` command line: argparse only, one module per command; parses, calls the library, prints."""

from planner.cli.main import main

__all__ = ["main"]
