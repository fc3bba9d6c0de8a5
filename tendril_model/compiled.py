"""Ahead-of-time compilation of CasADi Functions for fast numeric evaluation.

The symbolic Function stays the single source of truth; this module only turns it into C
(``Function.generate``), compiles it with the system C compiler and loads it back with
``casadi.external``. Results are cached under ``$TENDRIL_CACHE`` (default
``~/.cache/tendril``) keyed by the SHA-256 of the serialised Function, so a formula change
can never pick up a stale library. Without a compiler (or with ``TENDRIL_NO_JIT=1``) the
Function is returned unchanged and evaluated by CasADi's virtual machine.
``compiled_group`` does the same for a group of functions in one library, and reports how
long the build took. No physical quantities: functions in, functions out.
"""

from __future__ import annotations

import functools
import hashlib
import os
import shutil
import subprocess
import tempfile
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

_loaded: dict[str, ca.Function] = {}
_by_object: dict[int, tuple[ca.Function, ca.Function]] = {}

#: What the libraries hold, for the one line said before they are compiled (by prefix; any
#: other prefix is one of the robot model's functions, compiled one by one).
COMPILE_LABELS = {"ocp_stages": "the optimal planner's per-knot functions",
                  "ocp_fatrop_stages": "FATROP's stage functions",
                  "ocp_fatrop": "FATROP's solver for this problem and knot count"}
MODEL_LABEL = "the robot model's functions for this robot"
#: First-time estimates (s, this project's 2-core machine) until this machine has measured its own.
COMPILE_ESTIMATE_S = {"ocp_stages": 3.0, "ocp_fatrop_stages": 8.0, "ocp_fatrop": 4.0, "model": 3.5}
_ESTIMATES_FILE = "compile_times.json"
_announce: list[Callable[[str], None]] = []
_said: set[str] = set()
_spent: dict[str, float] = {}  # seconds of compilation in this process, by label key
TOTAL_COMPILE_S = [0.0]  # every C build of this process (s), for the plan's timing


def announce_compiles(say: Callable[[str], None] | None) -> None:
    """Call ``say(line)`` once per kind of library before it is compiled in this process
    ("compiling ... once per machine, about N s"); None: say nothing."""
    _announce[:] = [say] if say is not None else []


def _estimate_key(prefix: str) -> str:
    return prefix if prefix in COMPILE_LABELS else "model"


def _estimate_s(key: str) -> float:
    try:
        import json

        return float(json.loads((cache_dir() / _ESTIMATES_FILE).read_text())[key])
    except (OSError, ValueError, KeyError, TypeError):
        return COMPILE_ESTIMATE_S[key]


def _record_s(key: str, seconds: float) -> None:
    import json

    _spent[key] = _spent.get(key, 0.0) + seconds
    TOTAL_COMPILE_S[0] += seconds
    path = cache_dir() / _ESTIMATES_FILE
    try:
        times = json.loads(path.read_text()) if path.exists() else {}
        times[key] = round(_spent[key], 2)
        publish(path, lambda staged: staged.write_text(json.dumps(times, sort_keys=True)))
    except (OSError, ValueError) as exc:
        # the build itself is cached elsewhere (or stays interpreted); what is lost is only the
        # next first-time compile's "about N s", which then falls back to COMPILE_ESTIMATE_S
        warnings.warn(f"{path}: could not keep the measured compile time ({exc}); the next first compile "
                      f"on this machine quotes the built-in estimate", RuntimeWarning, stacklevel=2)


def _say_compiling(prefix: str) -> None:
    key = _estimate_key(prefix)
    if key in _said or not _announce:
        return
    _said.add(key)
    label = COMPILE_LABELS.get(prefix, MODEL_LABEL)
    _announce[0](f"compiling {label} with the C compiler: once per machine (cached in {cache_dir()}), "
                 f"about {_estimate_s(key):.0f} s")


def cache_dir() -> Path:
    """``$TENDRIL_CACHE`` (default ``~/.cache/tendril``), absolute: libraries are linked and
    loaded by this path, sometimes from another working directory."""
    return Path(os.environ.get("TENDRIL_CACHE", Path.home() / ".cache" / "tendril")).expanduser().absolute()


@functools.cache
def source_digest(folder: Path) -> bytes:
    """SHA-256 of the Python source in ``folder`` (file names and bytes, sorted), once per
    process: part of the keys of caches whose contents those modules' formulas define."""
    h = hashlib.sha256()
    for path in sorted(Path(folder).glob("*.py")):
        h.update(path.name.encode() + b"\0" + path.read_bytes())
    return h.digest()


def publish(path: Path, write: Callable[[Path], object]) -> None:
    """Put a cache entry at ``path`` atomically: ``write(staged)`` fills a file next to it,
    which then replaces ``path`` (safe against concurrent processes; a reader sees the old
    entry or the new one, never a half-written one). Raises OSError if the cache is not
    writable."""
    path.parent.mkdir(parents=True, exist_ok=True)
    staged = path.with_suffix(f".{os.getpid()}.tmp")
    try:
        write(staged)
        os.replace(staged, path)
    finally:
        staged.unlink(missing_ok=True)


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
        try:
            if _build_group({name: fn}, name, lib, cc, "-O2"):
                return fn
        except OSError:             # an unwritable cache: stay interpreted
            return fn
    out = ca.external(name, str(lib))
    _loaded[digest] = out
    return out


