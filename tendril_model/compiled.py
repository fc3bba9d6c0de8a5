"""Ahead-of-time compilation of CasADi Functions for fast numeric evaluation.

The symbolic Function stays the single source of truth; this module only turns it into C
(``Function.generate``), compiles it with the system C compiler and loads it back with
``casadi.external``. Results are cached under ``$TENDRIL_CACHE`` (default
``~/.cache/tendril``) keyed by the SHA-256 of the serialised Function, so a formula change
can never pick up a stale library. Without a compiler (or with ``TENDRIL_NO_JIT=1``) the
Function is returned unchanged and evaluated by CasADi's virtual machine.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

_loaded: dict[str, ca.Function] = {}
_by_object: dict[int, tuple[ca.Function, ca.Function]] = {}


def cache_dir() -> Path:
    return Path(os.environ.get("TENDRIL_CACHE", Path.home() / ".cache" / "tendril"))


def compiler() -> str | None:
    if os.environ.get("TENDRIL_NO_JIT"):
        return None
    return shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")


def compiled(fn: ca.Function) -> ca.Function:
    """A compiled equivalent of ``fn`` (same name, inputs and outputs), or ``fn`` itself."""
    cached = _by_object.get(id(fn))
    if cached is not None and cached[0] is fn:
        return cached[1]
    out = _compile(fn)
    _by_object[id(fn)] = (fn, out)
    return out


def _compile(fn: ca.Function) -> ca.Function:
    cc = compiler()
    if cc is None:
        return fn
    digest = hashlib.sha256(fn.serialize().encode() + ca.__version__.encode()).hexdigest()[:20]
    if digest in _loaded:
        return _loaded[digest]
    name = fn.name()
    lib = cache_dir() / f"{name}_{digest}.so"
    if not lib.exists():
        lib.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory() as tmp:
            src = Path(tmp) / f"{name}.c"
            gen = ca.CodeGenerator(f"{name}.c", {"with_header": False, "main": False})
            gen.add(fn)
            gen.generate(tmp + "/")
            tmp_lib = Path(tmp) / "lib.so"
            proc = subprocess.run([cc, "-O2", "-shared", "-fPIC", str(src), "-o", str(tmp_lib), "-lm"],
                                  capture_output=True, text=True)
            if proc.returncode != 0:
                return fn
            # atomic publish, safe against concurrent processes
            staged = lib.with_suffix(f".{os.getpid()}.tmp")
            shutil.copyfile(tmp_lib, staged)
            os.replace(staged, lib)
    out = ca.external(name, str(lib))
    _loaded[digest] = out
    return out
