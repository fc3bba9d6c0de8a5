"""Which files a scene was built from: every file :func:`scenes.loaders.load_scene` reads
(the scene file, a TOML scene's ``file =`` meshes, a URDF's meshes, an overlay and what it
includes, an STL/OBJ's sidecar TOML), each with its role and the sha256 of its bytes. No units (paths and hashes).

The loaders call :func:`note_file` as they read; :func:`recording` collects the notes of one
top-level load (nested loads, an overlay's include, add to the same list).
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from pathlib import Path

ROLES = ("scene", "mesh", "overlay", "urdf-mesh", "sidecar")

_FILES: ContextVar[list[dict] | None] = ContextVar("tendril_scene_files", default=None)


def file_sha256(path: str | Path) -> str:
    """The sha256 (hex) of a file's bytes (OSError when it cannot be read)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@contextmanager
def recording() -> Iterator[list[dict]]:
    """Collect the files noted while the block runs; an enclosing recording's list is reused."""
    files = _FILES.get()
    if files is not None:
        yield files
        return
    token = _FILES.set([])
    try:
        yield _FILES.get()
    finally:
        _FILES.reset(token)


def note_file(path: str | Path, role: str) -> None:
    """Record that a scene file was read (absolute path, role, sha256); once per path, the
    first role kept. Outside :func:`recording` nothing happens."""
    files = _FILES.get()
    if files is None:
        return
    if role not in ROLES:
        raise ValueError(f"unknown scene file role {role!r}")
    p = os.path.abspath(str(path))
    if any(f["path"] == p for f in files):
        return
    try:
        sha = file_sha256(p)
    except OSError:
        return  # the loader reports the unreadable file itself
    files.append({"path": p, "role": role, "sha256": sha})
