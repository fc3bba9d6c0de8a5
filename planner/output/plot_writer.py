"""The PNG plots of a plan folder, drawn in a detached background process (``--plots background``).

Drawing the seven PNGs takes about 2 s (matplotlib's import included), longer than planning a
short task. With ``--plots background`` (the default of ``tendril plan`` and ``compare``) the
command writes plan.json, the schedule and report.html, renames the folder into place, starts
this writer and returns. The writer then, in its own session (detached from the terminal,
standard streams on /dev/null, at a lower priority):

1. draws every PNG (:data:`~planner.output.plot_files.PNG_FILES`), each written atomically
   (a temporary file in the folder, then a rename);
2. rewrites report.html with the PNGs embedded, as ``--plots wait`` writes it (atomically);
3. writes ``plots.done`` (JSON: the files and its timings, s), or ``plots.error`` (what went
   wrong) if anything failed, a crash included.

plan.json says so under ``outputs.plots`` (``state: "pending"``). The writer's input (the
scene's picture meshes and the attachable features) is a hidden ``.plots-job-TOKEN.npz`` in
the folder, removed before the marker is written. It writes through a handle on the folder it was started
for: if that folder is replaced meanwhile (the same ``--out`` planned again) it draws into
the replaced folder, never into the new one, and a writer whose job file is gone does nothing.

Run as ``python -m planner.output.plot_writer FOLDER TOKEN`` (by :func:`start`).
"""

from __future__ import annotations

import json
import os
import secrets
import subprocess
import sys
import tempfile
import time
import traceback
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from planner.output.atomic import write_text_atomic
from planner.output.plot_files import PLOTS_DONE, PLOTS_ERROR, PNG_FILES, WRITER_PREFIX

#: Niceness added to the writer (it yields to whatever runs next in the foreground).
WRITER_NICE = 5
#: The writer's exit code when it failed and said so in plots.error (any other non-zero code:
#: it died, and its watcher writes plots.error).
EXIT_REPORTED = 3
DONE_FORMAT = "tendril-plots/1"


def job_name(token: str) -> str:
    """The file name of a writer's input in the plan folder."""
    return f"{WRITER_PREFIX}job-{token}.npz"


def new_token() -> str:
    """A random token naming one background job."""
    return secrets.token_hex(8)


def write_job(path: Path, meshes: Sequence[tuple[str, str, Any]], features: Sequence[Mapping[str, Any]]) -> None:
    """The writer's input at ``path`` (.npz, no pickles): every mesh's id, kind, vertices (m) and
    faces, and the features as JSON (``{id, p0, p1, diameter_m}``, world frame, m)."""
    arrays: dict[str, np.ndarray] = {}
    for i, (_mid, _kind, m) in enumerate(meshes):
        arrays[f"v{i}"] = np.asarray(m.vertices, dtype=np.float64)
        arrays[f"f{i}"] = np.asarray(m.faces, dtype=np.int64)
    head = {"meshes": [[str(mid), str(kind)] for mid, kind, _m in meshes],
            "features": [{"id": str(f["id"]), "p0": [float(x) for x in f["p0"]], "p1": [float(x) for x in f["p1"]],
                          "diameter_m": float(f["diameter_m"])} for f in features]}
    with open(path, "wb") as fh:
        np.savez(fh, head=np.array(json.dumps(head)), **arrays)


def read_job(path: Path) -> tuple[list[tuple[str, str, Any]], list[dict[str, Any]]]:
    """(meshes as (id, kind, TriangleMesh), features) from :func:`write_job`'s file."""
    from scenes.tessellate import TriangleMesh

    with np.load(path, allow_pickle=False) as z:
        head = json.loads(str(z["head"]))
        meshes = [(mid, kind, TriangleMesh(z[f"v{i}"], z[f"f{i}"])) for i, (mid, kind) in enumerate(head["meshes"])]
    return meshes, head["features"]


def draw_pngs(plan: dict, folder: Path, meshes: Sequence[tuple[str, str, Any]] | None,
              features: Sequence[Mapping[str, Any]] | None) -> list[Path]:
    """Draw every PNG of ``plan`` into ``folder`` (each atomically); their paths, in
    :data:`~planner.output.plot_files.PNG_FILES` order."""
    from planner.output.paper_figures import write_paper_figures
    from planner.output.plots import write_plots

    return write_plots(plan, folder, meshes=meshes, features=features) + write_paper_figures(plan, folder, features)


# ----------------------------------------------------------------------------- the parent's side
# The watcher: a writer that ends with neither 0 nor EXIT_REPORTED died; if its job file is
# still in the folder (so the folder is still the one it was started for), say so there.
_LAUNCH = r'''
"$@" </dev/null >/dev/null 2>"$TENDRIL_PLOTS_LOG"
status=$?
if [ "$status" -ne 0 ] && [ "$status" -ne 3 ] && [ -e "$TENDRIL_PLOTS_JOB" ]; then
  { echo "tendril: the background plot writer exited with status $status"; cat "$TENDRIL_PLOTS_LOG"; } \
    > "$TENDRIL_PLOTS_DIR/.plots.error.tmp" 2>/dev/null \
    && mv -f "$TENDRIL_PLOTS_DIR/.plots.error.tmp" "$TENDRIL_PLOTS_DIR/plots.error"
  rm -f "$TENDRIL_PLOTS_JOB"
fi
rm -f "$TENDRIL_PLOTS_LOG"
'''


