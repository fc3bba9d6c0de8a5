"""The amplitude x period contact sweep of docs/study.md, from its three batch folders
(study/sweep-p10, -p20, -p40: one per period, same horizon and growth). Prints the Markdown
tables and writes docs/study/sweep.png. Run from the worktree root:

    python docs/study/contact_sweep.py [STUDY_DIR]

Only racks that have a row at every (amplitude, period) point of a method count, so that
an interrupted study compares the points on the same racks. "Contact" is a first prickle
contact with an attachable feature (metrics.time_to_contact_s) within the 40 s horizon;
"safe contact" is a contact in a plan that is ``ok`` (accepted: no collision, clearance
rule kept). Units: s, mm (as the options say), rates in percent.
"""

from __future__ import annotations

import json
import statistics
import sys
from pathlib import Path

sys.path.insert(0, ".")
from planner.batch.results import parse_row, read_results  # noqa: E402

PERIODS = (10.0, 20.0, 40.0)
AMPLITUDES = (10.0, 20.0, 40.0, 80.0)
HORIZON_S = 40.0
METHODS = ("optimal", "heuristic")


def load(root: Path) -> dict[tuple[str, float, float], dict[int, dict]]:
    """{(method, period s, amplitude mm): {seed: row}} over the three folders."""
    out: dict[tuple[str, float, float], dict[int, dict]] = {}
    for p in PERIODS:
        rows, _ = read_results(root / f"sweep-p{p:g}" / "results.csv")
        for raw in rows.values():
            r = parse_row(raw)
            a = float(json.loads(r["options"])["amplitude-mm"])
            out.setdefault((r["method"], p, a), {})[rack(r["scene"])] = r
    return out


def rack(scene: str) -> int:
    """The rack seed of ``builtin:iss-rack?seed=N``."""
    return int(scene.rsplit("=", 1)[1])


def complete_seeds(data, method: str, periods) -> list[int]:
    sets = [set(data.get((method, p, a), {})) for p in periods for a in AMPLITUDES]
    return sorted(set.intersection(*sets)) if sets else []


def _contact(r: dict) -> bool:
    t = r.get("time_to_contact_s")
    return t is not None and t <= HORIZON_S + 1e-9


def touch_time(r: dict) -> float | None:
    """metrics.time_to_touch_s (in the row's metrics_extra), s."""
    extra = json.loads(r["metrics_extra"]) if r.get("metrics_extra") else {}
    return extra.get("time_to_touch_s")


def _touch(r: dict) -> bool:
    t = touch_time(r)
    return t is not None and t <= HORIZON_S + 1e-9


def cell(rows: list[dict]) -> dict:
    n = len(rows)
    t = [r["time_to_contact_s"] for r in rows if _contact(r)]
    return {"n": n, "ok": sum(r["status"] == "ok" for r in rows) / n if n else None,
            "contact": len(t) / n if n else None,
            "touch": sum(_touch(r) for r in rows) / n if n else None,
            "safe_touch": sum(_touch(r) and r["status"] == "ok" for r in rows) / n if n else None,
            "t_touch_median": statistics.median([touch_time(r) for r in rows if _touch(r)])
            if any(_touch(r) for r in rows) else None,
            "safe_contact": sum(_contact(r) and r["status"] == "ok" for r in rows) / n if n else None,
            "collision": sum(r.get("collision_free") is False for r in rows) / n if n else None,
            "t_median": statistics.median(t) if t else None,
            "solve_median": statistics.median([r["solve_time_s"] for r in rows if r.get("solve_time_s") is not None]
                                              or [float("nan")])}


def grid(data, method: str, periods, seeds) -> dict[tuple[float, float], dict]:
    return {(p, a): cell([data[(method, p, a)][s] for s in seeds]) for p in periods for a in AMPLITUDES}


def pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.0f}"


