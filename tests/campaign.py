"""The acceptance campaign (issue 11): many plans, each written as a plan folder and checked
by ``tendril verify``; used by tests/test_campaign_acceptance.py and for the closing table.

Run ``python tests/campaign.py OUT_DIR`` to print the table (case, status, verify exit, the
smallest margin to a length limit in mm and to a bend limit in deg, min clearance in mm).
"""

from __future__ import annotations

import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

from planner.cli.main import main as tendril
from planner.core.plan_types import NoFeature, PlanRequest
from planner.heuristic.sequence import HeuristicOptions
from planner.methods import plan
from planner.optimal.cache import ProblemCache
from planner.optimal.params import OptimalOptions
from planner.output.plan_folder import write_plan_folder
from scenes.rack import build_iss_rack
from tendril_model import parse_robot
from tendril_model.description import default_robot_text

SEEDS = range(10)
TASKS = ("attach", "circumnutate")
METHODS = ("optimal", "heuristic")


def robot_variant(name: str):
    """The default robot, or one with tighter limits / other counts per mm (SI inside)."""
    doc = tomllib.loads(default_robot_text())
    if name == "tight":  # shorter tip range and smaller bends
        for sec in doc["sections"]:
            if sec["name"] == "tip":
                sec["length_max_mm"] = 160.0
            sec["bend_max_deg"] = min(float(sec.get("bend_max_deg", 90.0)), 60.0)
    elif name == "coarse":  # few counts per mm: rounding moves the shape the most
        doc["motors"]["counts_per_mm"] = [9.5] * 9
        doc["motors"]["rate_limit_counts_per_s"] = [60.0] * 9
    elif name != "default":
        raise ValueError(name)
    return parse_robot(doc, source=f"campaign:{name}")


@dataclass
class Case:
    name: str
    status: str
    verify_exit: int
    has_schedule: bool
    length_margin_mm: float | None
    bend_margin_deg: float | None
    min_clearance_mm: float | None
    folder: Path | None = None


def cases() -> list[tuple[str, int, str, str]]:
    """(robot, seed, task, method): rack seeds 0-9 x tasks x methods on the default robot, plus
    the tight and coarse robots on two seeds each."""
    out = [("default", s, t, m) for s in SEEDS for t in TASKS for m in METHODS]
    out += [(r, s, t, "optimal") for r in ("tight", "coarse") for s in (0, 1) for t in TASKS]
    out += [(r, 0, "circumnutate", "heuristic") for r in ("tight", "coarse")]
    return out


def run_case(out: Path, robot_name: str, seed: int, task: str, method: str, cache: ProblemCache) -> Case:
    name = f"{robot_name}-rack{seed}-{task}-{method}"
    req = PlanRequest(scene=build_iss_rack(seed), robot=robot_variant(robot_name), task=task, method=method,
                      heuristic=HeuristicOptions(sections=("tip",), cycles=3), optimal=OptimalOptions())
    folder = out / name
    try:
        res = plan(req, cache)
    except NoFeature:
        return Case(name, "no_feature", -1, False, None, None, None, None)
    write_plan_folder(res, folder, report=False)
    code = tendril(["verify", str(folder)])
    facts = res.extra.get("acceptance", {})
    return Case(name, res.status, code, (folder / "schedule.csv").exists(), facts.get("min_length_margin_mm"),
                facts.get("min_bend_margin_deg"), facts.get("min_clearance_mm"), folder)


def run_campaign(out: Path) -> list[Case]:
    cache = ProblemCache(size=3)
    return [run_case(out, *c, cache) for c in cases()]


def table(results: list[Case]) -> str:
    rows = ["| case | status | verify exit | min length margin (mm) | min bend margin (deg) | min clearance (mm) |",
            "|---|---|---|---|---|---|"]
    for c in results:
        rows.append(f"| {c.name} | {c.status} | {c.verify_exit} | {c.length_margin_mm} | {c.bend_margin_deg} | "
                    f"{c.min_clearance_mm} |")
    return "\n".join(rows)


if __name__ == "__main__":
    print(table(run_campaign(Path(sys.argv[1]))))
