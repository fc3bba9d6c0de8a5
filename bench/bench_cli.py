"""Whole ``tendril plan`` commands as subprocesses: wall time and peak memory (median of N runs).

``python -m bench.bench_cli [--runs 5] [--browser] [--json FILE] [--python OTHER/.venv/bin/python]``

Commands (each in a fresh folder, in a fresh process):

* ``default``: ``tendril plan --scene builtin:iss-rack --task attach --out DIR`` (report and PNGs included;
  the PNGs by the background writer, ``--plots background``, the default)
* ``default --plots wait``: the same, the PNGs drawn before the command returns
* ``default --no-report``: the same without report.html and the PNGs
* ``heuristic``: ``... --method heuristic``
* ``start-up``: ``tendril plan --help`` (interpreter, CLI import and argument parsing)
* ``primitive rack circumnutate`` and ``mesh rack circumnutate``: the same rack (seed 0) as
  primitives and as the mesh ``tendril scene build`` exports, with the ratio of their walls

Wall time is ``time.perf_counter`` around the child; CPU time (user + system) and peak memory
(``ru_maxrss``, MiB) are the child's own (``os.wait4``); CPU time is the steadier figure when
other jobs share the cores. Each command is started by a small launcher process (``LAUNCHER``):
Linux keeps a process's peak resident size across fork and exec, so a command forked straight
from this benchmark (hundreds of MiB inside ``make bench``) would report this process's peak
instead of its own. The breakdown per command comes from the plan's own timing fields in
plan.json: ``timing`` (any ``*_s`` entries, when the plan has them), ``metrics.solve_time_s``
(planning) and ``details.*.time_*_s``. The report and the PNGs are timed on their own, in
one more child, on the default plan's plan.json (``write_plots``, ``write_report``, each the
median of N). ``--browser`` also opens the default plan's report.html in headless chromium (the
harness of tests/test_report_browser.py, software WebGL, offline) N times, each in a fresh
browser: load (``tendrilReport.readyMs``: the figure drawn, ms after navigation start) and
the animation's frame interval during one full play (median), against its intended frame time.
With background PNGs each run waits for the folder's ``plots.done`` before the next starts (so
one run's writer does not slow the next); ``plots_ready_s`` is the median time from the
command's exit to ``plots.done``, and the writer's own times (``plots.done`` ``timing``) join the
breakdown as ``plots_done.*``. The machine is shared: compare numbers within one run; the load
average is printed. To time another checkout with this interpreter:
``PYTHONPATH=OTHER python -m bench.bench_cli`` (without ``--browser`` for a report from before
report.js).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
BASE = ["plan", "--scene", "builtin:iss-rack", "--task", "attach", "--quiet"]
RACK_POSE = "0.245,-0.513,0.8,-0.7071068,0,0,0.7071068"  # builtin:iss-rack seed 0's own base pose
COMMANDS = {"default": BASE, "default --plots wait": [*BASE, "--plots", "wait"],
            "default --no-report": [*BASE, "--no-report"],
            "heuristic": [*BASE, "--method", "heuristic"], "start-up": ["plan", "--help"],
            # the same rack as primitives and as the exported mesh ({GLB}), one circumnutation
            "primitive rack circumnutate": ["plan", "--scene", "builtin:iss-rack", "--task", "circumnutate",
                                            "--quiet"],
            "mesh rack circumnutate": ["plan", "--scene", "{GLB}", f"--base-pose={RACK_POSE}", "--task",
                                       "circumnutate", "--quiet"]}


# forks and times the command from a small process (see the module docstring); prints
# [exit code, wall s, CPU s, peak KiB]; the command's stdout goes to /dev/null
LAUNCHER = """import os, sys, time
t0 = time.perf_counter()
pid = os.fork()
if pid == 0:
    os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
    os.execvp(sys.argv[1], sys.argv[1:])
_, status, ru = os.wait4(pid, 0)
print(os.waitstatus_to_exitcode(status), time.perf_counter() - t0, ru.ru_utime + ru.ru_stime, ru.ru_maxrss)
"""


def run_child(argv: list[str]) -> tuple[float, float, float]:
    """Run ``argv``; (wall s, CPU s (user + system), peak resident MiB). Raises unless the exit
    code is 0 or 1 (a plan that is not ok still writes its folder: a result, not a failure)."""
    proc = subprocess.run([sys.executable, "-S", "-I", "-c", LAUNCHER, *argv], capture_output=True, text=True)
    try:
        code, wall, cpu, peak_kib = proc.stdout.split()
    except ValueError:
        raise RuntimeError(f"{' '.join(argv)}: launcher failed: {proc.stderr[-2000:]}") from None
    if int(code) not in (0, 1):
        raise RuntimeError(f"{' '.join(argv)}: exit {code}: {proc.stderr[-2000:]}")
    return float(wall), float(cpu), float(peak_kib) / 1024.0


def plan_timings(plan: dict[str, Any]) -> dict[str, float]:
    """The plan's own timing fields (s): ``timing.*``, ``metrics.solve_time_s``, ``details.*.time_*_s``."""
    out = {f"timing.{k}": float(v) for k, v in (plan.get("timing") or {}).items()
           if isinstance(v, int | float) and k.endswith("_s")}
    solve = (plan.get("metrics") or {}).get("solve_time_s")
    if solve is not None:
        out["metrics.solve_time_s"] = float(solve)
    for name, part in (plan.get("details") or {}).items():
        if isinstance(part, dict):
            out.update({f"details.{name}.{k}": float(v) for k, v in part.items()
                        if k.startswith("time_") and k.endswith("_s") and isinstance(v, int | float)})
    return out


