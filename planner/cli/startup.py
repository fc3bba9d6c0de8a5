"""How long the process took to reach the command's own work (s), for plan.json's timing."""

from __future__ import annotations

import os
from pathlib import Path


def process_age_s() -> float | None:
    """Seconds since this process started (Linux /proc), or None where that is unknown."""
    try:
        ticks = int(Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()[19])
        uptime = float(Path("/proc/uptime").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None
    return max(uptime - ticks / os.sysconf("SC_CLK_TCK"), 0.0)


#: Wall-clock seconds from the process start to the command's own work (interpreter and
#: imports), recorded by main() for plan.json's ``timing.startup_s``.
STARTUP: dict[str, float | None] = {"startup_s": None}