def start(folder: Path, token: str) -> None:
    """Start the detached writer for the plan folder ``folder`` (job ``token``) and return at
    once (a few ms). A shell watches it: if it dies without writing ``plots.error`` (killed,
    crashed, failed to start), the shell writes one with its exit status and stderr."""
    folder = Path(folder).resolve()
    root = Path(__file__).resolve().parents[2]  # the checkout or site-packages holding planner/
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(root), env.get("PYTHONPATH", "")) if p)
    env["TENDRIL_PLOTS_DIR"] = str(folder)
    env["TENDRIL_PLOTS_JOB"] = str(folder / job_name(token))
    env["TENDRIL_PLOTS_LOG"] = str(Path(tempfile.gettempdir()) / f"tendril-plots-{token}.log")
    cmd = [sys.executable, "-m", "planner.output.plot_writer", str(folder), token]
    # `sh -c '... &'` returns as soon as the watcher is in the background: nothing is left for
    # this process to reap, and the writer holds none of the caller's pipes.
    subprocess.run(["/bin/sh", "-c", "(" + _LAUNCH + ") &", "sh", *cmd], env=env, cwd=root, check=True,
                   stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   start_new_session=True)


def plots_state(folder: Path) -> str:
    """``"done"`` (plots.done there), ``"error"`` (plots.error), or ``"pending"``."""
    folder = Path(folder)
    if (folder / PLOTS_ERROR).exists():
        return "error"
    return "done" if (folder / PLOTS_DONE).exists() else "pending"


def wait_for_plots(folder: Path, timeout_s: float = 300.0, poll_s: float = 0.05) -> str:
    """Wait until the background writer of ``folder`` has finished (at most ``timeout_s``
    seconds); its final :func:`plots_state`, or ``"pending"`` on timeout."""
    end = time.monotonic() + timeout_s
    while (state := plots_state(folder)) == "pending" and time.monotonic() < end:
        time.sleep(poll_s)
    return state


# ----------------------------------------------------------------------------- the writer
def _folder_handle(folder: Path) -> tuple[int, Path]:
    """An open descriptor on ``folder`` and a path through it (``/proc/self/fd/N``, which stays
    on this folder if it is renamed or replaced; the plain path where /proc is missing)."""
    fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    via = Path(f"/proc/self/fd/{fd}")
    return fd, via if via.is_dir() else folder


def run(folder: Path, token: str) -> int:
    """Draw the PNGs of the plan folder ``folder`` for job ``token``; exit code 0 when written
    (or when there is nothing to do: the folder or its job is gone, also midway: the folder was
    replaced by a new plan and removed), :data:`EXIT_REPORTED` when it failed (then
    ``plots.error`` says why)."""
    try:
        fd, base = _folder_handle(Path(folder))
    except OSError:
        return 0  # the folder is gone: nothing to draw for
    job = base / job_name(token)
    if not job.exists():
        return 0  # superseded: the folder was planned again
    t0 = time.perf_counter()
    try:
        try:
            os.nice(WRITER_NICE)
        except OSError:
            pass
        plan = json.loads((base / "plan.json").read_text())
        meshes, features = read_job(job)
        t1 = time.perf_counter()
        pngs = draw_pngs(plan, base, meshes, features)
        t2 = time.perf_counter()
        from planner.output.report import write_report

        write_report(plan, base / "report.html", meshes=meshes, features=features, png_paths=pngs)
        t3 = time.perf_counter()
        job.unlink(missing_ok=True)
        done = {"format": DONE_FORMAT, "files": [p.name for p in pngs], "report": "report.html",
                "timing": {"load_s": t1 - t0, "plots_s": t2 - t1, "report_s": t3 - t2, "total_s": t3 - t0}}
        write_text_atomic(base / PLOTS_DONE, json.dumps(done, indent=1) + "\n")
        return 0
    except BaseException as exc:  # noqa: BLE001 - whatever it is, it goes into plots.error
        if _removed(fd):
            return 0  # superseded midway: nobody will look at this folder
        job.unlink(missing_ok=True)
        written = sorted(n for n in PNG_FILES if (base / n).exists())
        text = (f"tendril: the background plot writer failed: {type(exc).__name__}: {exc}\n"
                f"PNGs written before the failure: {', '.join(written) or 'none'}\n\n{traceback.format_exc()}")
        try:
            write_text_atomic(base / PLOTS_ERROR, text)
        except OSError:
            pass
        return EXIT_REPORTED
    finally:
        os.close(fd)


def _removed(fd: int) -> bool:
    """Has the folder open as ``fd`` been deleted?"""
    try:
        return os.fstat(fd).st_nlink == 0
    except OSError:
        return True


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m planner.output.plot_writer FOLDER TOKEN``."""
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) != 2:
        sys.stderr.write("usage: python -m planner.output.plot_writer FOLDER TOKEN\n")
        return 2
    return run(Path(args[0]), args[1])


if __name__ == "__main__":
    raise SystemExit(main())
