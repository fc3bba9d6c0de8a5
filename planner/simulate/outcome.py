"""simulation.json: what the run did against what verify accepted. Tracking error in counts,
tensions and band margins in N, tip deviation in mm (forward kinematics of the achieved
counts against the planned rows' counts, tendril_model's kinematic model), speeds in
counts/s, times in s (simulated, from the controller's start), tick times in us (host wall
clock: the one measured, machine-dependent part of the file, under ``timing``).
"""

from __future__ import annotations

import numpy as np

from planner.simulate import assumed, binding
from planner.simulate.faults import EXPECTED, FaultSpec, expected_within_s
from planner.simulate.setup import Inputs

FORMAT = "tendril-simulation/1"


def tips_mm(inp: Inputs, counts: np.ndarray) -> np.ndarray:
    """(K, 3) tip positions (mm, robot base frame) of count rows (K, 9), kinematic model."""
    q = inp.act.q_from_counts(np.asarray(counts, dtype=float))
    return inp.model.evaluate(inp.model.tip_pose, q)[0] * 1e3


def _r(x: float, nd: int = 4) -> float | None:
    return None if not np.isfinite(x) else round(float(x), nd) + 0.0


def _per_motor(values, nd: int = 4) -> list:
    return [_r(v, nd) for v in values]


def limit_problems(inp: Inputs, res: binding.Result) -> list[str]:
    """Position limits crossed by the motors' shafts (the header's count limits)."""
    lo, hi = inp.act.position_limits()
    return [f"motor_{m} position {res.counts_min[m]:.1f}..{res.counts_max[m]:.1f} counts outside the limits "
            f"[{lo[m]}, {hi[m]}]" for m in range(9)
            if res.counts_min[m] < lo[m] - 0.5 or res.counts_max[m] > hi[m] + 0.5]


def rate_overshoot(inp: Inputs, res: binding.Result) -> list[str]:
    rates = inp.robot.motors.rate_limit_counts_per_s
    return [f"motor_{m} speed {res.speed_max[m]:.0f} counts/s over {assumed.RATE_TOLERANCE:g} x its rate limit "
            f"({rates[m]:g} counts/s)" for m in range(9) if res.speed_max[m] > assumed.RATE_TOLERANCE * rates[m]]


def tracking_problems(inp: Inputs, res: binding.Result) -> list[str]:
    out = []
    for m in range(9):
        tol = assumed.TRACKING_TOLERANCE_MM * inp.robot.motors.counts_per_mm[m]
        if res.track_err_max[m] > tol:
            out.append(f"motor_{m} tracking error {res.track_err_max[m]:.1f} counts at t = "
                       f"{res.track_err_t_s[m]:.3f} s beyond the tolerance {tol:.1f} counts "
                       f"({assumed.TRACKING_TOLERANCE_MM} mm)")
    return out


def fault_check(fault: FaultSpec | None, run: binding.RunOutput, row_dt: float,
                lead_rows: int = assumed.LEAD_ROWS) -> dict | None:
    """Whether an injected fault ended as documented (state, cause, time bound)."""
    if fault is None:
        return None
    exp = EXPECTED[fault.kind]
    state = binding.STATES[run.result.final_state]
    stops = [e for e in run.log if e["to"] in ("controlled-stop", "e-stop")]
    reached = [e for e in run.log if e["to"] == exp.state]
    causes = sorted({e["event"] for e in run.log} - {"end"})
    within = expected_within_s(fault.kind, row_dt, lead_rows)
    if exp.state == "done":
        late = [e["t_s"] for e in run.log if e["event"] == "row-late"]
        back = [e["t_s"] for e in run.log if e["event"] == "row-arrived"]
        delay = back[0] - late[0] if late and back else None
        ok = state == "done" and not stops and delay is not None and delay <= within
    else:
        first = reached[0] if reached else None
        t0 = run.result.fault_at_s
        delay = None if first is None or t0 < 0 else first["t_s"] - t0
        ok = state == exp.state and first is not None and first["event"] in exp.events and \
            delay is not None and delay <= within
    return {"kind": fault.kind, "expected_state": exp.state, "expected_events": list(exp.events),
            "expected_within_s": _r(within), "final_state": state, "causes": causes,
            "detected_after_s": _r(delay) if delay is not None else None, "as_documented": bool(ok),
            "what": exp.what}


def tip_deviation_mm(inp: Inputs, run: binding.RunOutput) -> np.ndarray:
    """(rows reached,) distance (mm) between the tip of the achieved and of the planned counts."""
    k = np.nonzero(run.row_reached)[0]
    if not len(k):
        return np.zeros(0)
    return np.linalg.norm(tips_mm(inp, run.row_counts[k]) - tips_mm(inp, inp.sched.counts[k]), axis=1)


