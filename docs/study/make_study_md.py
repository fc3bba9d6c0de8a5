"""The `--task attach` and `--task circumnutate` tables of docs/study.md, from the batch
folders study/attach and study/circumnutate (their summary.json). Prints Markdown; run from
the worktree root after docs/study/run_study.sh. The sweep's tables: contact_sweep.py."""
import json
import sys
from pathlib import Path

sys.path.insert(0, ".")
from planner.batch.summary import METHOD_HEAD, method_row  # noqa: E402

COMMANDS = {
    "attach": "nice -n 10 tendril batch --scenes iss-rack:0-99 --task attach --methods optimal,heuristic "
              "--workers 2 --out study/attach --quiet",
    "circumnutate": "nice -n 10 tendril batch --scenes iss-rack:0-99 --task circumnutate --methods "
                    "optimal,heuristic --workers 2 --out study/circumnutate --quiet",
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
    return [f"### `--task {summary['task']}` ({summary['rows']} runs)", "", "```", COMMANDS[name], "```", "",
            table(METHOD_HEAD, [method_row(m, s) for m, s in summary["per_method"].items()]), "",
            "Contact curve: runs (%) with a first contact with an attachable feature by time t:", "",
            curve_table(summary), ""]


def main():
    lines = []
    for name in ("attach", "circumnutate"):
        f = Path("study") / name / "summary.json"
        if f.exists():
            lines += section(name, json.loads(f.read_text()))
    print("\n".join(lines))


main()
