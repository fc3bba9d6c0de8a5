"""One-off costs said and kept apart (issue 22): with an empty cache, ``tendril plan`` says
before each C build what it compiles, that it happens once per machine and about how long
it takes; plan.json's ``timing.compile_s`` holds the builds and ``metrics.solve_time_s`` does
not; a second run with the cache filled compiles nothing and says nothing of it. (No
wall-clock threshold is asserted: only how the recorded times relate to each other.)"""

import json
import os
import re
import subprocess
import sys

import pytest

from tendril_model.compiled import compiler

CLI = [sys.executable, "-c", "from planner.cli import main; raise SystemExit(main())"]


def test_compile_is_announced_and_timed_apart(tmp_path):
    # the README's C compiler is a requirement of `make test` (as for the compiled-group tests)
    assert compiler() is not None, "no C compiler (gcc): the README requires one"
    env = {**os.environ, "TENDRIL_CACHE": str(tmp_path / "cache"), "COLUMNS": "60"}
    args = ["plan", "--scene", "builtin:iss-rack", "--task", "attach", "--plots", "none"]
    first = subprocess.run([*CLI, *args, "--out", str(tmp_path / "a")], capture_output=True, text=True, env=env)
    assert first.returncode == 0, first.stderr
    said = [ln for ln in first.stderr.splitlines() if "compiling" in ln]
    assert any(re.search(r"compiling the optimal planner's per-knot functions .*once per machine.*about \d+ s$", ln)
               for ln in said), first.stderr
    assert any("robot model" in ln for ln in said), first.stderr
    # one line per step even though stderr is a pipe 60 columns "wide" (no wrapping)
    assert all(re.match(r"^\s*\d+\.\d\d s  ", ln) for ln in first.stderr.splitlines()
               if "collision iteration" in ln or "violation" in ln)
    p = json.loads((tmp_path / "a" / "plan.json").read_text())
    timing, solve = p["timing"], p["metrics"]["solve_time_s"]
    assert timing["compile_s"] > 0
    assert solve + timing["compile_s"] <= timing["plan_s"] + 1e-6  # the build is not in the solve time
    times = json.loads((tmp_path / "cache" / "compile_times.json").read_text())
    assert set(times) == {"model", "ocp_stages"}  # measured here: the next first-time estimate
    second = subprocess.run([*CLI, *args, "--out", str(tmp_path / "b")], capture_output=True, text=True, env=env)
    assert second.returncode == 0, second.stderr
    assert "compiling" not in second.stderr
    assert "compile_s" not in json.loads((tmp_path / "b" / "plan.json").read_text())["timing"]


def test_an_unkept_compile_time_is_said(tmp_path, monkeypatch):
    """A cache the measured compile time cannot be written to (here a file where the cache
    folder should be) gives a warning naming the file, not silence; the time still counts
    towards this run's compile_s."""
    from tendril_model import compiled

    blocker = tmp_path / "not_a_folder"
    blocker.write_text("")
    monkeypatch.setenv("TENDRIL_CACHE", str(blocker))
    before = compiled.TOTAL_COMPILE_S[0]
    with pytest.warns(RuntimeWarning, match="could not keep the measured compile time"):
        compiled._record_s("model", 1.5)
    assert compiled.TOTAL_COMPILE_S[0] == pytest.approx(before + 1.5)
