"""``python -m planner.simulate.export PLAN_DIR OUT``: the format-2 schedule.h (with tension
bands) the simulation builds, written atomically to OUT, for ``make -C firmware
SCHEDULE=OUT`` (the Due image of a real plan). Units as schedule.h: ms, counts, N.
"""

from __future__ import annotations

import sys
from pathlib import Path

from planner.output.atomic import write_text_atomic
from planner.simulate.setup import load_inputs


def write_header(folder: Path, out: Path) -> None:
    write_text_atomic(out, load_inputs(Path(folder)).header)


if __name__ == "__main__":
    write_header(Path(sys.argv[1]), Path(sys.argv[2]))