def wait_for_background_plots(out: Path, timeout_s: float = 300.0) -> float | None:
    """If ``out``'s plan.json says its PNGs are pending (``--plots background``), wait for
    ``plots.done`` (or ``plots.error``, raised); the seconds waited, else None."""
    plan = json.loads((out / "plan.json").read_text())
    if ((plan.get("outputs") or {}).get("plots") or {}).get("state") != "pending":
        return None
    t0 = time.perf_counter()
    while not (out / "plots.done").exists():
        if (out / "plots.error").exists():
            raise RuntimeError(f"{out}: {(out / 'plots.error').read_text()[-2000:]}")
        if time.perf_counter() - t0 > timeout_s:
            raise RuntimeError(f"{out}: no plots.done after {timeout_s:.0f} s")
        time.sleep(0.02)
    return time.perf_counter() - t0


def bench_command(name: str, args: list[str], runs: int, work: Path, tendril: str) -> dict[str, Any]:
    """Median wall (s) and peak memory (MiB) of ``runs`` runs, and the median plan timings."""
    walls, cpus, mems, timings, ready = [], [], [], [], []
    for i in range(runs):
        out = work / f"{name.replace(' ', '_')}-{i}"
        argv = [tendril, *args] + ([] if "--help" in args else ["--out", str(out)])
        wall, cpu, mem = run_child(argv)
        walls.append(wall)
        cpus.append(cpu)
        mems.append(mem)
        if (out / "plan.json").exists():
            timing = plan_timings(json.loads((out / "plan.json").read_text()))
            waited = wait_for_background_plots(out)
            if waited is not None:
                ready.append(waited)
                done = json.loads((out / "plots.done").read_text())
                timing.update({f"plots_done.{k}": float(v) for k, v in (done.get("timing") or {}).items()})
            timings.append(timing)
    keys = sorted({k for t in timings for k in t})
    result = {"command": "tendril " + " ".join(args), "runs": runs, "wall_s": statistics.median(walls),
              "wall_all_s": walls, "cpu_s": statistics.median(cpus),
              "peak_mib": statistics.median(mems), "peak_max_mib": max(mems),
              "breakdown_s": {k: statistics.median(t[k] for t in timings if k in t) for k in keys}}
    if ready:
        result["plots_ready_s"] = statistics.median(ready)
    return result


VISUALS = """
import json, statistics, sys, time
from pathlib import Path
from planner.output.plots import write_plots
from planner.output.report import write_report
try:
    from planner.output.plan_folder import DISPLAY_SECTIONS
except ImportError:  # a checkout from before it: scene_meshes' default
    DISPLAY_SECTIONS = 32
from scenes.loaders import load_scene
from scenes.model import scene_meshes
plan = json.loads(Path(sys.argv[1]).read_text())
out = Path(sys.argv[2])
t0 = time.perf_counter()
scene = load_scene("builtin:iss-rack")
meshes = scene_meshes(scene, sections=DISPLAY_SECTIONS)
feats = [{"id": f.id, "p0": f.p0.tolist(), "p1": f.p1.tolist(), "diameter_m": f.diameter_m}
         for f in scene.attachable_features()]
t_scene = time.perf_counter() - t0
plots, report = [], []
for _ in range(int(sys.argv[3])):
    a = time.perf_counter(); pngs = write_plots(plan, out, meshes, feats); b = time.perf_counter()
    write_report(plan, out / "report.html", meshes, feats, pngs); c = time.perf_counter()
    plots.append(b - a); report.append(c - b)
print(json.dumps({"scene_load_and_meshes_s": t_scene, "plots_s": statistics.median(plots),
                  "plots_first_s": plots[0], "report_s": statistics.median(report), "report_first_s": report[0]}))
"""


def bench_visuals(plan_json: Path, runs: int, work: Path, python: str) -> dict[str, float]:
    """write_plots and write_report on ``plan_json`` in one child (s; medians, and the first call)."""
    out = work / "visuals"
    out.mkdir()
    res = subprocess.run([python, "-c", VISUALS, str(plan_json), str(out), str(runs)],
                         capture_output=True, text=True, check=True, cwd=work)  # planner: the install timed
    return json.loads(res.stdout.strip().splitlines()[-1])


