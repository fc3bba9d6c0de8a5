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


@pytest.mark.skipif(compiler() is None, reason="no C compiler: nothing is compiled")
def test_compile_is_announced_and_timed_apart(tmp_path):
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