@dataclass(frozen=True)
class GroupReport:
    """How a group of functions is evaluated: ``status`` is "loaded" (from the disk cache),
    "compiled" (now, taking ``compile_s`` s) or "interpreted" (``reason`` says why); ``load_s``
    is the time to load the library (s)."""

    status: str
    key: str
    compile_s: float = 0.0
    load_s: float = 0.0
    reason: str = ""

    def to_json(self) -> dict:
        return {"status": self.status, "key": self.key, "compile_s": self.compile_s, "load_s": self.load_s,
                **({"reason": self.reason} if self.reason else {})}


def group_key(functions: dict[str, ca.Function]) -> str:
    """SHA-256 (hex, 24 digits) of CasADi's version and the functions' serialisations."""
    h = hashlib.sha256(ca.__version__.encode())
    for name in sorted(functions):
        h.update(name.encode() + b"\0" + functions[name].serialize().encode() + b"\0")
    return h.hexdigest()[:24]


def compiled_group(functions: dict[str, ca.Function], prefix: str, optimisation: str = "-O1",
                   key: str | None = None) -> tuple[dict[str, ca.Function], GroupReport]:
    """``functions`` (by their names) compiled together into one library, ``prefix_<key>.so``
    in the cache, built on first use and loaded afterwards; the functions themselves when
    there is no compiler (or ``TENDRIL_NO_JIT``) or the build fails, with the reason. One C
    file for the group: gcc's start-up and the shared helpers are paid once (``-O1``: the
    OCP's stage functions compile in about 3 s, ``-O2`` takes about 5 s for no measured gain).
    ``key``: as for ``compiled_library``."""
    lib, report = compiled_library(functions, prefix, optimisation, key=key)
    if lib is None:
        return functions, report
    t = time.perf_counter()
    try:
        loaded = {name: ca.external(name, str(lib)) for name in functions}
    except RuntimeError as exc:
        return functions, GroupReport("interpreted", report.key, report.compile_s,
                                      reason=f"loading {lib} failed: {str(exc)[:200]}")
    return loaded, GroupReport(report.status, report.key, report.compile_s, time.perf_counter() - t)


def compiled_library(functions: dict[str, ca.Function], prefix: str, optimisation: str = "-O1",
                     key: str | None = None, link: tuple[Path, ...] = ()) -> tuple[Path | None, GroupReport]:
    """The path of the cached library ``prefix_<key>.so`` holding ``functions`` (by their
    names), compiled now if it is not there yet; None and the reason when there is no
    compiler (or ``TENDRIL_NO_JIT``) or the build fails. ``key`` defaults to ``group_key``
    (the functions' serialisation); a caller with a cheaper key that still changes with every
    formula may pass it. ``link``: libraries the functions call into (``casadi.external``
    functions of another cached library), linked by absolute path. ``load_s`` is left to the
    caller."""
    key = key or group_key(functions)
    cc = compiler()
    if cc is None:
        return None, GroupReport("interpreted", key, reason="no C compiler, or TENDRIL_NO_JIT is set")
    lib = cache_dir() / f"{prefix}_{key}.so"
    status, compile_s = "loaded", 0.0
    if not lib.exists():
        t = time.perf_counter()
        try:
            why = _build_group(functions, prefix, lib, cc, optimisation, link)
        except OSError as exc:          # an unwritable cache, a full disk: stay interpreted
            why = f"the cache {lib.parent} is not writable: {exc}"
        if why:
            return None, GroupReport("interpreted", key, reason=why)
        status, compile_s = "compiled", time.perf_counter() - t
    return lib, GroupReport(status, key, compile_s)


def _build_group(functions: dict[str, ca.Function], prefix: str, lib: Path, cc: str, optimisation: str,
                 link: tuple[Path, ...] = ()) -> str:
    """Compile ``functions`` into ``lib`` (published atomically); "" or why it failed. Said
    first (:func:`announce_compiles`); the time taken is recorded (:data:`TOTAL_COMPILE_S`)."""
    lib.parent.mkdir(parents=True, exist_ok=True)
    _say_compiling(prefix)
    t0 = time.perf_counter()
    try:
        return _build(functions, prefix, lib, cc, optimisation, link)
    finally:
        _record_s(_estimate_key(prefix), time.perf_counter() - t0)


def _build(functions: dict[str, ca.Function], prefix: str, lib: Path, cc: str, optimisation: str,
           link: tuple[Path, ...]) -> str:
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator(f"{prefix}.c", {"with_header": False, "main": False})
        for fn in functions.values():
            gen.add(fn)
        gen.generate(tmp + "/")
        tmp_lib = Path(tmp) / "lib.so"
        proc = subprocess.run([cc, optimisation, "-shared", "-fPIC", str(Path(tmp) / f"{prefix}.c"), "-o",
                               str(tmp_lib), *(str(p) for p in link), "-lm"], capture_output=True, text=True)
        if proc.returncode != 0:
            return f"compilation failed: {proc.stderr[:200]}"
        publish(lib, lambda staged: shutil.copyfile(tmp_lib, staged))
    return ""
