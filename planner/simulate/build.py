"""Builds the firmware core and the host simulation (firmware/core, firmware/host) with a
plan's schedule.h into a shared library, with the C compiler the project already uses
(tendril_model.compiled.compiler: $CC or gcc), cached under the same folder
(tendril_model.compiled.cache_dir()/firmware) keyed by the sources, the header and the flags.
No physical quantities.
"""

from __future__ import annotations

import hashlib
import subprocess
import tempfile
from pathlib import Path

from planner.core.errors import PlanInputError
from tendril_model.compiled import cache_dir, compiler, publish

FIRMWARE = Path(__file__).resolve().parents[2] / "firmware"
CFLAGS = ("-std=c11", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-fPIC", "-shared")


def sources() -> list[Path]:
    """The C files of the host library: the core and the host adapter, simulation and plant."""
    return sorted((FIRMWARE / "core").glob("*.c")) + sorted((FIRMWARE / "host").glob("*.c"))


def _key(header: str, cc: str) -> str:
    h = hashlib.sha256(cc.encode() + b"\0" + " ".join(CFLAGS).encode() + b"\0" + header.encode())
    for path in sources() + sorted(FIRMWARE.glob("*/*.h")):
        h.update(path.name.encode() + b"\0" + path.read_bytes())
    return h.hexdigest()[:24]


def build_host_library(header: str) -> Path:
    """The path of the host simulation library with ``header`` as its schedule.h (built if not cached).
    Raises PlanInputError when there is no C compiler or the build fails."""
    cc = compiler()
    if cc is None:
        raise PlanInputError("tendril simulate needs a C compiler (gcc, or $CC); none found "
                             "(or TENDRIL_NO_JIT is set)")
    lib = cache_dir() / "firmware" / f"tendril_fw_sim_{_key(header, cc)}.so"
    if lib.exists():
        return lib
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "schedule.h").write_text(header)

        def write(staged: Path) -> None:
            cmd = [cc, *CFLAGS, "-I", tmp, "-I", str(FIRMWARE / "core"), *map(str, sources()), "-o", str(staged),
                   "-lm"]
            run = subprocess.run(cmd, capture_output=True, text=True)
            if run.returncode != 0:
                raise RuntimeError(f"firmware build failed ({cc}): {run.stderr.strip().splitlines()[:3]}")

        publish(lib, write)
    return lib
