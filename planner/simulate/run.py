"""``simulate_folder``: verify the plan folder, build the firmware with its schedule.h, run it
against the plant, write simulation.json and simulation.png into the folder (each atomically).
Returns the document and its problems (empty: the executed motion stayed inside what verify
accepted). Units as outcome.py.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from planner.core.errors import PlanInputError
from planner.core.verify import verify_folder
from planner.output.atomic import write_text_atomic
from planner.simulate import binding, build, figure, flash
from planner.simulate.faults import FaultSpec
from planner.simulate.header import statics_tension
from planner.simulate.outcome import document
from planner.simulate.setup import config, load_inputs


@dataclass
class Simulation:
    doc: dict
    problems: list[str]
    verified: bool
    verify_problems: list[str]


def simulate_folder(folder: Path, fault: FaultSpec | None = None, seed: int = 0, plot: bool = True,
                    streamed: bool = False, flash_budget_bytes: int | None = None) -> Simulation:
    """``streamed``: the streamed header (rows over the serial link, each block checked against
    the header's block table); otherwise the rows in flash, refused (PlanInputError) when their
    arrays exceed ``flash_budget_bytes`` (default: planner.simulate.flash.DEFAULT_ROW_BUDGET_BYTES)."""
    folder = Path(folder)
    if not (folder / "plan.json").is_file():
        raise PlanInputError(f"{folder}: no plan.json; expected a plan folder (tendril plan --out)")
    verdict = verify_folder(folder)
    if not verdict.ok:
        return Simulation({}, [], False, verdict.problems)
    budget = flash.DEFAULT_ROW_BUDGET_BYTES if flash_budget_bytes is None else flash_budget_bytes
    need = flash.row_table_bytes(len(verdict.schedule.t_s), statics_tension(folder) is not None)
    if not streamed and need > budget:
        raise PlanInputError(f"{folder}: schedule.csv: the row arrays need {need} bytes of flash, more than the "
                             f"budget of {budget} bytes; expected a shorter schedule, or run with --streamed")
    inp = load_inputs(folder, verdict, streamed=streamed)
    lib = build.build_host_library(inp.header)
    cfg, motor, t = config(inp, fault, seed)
    out = binding.run(lib, cfg, len(inp.sched.t_s), float(inp.sched.t_s[-1] - inp.sched.t_s[0]))
    doc, problems = document(inp, out, fault, motor, t)
    write_text_atomic(folder / "simulation.json", json.dumps(doc, indent=1) + "\n")
    if plot:
        figure.draw(out.samples, doc, folder / "simulation.png")
    return Simulation(doc, problems, True, [])