def _load_harness():  # noqa: ANN202 - the test module
    import importlib.util

    spec = importlib.util.spec_from_file_location("_tendril_browser_harness", ROOT / "tests" / "test_report_browser.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def browser_once(harness: Any, exe: str, report: Path, play_timeout_s: float = 180.0) -> dict[str, float]:
    """One fresh headless chromium: load (ms) and the frame intervals (ms) of one full play."""
    with tempfile.TemporaryDirectory() as d, harness.launch_chromium(exe, Path(d)) as dt:
        dt.call("Runtime.enable")
        dt.call("Page.enable")
        dt.call("Page.navigate", url=report.resolve().as_uri())
        dt.wait_for("window.tendrilReport && window.tendrilReport.ready", 120)
        ready = dt.evaluate("window.tendrilReport.readyMs")
        frame_ms = dt.evaluate("JSON.parse(document.getElementById('tendril-spec').textContent).animation.frame_ms")
        dt.pump(0.5)
        dt.evaluate("document.getElementById('tendril-play').click()")
        end = time.monotonic() + play_timeout_s
        while time.monotonic() < end and dt.evaluate("window.tendrilReport.playing || window.tendrilReport.shown < 2"):
            dt.pump(0.5)
        times = dt.evaluate("window.tendrilReport.times")
        frames = dt.evaluate("window.tendrilReport.frames")
    steps = [b - a for a, b in zip(times[1:], times[2:], strict=False)]  # times[0]: the first frame after Play
    return {"load_ms": ready, "frame_ms": statistics.median(steps), "intended_frame_ms": frame_ms,
            "full_play_s": (times[-1] - times[1]) / 1000 if len(times) > 2 else float("nan"), "frames": frames}


def bench_browser(report: Path, runs: int) -> dict[str, Any]:
    """Medians of :func:`browser_once` over ``runs`` fresh browsers; {} without chromium."""
    harness = _load_harness()
    exe = harness._chromium()
    if exe is None:
        return {}
    rows = [browser_once(harness, exe, report) for _ in range(runs)]
    return {k: statistics.median(r[k] for r in rows) for k in rows[0]} | {"runs": runs,
                                                                         "load_all_ms": [r["load_ms"] for r in rows]}


def print_results(results: dict[str, Any]) -> None:
    print(f"load average {results['loadavg']}")
    print(f"{'command':<24} {'wall (s)':>9} {'CPU (s)':>8} {'peak (MiB)':>11}")
    for name, r in results["commands"].items():
        print(f"{name:<24} {r['wall_s']:9.2f} {r['cpu_s']:8.2f} {r['peak_mib']:11.0f}")
        for k, v in r["breakdown_s"].items():
            print(f"    {k:<40} {v:7.3f} s")
    print(f"mesh rack / primitive rack, circumnutate, wall: {results['mesh_over_primitive_wall']:.2f}x (target <= 1.5)")
    print("report and plots alone (default plan): " + ", ".join(f"{k} {v:.3f}" for k, v in results["visuals"].items()))
    if results.get("browser"):
        b = results["browser"]
        print(f"browser: load {b['load_ms']:.0f} ms, frame {b['frame_ms']:.1f} ms (intended {b['intended_frame_ms']}), "
              f"full play {b['full_play_s']:.1f} s, {b['frames']} frames (medians of {b['runs']})")


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="runs per command (default: 5)")
    ap.add_argument("--browser", action="store_true", help="also time the report in headless chromium")
    ap.add_argument("--json", type=Path, default=None, help="write the results here (default: none)")
    ap.add_argument("--python", default=sys.executable,
                    help="interpreter of the install to time, its `tendril` next to it (default: this one)")
    args = ap.parse_args(argv)
    tendril = str(Path(args.python).with_name("tendril"))
    work = Path(tempfile.mkdtemp(prefix="bench_cli-"))
    try:
        results: dict[str, Any] = {"python": args.python, "loadavg": [round(x, 2) for x in os.getloadavg()],
                                   "commands": {}}
        glb = work / "rack0.glb"
        run_child([tendril, "scene", "build", "--preset", "iss-rack", "--seed", "0", "--out", str(glb)])
        for name, cmd in COMMANDS.items():
            cmd = [str(glb) if a == "{GLB}" else a for a in cmd]
            results["commands"][name] = bench_command(name, cmd, args.runs, work, tendril)
        prim, mesh = (results["commands"][k]["wall_s"] for k in ("primitive rack circumnutate",
                                                                 "mesh rack circumnutate"))
        results["mesh_over_primitive_wall"] = mesh / prim
        plan_json = work / "default-0" / "plan.json"
        results["visuals"] = bench_visuals(plan_json, args.runs, work, args.python)
        if args.browser:
            results["browser"] = bench_browser(work / "default-0" / "report.html", args.runs)
        results["loadavg_end"] = [round(x, 2) for x in os.getloadavg()]
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print_results(results)
    if args.json:
        args.json.write_text(json.dumps(results, indent=1) + "\n")
    return results


if __name__ == "__main__":
    main()