def _bands(inp: Inputs) -> dict:
    top = float(inp.robot.statics.tension_max_n)
    if inp.statics_tension_n is not None and not inp.streamed:
        return {"kind": f"per-row (statics prediction +- max({assumed.BAND_ABS_N:g} N, {assumed.BAND_REL:g} x T))",
                "tension_max_n": top}
    return {"kind": "fixed", "tension_min_n": assumed.SLACK_THRESHOLD_N, "tension_max_n": top}


def document(inp: Inputs, run: binding.RunOutput, fault: FaultSpec | None, fault_motor: int,
             fault_t: float) -> tuple[dict, list[str]]:
    """simulation.json's content and the problems (empty: the motion stayed inside what verify accepted)."""
    res = run.result
    dev = tip_deviation_mm(inp, run)
    state = binding.STATES[res.final_state]
    row_dt = float(np.median(np.diff(inp.sched.t_s))) if len(inp.sched.t_s) > 1 else 0.0
    problems: list[str] = []
    if res.header_error:
        problems.append(f"the controller refused the header (error {res.header_error}, row {res.header_row}, "
                        f"motor {res.header_motor})")
    faults = [e for e in run.log if e["event"] != "end"]
    problems += [f"{e['event']} at t = {e['t_s']:.3f} s, row {e['row']}"
                 + (f", motor_{e['motor']}" if e["motor"] is not None else "") + f": {e['from']} -> {e['to']}"
                 for e in faults]
    if state != "done" and not faults:
        problems.append(f"the run ended in {state}")
    limits = limit_problems(inp, res)
    problems += limits + tracking_problems(inp, res)
    if res.log_dropped:
        problems.append(f"{res.log_dropped} transitions not logged (the log was full)")
    doc = {
        "format": FORMAT,
        "units": {"tracking": "encoder counts", "tension": "N", "tip": "mm", "t_s": "s from the controller's start",
                  "speed": "counts/s", "tick": "us (host wall clock)"},
        "rows": len(inp.sched.t_s), "rows_reached": int(run.row_reached.sum()),
        "duration_s": _r(float(inp.sched.t_s[-1] - inp.sched.t_s[0])), "end_t_s": _r(res.end_t_s),
        "tracking_error_counts_max": _per_motor(res.track_err_max),
        "tracking_error_t_s": _per_motor(res.track_err_t_s, 3),
        "tracking_tolerance_counts": _per_motor([assumed.TRACKING_TOLERANCE_MM * c
                                                 for c in inp.robot.motors.counts_per_mm]),
        "tension_n_min": _per_motor(res.tension_min), "tension_n_max": _per_motor(res.tension_max),
        "tension_band": _bands(inp),
        "tension_margin_low_n": _per_motor(res.band_margin_low),
        "tension_margin_high_n": _per_motor(res.band_margin_high),
        "tip_deviation_mm_max": _r(float(dev.max())) if len(dev) else None,
        "tip_deviation_mm_median": _r(float(np.median(dev))) if len(dev) else None,
        "speed_counts_per_s_max": _per_motor(res.speed_max, 2),
        "rate_overshoot": rate_overshoot(inp, res),
        "position_counts_min": _per_motor(res.counts_min, 2), "position_counts_max": _per_motor(res.counts_max, 2),
        "faults": faults, "log": run.log, "log_dropped": int(res.log_dropped),
        "log_frames_received_by_host": int(res.log_frames_received),
        "final_state": state, "limits_exceeded": limits,
        "serial": {"naks": int(res.naks), "crc_errors": int(res.crc_errors), "rows_rejected": int(res.rows_rejected),
                   "blocks_rejected": int(res.blocks_rejected)},
        "injected_fault": None if fault is None else {"kind": fault.kind, "motor": fault_motor, "t_s": _r(fault_t),
                                                      "injected_at_s": _r(res.fault_at_s)},
        "fault_outcome": fault_check(fault, run, row_dt, inp.lead_rows),
        "streamed": inp.streamed,
        "control_tick_us_max": _r(res.tick_us_max, 1),
        "timing": {"control_tick_us_max": _r(res.tick_us_max, 1), "control_tick_us_p999": _r(res.tick_us_p999, 1),
                   "control_tick_us_mean": _r(res.tick_us_mean, 3),
                   "note": "host wall clock per fw_controller_tick; the only machine-dependent numbers here"},
        "verdict": "pass" if not problems else "fail", "problems": problems,
    }
    return doc, problems