def markdown(grids: dict[str, tuple[dict, list, list[int]]]) -> str:
    out = []
    for m, (g, periods, seeds) in grids.items():
        if not seeds:
            out.append(f"**{m}**: no rack complete yet\n")
            continue
        span = f"{len(seeds)} racks (seeds {seeds[0]}-{seeds[-1]}" + ("" if len(seeds) == seeds[-1] - seeds[0] + 1
                                                                       else ", not contiguous") + ")"
        for key, words in (("touch", "runs in which a prickle came within the capture distance of an attachable "
                                     "feature (touch) within 40 s"),
                           ("safe_touch", "runs that are `ok` and touched within 40 s"),
                           ("contact", "runs with a first contact (a hook within the capture distance, facing the "
                                       "feature) within 40 s"),
                           ("ok", "runs that are `ok` (accepted)")):
            out.append(f"**{m}**, {span}: {words} (%)\n")
            out.append("| amplitude mm \\ period s | " + " | ".join(f"{p:g}" for p in periods) + " |")
            out.append("|---|" + "---|" * len(periods))
            for a in AMPLITUDES:
                out.append(f"| {a:g} | " + " | ".join(pct(g[(p, a)][key]) for p in periods) + " |")
            out.append("")
        out.append(f"**{m}**: median time to first touch s (runs with one) / median solve s\n")
        out.append("| amplitude mm \\ period s | " + " | ".join(f"{p:g}" for p in periods) + " |")
        out.append("|---|" + "---|" * len(periods))
        for a in AMPLITUDES:
            cells = []
            for p in periods:
                c = g[(p, a)]
                t = "-" if c["t_touch_median"] is None else f"{c['t_touch_median']:.1f}"
                cells.append(f"{t} / {c['solve_median']:.2g}")
            out.append(f"| {a:g} | " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out)


def figure(grids: dict[str, tuple[dict, list, list[int]]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(12, 9), constrained_layout=True)
    axes = axes.ravel()
    panels = (("touch", "touch within 40 s (hook within 5 mm of a bar)"),
              ("safe_touch", "touch, in an accepted (ok) plan"),
              ("contact", "contact within 40 s (hook also facing the bar)"), ("ok", "plan ok (accepted)"))
    # distinct markers and sizes, so that equal values (lines on top of each other) stay visible
    style = {10.0: ("tab:blue", "o", 11), 20.0: ("tab:orange", "^", 8), 40.0: ("tab:green", "v", 5)}
    for ax, (key, title) in zip(axes, panels, strict=True):
        for m, (g, periods, seeds) in grids.items():
            if not seeds:
                continue
            for p in periods:
                y = [100 * g[(p, a)][key] for a in AMPLITUDES]
                if m == "optimal":
                    c, mk, ms = style[p]
                    ax.plot(AMPLITUDES, y, marker=mk, ms=ms, color=c, lw=2, label=f"optimal, period {p:g} s")
                else:
                    ax.plot(AMPLITUDES, y, "s--", color="black", lw=1.5, label="heuristic (matched size)")
        ax.set_xscale("log", base=2)
        ax.set_xticks(AMPLITUDES, [f"{a:g}" for a in AMPLITUDES])
        ax.set_xlabel("loop amplitude (mm)", fontsize=11)
        ax.set_ylabel("runs (%)", fontsize=11)
        ax.set_ylim(-3, 103)
        ax.grid(alpha=0.3)
        ax.set_title(title, fontsize=12)
    n = {m: len(s) for m, (_, _, s) in grids.items()}
    axes[0].legend(fontsize=9, loc="upper left")
    fig.suptitle("Circumnutation contact sweep: iss-rack, 40 s horizon, 160 mm growth "
                 f"({n.get('optimal', 0)} racks optimal, {n.get('heuristic', 0)} heuristic)", fontsize=13)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    root = Path(sys.argv[1] if len(sys.argv) > 1 else "study")
    data = load(root)
    grids = {}
    for m in METHODS:
        periods = [p for p in PERIODS if any((m, p, a) in data for a in AMPLITUDES)]
        seeds = complete_seeds(data, m, periods)
        grids[m] = (grid(data, m, periods, seeds) if seeds else {}, periods, seeds)
    print(markdown(grids))
    figure(grids, Path("docs/study/sweep.png"))


main()
