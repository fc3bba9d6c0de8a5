"""docs/study.md from the study's batch folders (study/attach, study/circumnutate, study/sweep)
and the compare table (study/compare). Run from the worktree root after the batches."""
import json
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, ".")
from planner.batch.summary import METHOD_HEAD, method_row  # noqa: E402
from planner.batch.sweep_figure import sweep_markdown  # noqa: E402

COMMANDS = {
    "attach": "tendril batch --scenes iss-rack:0-99 --task attach --methods optimal,heuristic --out study/attach "
              "--workers 2",
    "circumnutate": "tendril batch --scenes iss-rack:0-99 --task circumnutate --methods optimal,heuristic "
                    "--out study/circumnutate --workers 2",
    "sweep": "tendril batch --scenes iss-rack:0-4 --task circumnutate --methods optimal,heuristic "
             "--sweep amplitude-mm=10,20,40,80 --sweep period-s=10,20,40 --out study/sweep --workers 2",
}
CURVE_TIMES = (5, 10, 20, 30, 40, 60, 80, 100, 120)


def table(head, body):
    return "\n".join(["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
                     + ["| " + " | ".join(r) + " |" for r in body])


def curve_table(summary):
    curves = summary["contact_curve"]
    times = [t for t in CURVE_TIMES if t <= max(c["t_s"][-1] for c in curves.values())]
    body = []
    for m, c in curves.items():
        at = dict(zip(c["t_s"], c["fraction"], strict=True))
        body.append((m, *[f"{100 * at.get(float(t), c['fraction'][-1]):.0f}" for t in times]))
    return table(("method", *[f"t = {t} s" for t in times]), body)


def section(name, summary):
    out = [f"### `--task {summary['task']}` ({summary['rows']} runs)", "", "```", COMMANDS[name], "```", "",
           table(METHOD_HEAD, [method_row(m, s) for m, s in summary["per_method"].items()]), "",
           "Contact curve: runs (%) with a first contact with an attachable feature by time t:", "",
           curve_table(summary), ""]
    return out


def main():
    lines = ["# The contact-probability study (issue 12, part 4)", "",
             "Rack seeds of `builtin:iss-rack`, the default robot, the heuristic at matched size "
             "(`--match optimal`, the default: its step scaled so that its last cycle sweeps as wide as the optimal "
             "loop's last loop, docs/metrics.md). Run on this machine (2 shared cores) with the commands shown; "
             "the folders (results.csv, summary.json, summary.png, sweep.png) are under `study/` in the worktree "
             "and are not committed; the tables below are generated from their summary.json files by "
             "`study/make_study_md.py`. Times s, jerk m²/s⁶, area cm²; rates over all runs of the method.", ""]
    for name in ("attach", "circumnutate"):
        f = Path("study") / name / "summary.json"
        if f.exists():
            lines += section(name, json.loads(f.read_text()))
    f = Path("study/sweep/summary.json")
    if f.exists():
        s = json.loads(f.read_text())
        lines += [f"### Sweep over amplitude and period (`--task circumnutate`, {s['rows']} runs, 5 racks)", "",
                  "The full 12 points x 100 racks did not fit the time box; the sweep ran on rack seeds 0-4.", "",
                  "```", COMMANDS["sweep"], "```", "", sweep_markdown(s)]
    lines += ["## `tendril compare` at matched size, rack seeds 0-9", "",
              "```", "tendril compare --task circumnutate --scene 'builtin:iss-rack?seed=N' [--robot "
              "tests/data/robot_calibrated_gain_0p2.toml] --out study/compare/ROBOT-N --no-report", "```", "",
              subprocess.run([sys.executable, str(Path(__file__).with_name("compare_table.py"))],
                             capture_output=True, text=True).stdout]
    Path("docs/study.md").write_text("\n".join(lines) + "\n")


main()
