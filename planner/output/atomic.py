"""Atomic file writes and the up-front checks of output locations.

A write goes to a temporary file in the target's folder, then ``os.replace``: a crash or an
error mid-write leaves the previous file (or nothing) in place, never a half-written one.
Temporary files and folders are created private (0600/0700 by ``tempfile``); they get the
user's normal permissions (0666/0777 less the umask) just before the rename.

:func:`check_output_path` is what every command runs on each output location before any
work starts: a location that cannot be created or written (a file where a folder must be,
an unwritable, read-only or virtual file system) is refused with one line naming the flag.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

from planner.core.errors import PlanInputError


def current_umask() -> int:
    """The process umask (read by setting it and restoring it at once)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def file_mode() -> int:
    """The mode a new file gets from ``open()``: 0o666 less the umask."""
    return 0o666 & ~current_umask()


def folder_mode() -> int:
    """The mode a new folder gets from ``mkdir()``: 0o777 less the umask."""
    return 0o777 & ~current_umask()


def _nearest_existing(path: Path) -> Path:
    anc = path
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    return anc


def check_output_path(path: str | Path, flag: str, *, folder: bool = False) -> None:
    """Refuse (PlanInputError, one line naming ``flag``) an output location that cannot be
    written: a folder where a file must be (or, ``folder=True``, a file where a folder must
    be), a file where a parent folder must be, or a nearest existing parent folder in which no
    file can be created (unwritable, read-only or virtual file system; tried with a temporary
    file that is removed at once). Missing parent folders are fine: the writers create them.
    Creates nothing that stays."""
    path = Path(path)
    if folder and path.exists() and not path.is_dir():
        raise PlanInputError(f"{flag} {path}: expected a folder, found a file")
    if not folder and path.is_dir():
        raise PlanInputError(f"{flag} {path}: is a folder; expected a file name")
    anc = _nearest_existing(path.parent if str(path.parent) else Path("."))
    if not anc.is_dir():
        raise PlanInputError(f"{flag} {path}: {anc} is a file; expected a folder there")
    try:
        fd, probe = tempfile.mkstemp(prefix=".tendril-probe-", dir=anc)
    except OSError as exc:
        raise PlanInputError(f"{flag} {path}: cannot write in folder {anc} ({exc.strerror or exc}); expected a "
                             "writable location") from None
    os.close(fd)
    os.unlink(probe)


def make_parents(path: str | Path, flag: str) -> None:
    """Create the missing parent folders of ``path`` (PlanInputError naming ``flag`` if that fails)."""
    parent = Path(path).parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PlanInputError(f"{flag} {path}: cannot create the folder {parent} ({exc.strerror or exc})") from None


@contextmanager
def atomic_open(path: str | Path, mode: str = "w") -> Iterator[IO]:
    """Open a temporary sibling of ``path`` for writing; it replaces ``path`` on success, with
    the user's normal file permissions. Missing parent folders are created."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    folder.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, mode, **({} if "b" in mode else {"encoding": "utf-8"})) as fh:
            yield fh
        os.chmod(tmp, file_mode())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically (:func:`atomic_open`)."""
    with atomic_open(path, "w") as fh:
        fh.write(text)


def write_files_atomic(files: list[tuple[Path, bytes]]) -> None:
    """Write every file to a temporary sibling first, then rename them all into place; if any
    write fails, no target is touched (the temporaries are removed). Missing parent folders
    are created; the files get the user's normal permissions."""
    temps: list[tuple[str, Path]] = []
    try:
        for path, blob in files:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
            temps.append((tmp, path))
            with os.fdopen(fd, "wb") as fh:
                fh.write(blob)
            os.chmod(tmp, file_mode())
    except BaseException:
        for tmp, _ in temps:
            Path(tmp).unlink(missing_ok=True)
        raise
    for tmp, path in temps:
        os.replace(tmp, path)
