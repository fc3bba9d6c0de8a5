"""``python -m planner.simulate.export PLAN_DIR OUT``: the format-2 schedule.h (with tension
bands) the simulation builds, written atomically to OUT, for ``make -C firmware
SCHEDULE=OUT`` (the Due image of a real plan). Units as schedule.h: ms, counts, N.
"""

from __future__ import annotations

import sys
from pathlib import Path

from planner.core.verify import verify_folder
from planner.output.atomic import write_text_atomic
from planner.simulate.header import header_text, statics_tension


def write_header(folder: Path, out: Path) -> None:
    """The header ``tendril schedule export`` writes (the same function), for a folder that
    verify passes; otherwise exit 1 with verify's verdict."""
    verdict = verify_folder(Path(folder))
    if not verdict.ok:
        sys.exit(f"{folder}: fails verification; no header written\n{verdict.text()}")
    write_text_atomic(out, header_text(verdict, statics_tension(Path(folder))))


if __name__ == "__main__":
    write_header(Path(sys.argv[1]), Path(sys.argv[2]))
