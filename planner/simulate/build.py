"""Builds the firmware core and the host simulation (firmware/core, firmware/host) with a
plan's schedule.h into a shared library, with the C compiler the project already uses
(tendril_model.compiled.compiler: $CC or gcc), cached under the same folder
(tendril_model.compiled.cache_dir()/firmware). Every file but schedule_flash.c is compiled
once per source version (objects keyed by the sources and flags); a plan then costs one small
compile of schedule_flash.c with its header and a link (keyed by the header too).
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
CFLAGS = ("-std=c11", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-fPIC")
SCHEDULE_UNIT = FIRMWARE / "core" / "schedule_flash.c"


def sources() -> list[Path]:
    """The C files of the host library but schedule_flash.c: the core, the host adapter, plant and simulation."""
    return [p for p in sorted((FIRMWARE / "core").glob("*.c")) + sorted((FIRMWARE / "host").glob("*.c"))
            if p != SCHEDULE_UNIT]


def _source_key(cc: str) -> str:
    h = hashlib.sha256(cc.encode() + b"\0" + " ".join(CFLAGS).encode())
    for path in [*sources(), SCHEDULE_UNIT, *sorted(FIRMWARE.glob("*/*.h"))]:
        h.update(path.name.encode() + b"\0" + path.read_bytes())
    return h.hexdigest()[:24]


def _compile(cc: str, args: list[str]) -> None:
    run = subprocess.run([cc, *args], capture_output=True, text=True)
    if run.returncode != 0:
        raise RuntimeError(f"firmware build failed ({cc}): {' / '.join(run.stderr.strip().splitlines()[:3])}")


def _objects(cc: str, key: str) -> Path:
    """The archive of the compiled sources (built once per source version)."""
    archive = cache_dir() / "firmware" / f"fw_objects_{key}.a"
    if archive.exists():
        return archive
    with tempfile.TemporaryDirectory() as tmp:
        objs = []
        for src in sources():
            obj = Path(tmp) / f"{src.parent.name}_{src.stem}.o"
            _compile(cc, [*CFLAGS, "-I", str(FIRMWARE / "core"), "-c", str(src), "-o", str(obj)])
            objs.append(str(obj))

        def write(staged: Path) -> None:
            run = subprocess.run(["ar", "rcs", str(staged), *objs], capture_output=True, text=True)
            if run.returncode != 0:
                raise RuntimeError(f"firmware build failed (ar): {run.stderr.strip()}")

        publish(archive, write)
    return archive


def build_host_library(header: str) -> Path:
    """The path of the host simulation library with ``header`` as its schedule.h (built if not cached).
    Raises PlanInputError when there is no C compiler, RuntimeError when the build fails."""
    cc = compiler()
    if cc is None:
        raise PlanInputError("tendril simulate needs a C compiler (gcc, or $CC); none found "
                             "(or TENDRIL_NO_JIT is set)")
    key = _source_key(cc)
    digest = hashlib.sha256(key.encode() + header.encode()).hexdigest()[:24]
    lib = cache_dir() / "firmware" / f"tendril_fw_sim_{digest}.so"
    if lib.exists():
        return lib
    archive = _objects(cc, key)
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "schedule.h").write_text(header)

        def write(staged: Path) -> None:
            _compile(cc, [*CFLAGS, "-shared", "-I", tmp, "-I", str(FIRMWARE / "core"), str(SCHEDULE_UNIT),
                          "-Wl,--whole-archive", str(archive), "-Wl,--no-whole-archive", "-o", str(staged), "-lm"])

        publish(lib, write)
    return lib
