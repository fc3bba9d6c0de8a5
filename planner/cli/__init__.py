"""The ``tendril`` command line: argparse only, one module per command; parses, calls the library, prints."""

import os

# numpy's OpenBLAS starts one thread per core on import (0.1 s) for matrices far smaller than
# it pays on; the plans' own parallelism is processes (the plot writer, batch workers). A
# user's setting wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from planner.cli.main import main  # noqa: E402 (after the environment default)

__all__ = ["main"]
