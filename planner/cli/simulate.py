"""``tendril simulate PLAN_DIR``: the plan's schedule through the compiled firmware core against
the motor and tendon plant at 1 kHz (planner/simulate, firmware/README.md). Exit 0 when the
executed motion stays inside what verify accepted, 1 when it does not (one line says where),
2 bad input."""

from __future__ import annotations

import argparse
from pathlib import Path

EXIT_OK, EXIT_REJECTED = 0, 1


def cmd_simulate(args: argparse.Namespace) -> int:
    from planner.simulate.faults import parse_fault
    from planner.simulate.run import simulate_folder  # lazy: numpy, the model, the compiler

    fault = parse_fault(args.fault) if args.fault else None
    sim = simulate_folder(Path(args.dir), fault=fault, seed=args.seed, plot=not args.no_plot,
                          streamed=args.streamed, flash_budget_bytes=args.flash_budget)
    if not sim.verified:
        print(f"simulate: verify does not pass {args.dir}: {sim.verify_problems[0] if sim.verify_problems else ''}")
        return EXIT_REJECTED
    d = sim.doc
    mode = " (streamed: rows over serial, block-checked)" if args.streamed else ""
    print(f"simulate {args.dir}: {d['final_state']} after {d['end_t_s']} s ({d['rows_reached']}/{d['rows']} rows)"
          + mode)
    print("  tracking error max (counts): " + " ".join(f"{x:g}" for x in d["tracking_error_counts_max"]))
    print("  tension min (N):             " + " ".join(f"{x:.3g}" for x in d["tension_n_min"]))
    print("  tension max (N):             " + " ".join(f"{x:.3g}" for x in d["tension_n_max"]))
    print(f"  tip deviation: max {d['tip_deviation_mm_max']} mm, median {d['tip_deviation_mm_median']} mm; "
          f"control tick max {d['control_tick_us_max']} us (p99.9 {d['timing']['control_tick_us_p999']} us)")
    if d["fault_outcome"] is not None:
        f = d["fault_outcome"]
        print(f"  fault {f['kind']}: {f['final_state']} ({', '.join(f['causes'])}), detected after "
              f"{f['detected_after_s']} s; documented: {f['expected_state']} within {f['expected_within_s']} s: "
              f"{'as documented' if f['as_documented'] else 'NOT as documented'}")
    print(f"  wrote {Path(args.dir) / 'simulation.json'}" + ("" if args.no_plot else " and simulation.png"))
    if sim.problems:
        print(f"simulate: the executed motion leaves what verify accepted: {sim.problems[0]}")
        return EXIT_REJECTED
    return EXIT_OK


def register(sub) -> None:
    """Add ``tendril simulate``."""
    p = sub.add_parser("simulate", help="run a plan's schedule through the firmware core against a motor/tendon plant",
                       description="Build the firmware core with the plan's schedule.h, run it at 1 kHz against a "
                       "motor, gearbox, encoder and tendon plant, write simulation.json and simulation.png into the "
                       "plan folder. Exit 0 when the motion stays inside what verify accepted, 1 when not.")
    p.add_argument("dir", metavar="PLAN_DIR", help="plan folder (verified first)")
    p.add_argument("--fault", default=None, metavar="KIND[:motor=M][,t=SECONDS]",
                   help="inject a fault: stall, encoder-loss, snap, jam, serial-loss, late-row (default motor: the "
                   "one that moves most; default t: the start of its fastest row, s from row 0)")
    p.add_argument("--seed", type=int, default=0, help="load-cell noise seed (default 0)")
    p.add_argument("--no-plot", action="store_true", help="skip simulation.png")
    p.add_argument("--streamed", action="store_true",
                   help="build the firmware with the streamed header (no rows in flash, a per-block CRC-32 table) "
                   "and stream the rows over the simulated serial link (firmware/README.md)")
    p.add_argument("--flash-budget", type=int, default=None, metavar="BYTES",
                   help="flash for a non-streamed header's row arrays (default: 458752, the Due's 512 KB less "
                   "64 KB for code); a longer schedule is refused (exit 2) unless --streamed")
    p.set_defaults(func=cmd_simulate)
