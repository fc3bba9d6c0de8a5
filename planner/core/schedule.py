"""Encoder-count schedules: discretisation, limit checks, CSV/JSON and the C header.

``schedule.csv`` (interfaces.md): ``step,t_s,motor_0..motor_8``; absolute encoder-count
targets relative to the robot's zero reference, integers; times in seconds. Rounding is
deterministic (round half up). Limits are enforced by refusing, never by clipping:
:func:`violations` lists every row step that moves faster than rate limit x dt or leaves the
position limits, and the acceptance step (planner/core/acceptance.py) refuses such a plan.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
import struct
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from planner.core.errors import PlanInputError
from planner.core.failures import Failure
from tendril_model import Actuation, RobotDescription

SCHEDULE_FORMAT = "tendril-schedule/1"
HEADER = ["step", "t_s"] + [f"motor_{m}" for m in range(9)]


@dataclass
class Schedule:
    """Times (K,) in s and integer counts (K, 9), motor order."""

    t_s: np.ndarray
    counts: np.ndarray


def format_time(t: float) -> str:
    return f"{t:.6f}"


def discretise(act: Actuation, t: np.ndarray, lengths_m: np.ndarray) -> Schedule:
    """Round tendon path lengths (K, 9, tendon order, m) at times t to encoder targets."""
    t_txt = np.array([float(format_time(x)) for x in t])
    return Schedule(t_s=t_txt, counts=act.counts_from_lengths(lengths_m))


#: Counts every motor must be able to move in one time step at its rate limit: schedules keep
#: one count per step as margin (motor_speed_m_per_s), so a step of fewer than 2 counts leaves
#: the motor no speed at all.
MIN_COUNTS_PER_STEP = 2


def step_is_too_short(rate_limits_counts_per_s: Sequence[float], dt_s: float) -> bool:
    """Whether a time step ``dt_s`` (s) leaves some motor fewer than MIN_COUNTS_PER_STEP whole
    counts at its rate limit (counts/s): the test replay_speed_m_per_s applies."""
    return any(math.floor(r * dt_s) < MIN_COUNTS_PER_STEP for r in rate_limits_counts_per_s)


def min_time_step_s(rate_limits_counts_per_s: Sequence[float]) -> float:
    """The shortest time step (s) that :func:`step_is_too_short` accepts."""
    dt = MIN_COUNTS_PER_STEP / min(rate_limits_counts_per_s)
    while step_is_too_short(rate_limits_counts_per_s, dt):
        dt = math.nextafter(dt, math.inf)
    return dt


def step_needed(rates: Sequence[float]) -> str:
    """'a step of at least ... s (...)': the shortest time step the rate limits allow, in words."""
    return (f"a step of at least {min_time_step_s(rates):.4g} s ({MIN_COUNTS_PER_STEP} counts per step at the "
            f"slowest motor's rate limit, {min(rates):g} counts/s)")


def check_knot_step(rates: Sequence[float], duration_s: float, knots: int, where: str) -> None:
    """Refuse (PlanInputError) ``knots`` knots over ``duration_s`` seconds when the knot step
    duration / (knots - 1) is too short for the motor rate limits (counts/s). ``where`` says
    where the duration comes from (``--loop-cycles 2 x --period-s 20 s``)."""
    dt = duration_s / (knots - 1)
    if not step_is_too_short(rates, dt):
        return
    most = int(duration_s / min_time_step_s(rates)) + 1
    while most > 2 and step_is_too_short(rates, duration_s / (most - 1)):
        most -= 1
    raise PlanInputError(f"--knots {knots}: the knot step {duration_s:g} s / {knots - 1} = {dt:.4f} s ({where}) is "
                         f"too short for the motor rate limits; expected at most {most} knots, or a longer "
                         f"duration: {step_needed(rates)}")


def motor_speed_m_per_s(act: Actuation, dt: float) -> np.ndarray:
    """Per-motor pay-out speed (m/s, motor order) that a schedule with row step ``dt`` (s) may
    use: the count-rate limit less one count per step (the margin that keeps the rounded
    schedule inside the limit). Raises PlanInputError when ``dt`` leaves no count per step."""
    rates = act.rate_limit
    if step_is_too_short(rates, dt):
        raise PlanInputError(f"the time step dt = {dt:.4g} s is too short for the motor rate limits: expected "
                             f"{step_needed(rates)} (fewer --knots, a longer --period-s, or a longer --dt)")
    return (np.floor(rates * dt) - 1.0) / dt / np.abs(act.counts_per_m)


#: Counts a step may exceed rate limit x dt by before it is a violation (floating point of dt).
RATE_TOLERANCE_COUNTS = 1e-9


def rate_allowance(act: Actuation, t_s: np.ndarray) -> np.ndarray:
    """(K-1, 9) the counts each motor may move in each row step of times ``t_s`` (s): rate
    limit x dt. The one rate-limit rule: :func:`violations` (acceptance and verify) and the
    rounding's rate pass (planner/core/rounding.py) both test ``jump > allowance``."""
    dt = np.diff(np.asarray(t_s, dtype=float))
    return act.rate_limit[None, :] * dt[:, None] + RATE_TOLERANCE_COUNTS


def rate_breaks(act: Actuation, t_s: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """(K-1, 9) bool: which motor breaks its rate limit in which row step (NaN counts as broken)."""
    return ~(np.abs(np.diff(np.asarray(counts, dtype=float), axis=0)) <= rate_allowance(act, t_s))


def outside_position_limits(act: Actuation, counts: np.ndarray) -> np.ndarray:
    """(..., 9) bool: counts outside the motors' position limits (the one position-limit rule,
    used by :func:`violations` and the rounding's candidates; NaN counts as outside)."""
    lo, hi = act.position_limits()
    c = np.asarray(counts, dtype=float)
    return ~((c >= lo) & (c <= hi))


@dataclass(frozen=True)
class StartState:
    """Where the robot is when a schedule starts: time ``t_s`` (s) and counts (9, motor
    order). The default is the robot's home: the zero reference, all zeros, at t = 0."""

    t_s: float = 0.0
    counts: tuple[int, ...] = (0,) * 9
    declared: bool = False

    @classmethod
    def from_json(cls, doc: dict | None) -> StartState:
        """plan.json's ``start_state`` ({"t_s": s, "counts": [9 integers]}); absent: home."""
        if doc is None:
            return cls()
        t = float(doc["t_s"])
        counts = tuple(int(c) for c in doc["counts"])
        if len(counts) != 9 or not math.isfinite(t):
            raise ValueError("expected t_s (a finite time, s) and 9 integer counts")
        return cls(t, counts, True)

    def to_json(self) -> dict:
        """plan.json's ``start_state``: t_s (s) and counts (9, motor order)."""
        return {"t_s": self.t_s, "counts": list(self.counts)}

    def words(self) -> str:
        return "the declared start state" if self.declared else "the robot's home (all zeros at t = 0)"


def start_violations(act: Actuation, sched: Schedule, start: StartState | None = None) -> list[Failure]:
    """The start check: row 0 must be the start state (its time and counts): the robot is
    there when the schedule begins, so any difference is a move in no time, which no rate
    limit allows. One line saying where the schedule starts."""
    start = start or StartState()
    c0 = np.asarray(sched.counts[0], dtype=float)
    t0 = float(sched.t_s[0])
    home = np.asarray(start.counts, dtype=float)
    off = np.nonzero(~(c0 == home))[0]
    if not t0 == start.t_s:
        return [Failure("start", f"start: row 0 is at t = {t0:g} s, not at {start.words()}: the schedule must "
                        f"begin where the robot is (t = {start.t_s:g} s)")]
    if len(off):
        m = int(off[np.argmax(np.abs(c0[off] - home[off]))])
        return [Failure("start", f"start: row 0 is at counts [{', '.join(str(int(v)) for v in c0)}], not at "
                        f"{start.words()}: motor_{m} would move {abs(c0[m] - home[m]):.0f} counts in 0 s "
                        f"(rate limit {act.rate_limit[m]:g} counts/s)")]
    return []


def violations(act: Actuation, sched: Schedule, start: StartState | None = None) -> list[Failure]:
    """Typed limit violations (planner/core/failures.py; empty when the schedule is within
    every limit): with ``start``, the start state (:func:`start_violations`); the position
    limits, increasing times and the rate limits (:func:`rate_breaks`)."""
    out: list[Failure] = [] if start is None else start_violations(act, sched, start)
    lo, hi = act.position_limits()
    c = sched.counts
    outside = outside_position_limits(act, c)
    for m in range(9):
        bad = np.nonzero(outside[:, m])[0]
        if len(bad):
            k = int(bad[0])
            out.append(Failure("position", f"motor_{m} step {k}: {int(c[k, m])} counts outside the position limits "
                               f"[{lo[m]}, {hi[m]}]"))
    if len(c) > 1:
        dt = np.diff(sched.t_s)
        if not np.all(dt > 0):
            k = int(np.nonzero(~(dt > 0))[0][0])
            out.append(Failure("time", f"step {k + 1}: time {sched.t_s[k + 1]} s does not increase"))
        else:
            allowed = rate_allowance(act, sched.t_s)
            breaks = rate_breaks(act, sched.t_s, c)
            jump = np.abs(np.diff(c, axis=0))
            for m in range(9):
                bad = np.nonzero(breaks[:, m])[0]
                if len(bad):
                    k = int(bad[0])
                    out.append(Failure("rate", f"motor_{m} step {k + 1}: moves {int(jump[k, m])} counts in "
                                       f"{dt[k]:.6g} s, rate limit allows {allowed[k, m]:.6g}"))
    return out


def csv_text(sched: Schedule) -> str:
    lines = [",".join(HEADER)]
    for k, (t, row) in enumerate(zip(sched.t_s, sched.counts, strict=True)):
        lines.append(",".join([str(k), format_time(t)] + [str(int(x)) for x in row]))
    return "\n".join(lines) + "\n"


def _schedule_sources(robot: RobotDescription) -> dict[str, str]:
    """schedule.json key -> the robot description key its numbers come from."""
    sources = {"counts_per_mm": "motors.counts_per_mm", "count_sign": "motors.count_sign",
               "rate_limit_counts_per_s": "motors.rate_limit_counts_per_s"}
    for s in robot.sections:
        sources[f"zero_reference.section_length_mm.{s.name}"] = f"sections.{s.name}.calibration.zero_length_mm"
    return sources


def assumed_metadata(robot: RobotDescription) -> dict[str, dict[str, str]] | None:
    """Which of schedule.json's numbers come from ASSUMED robot values: schedule.json key ->
    ``{"robot_key": ..., "note": "ASSUMED: ..."}``; None when the robot file's marks are not at
    hand (:func:`tendril_model.assumed.assumed_values`)."""
    from tendril_model.assumed import assumed_values

    marks = assumed_values(robot)
    if marks is None:
        return None
    return {key: {"robot_key": src, "note": marks[src]} for key, src in _schedule_sources(robot).items()
            if src in marks}


def metadata(robot: RobotDescription, plan_bytes: bytes, tension_n: np.ndarray | None = None,
             schedule_bytes: bytes | None = None) -> dict:
    """schedule.json (interfaces.md): counts per mm, count sign, zero reference (mm), rate
    limits (counts/s), the robot's and the plan's SHA-256, ``assumed_values`` and, with
    ``schedule_bytes``, ``schedule_sha256`` (of schedule.csv's bytes); with
    ``tension_n`` (rows, 9, N, tendon order: a statics robot's predicted tensions) also
    :func:`tension_metadata`."""
    zero = {s.name: s.calibration.zero_length_m * 1e3 for s in robot.sections}
    meta = {
        "format": SCHEDULE_FORMAT,
        "units": {"t_s": "s", "motor_k": "encoder counts relative to zero_reference"},
        "counts_per_mm": list(robot.motors.counts_per_mm),
        "count_sign": robot.motors.count_sign,
        "zero_reference": {
            "description": "every extensible section at its zero-reference length (fully compressed), all straight",
            "section_length_mm": zero,
        },
        "rate_limit_counts_per_s": list(robot.motors.rate_limit_counts_per_s),
        "robot_sha256": robot.sha256(),
        "plan_sha256": hashlib.sha256(plan_bytes).hexdigest(),
        "assumed_values": assumed_metadata(robot),
    }
    if schedule_bytes is not None:  # the schedule planned: verify reports whether schedule.csv still is
        meta["schedule_sha256"] = hashlib.sha256(schedule_bytes).hexdigest()
    if tension_n is not None:   # statics robots only: a kinematic schedule.json is as before
        meta.update(tension_metadata(robot, tension_n))
        meta["units"]["tension_n"] = "N, per row and motor (motor order), predicted by the statics model"
    return meta


def motor_tensions(robot: RobotDescription, tension_n: np.ndarray) -> np.ndarray:
    """Tensions (rows, 9) from tendon order to motor order (column m: the tendon motor m drives)."""
    T = np.atleast_2d(np.asarray(tension_n, dtype=float))
    out = np.empty_like(T)
    out[:, list(robot.motor_of_tendon())] = T
    return out


def tension_metadata(robot: RobotDescription, tension_n: np.ndarray) -> dict:
    """schedule.json's tension keys: ``tension_n`` (rows x 9, N, motor order, 4 decimals), the
    tensions the statics model predicts at each row's counts (a controller can compare them
    with the load cells), and ``tension_max_n``, the robot's (ASSUMED) limit."""
    T = np.round(motor_tensions(robot, tension_n), 4) + 0.0
    return {"tension_model": "statics", "tension_max_n": robot.statics.tension_max_n,
            "tension_n": T.tolist()}


def read_schedule_csv(path: Path) -> Schedule:
    """Parse schedule.csv; bad content raises PlanInputError naming the file and field."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise PlanInputError(f"{path}: cannot read ({exc.strerror or exc})") from None
    return parse_schedule_csv(text, path)


#: Counts are int32 on the controller (schedule.h): a count outside [-2^31, 2^31) is bad input.
COUNT_BOUND = 2 ** 31


def parse_schedule_csv(text: str, path: Path | str) -> Schedule:
    """schedule.csv's text as a Schedule (``path`` names the file in messages); bad content
    raises PlanInputError naming the file and field."""
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if not lines or lines[0].strip().split(",") != HEADER:
        raise PlanInputError(f"{path}: header: expected {','.join(HEADER)}")
    t, rows = [], []
    for i, ln in enumerate(lines[1:], start=1):
        parts = ln.split(",")
        if len(parts) != len(HEADER):
            raise PlanInputError(f"{path}: line {i + 1}: expected {len(HEADER)} columns, got {len(parts)}")
        try:
            step = int(parts[0])
            t.append(float(parts[1]))
            rows.append([int(x) for x in parts[2:]])
        except ValueError:
            raise PlanInputError(f"{path}: line {i + 1}: expected an integer step, a float t_s and integer "
                                 "motor counts") from None
        if step != i - 1:
            raise PlanInputError(f"{path}: line {i + 1}: step: expected {i - 1}, got {step}")
        if not np.isfinite(t[-1]):
            raise PlanInputError(f"{path}: line {i + 1}: t_s: expected a finite time")
        if not all(-COUNT_BOUND <= c < COUNT_BOUND for c in rows[-1]):
            raise PlanInputError(f"{path}: line {i + 1}: motor counts: expected 32-bit integers")
    if not rows:
        raise PlanInputError(f"{path}: expected at least one schedule row")
    return Schedule(np.array(t), np.array(rows, dtype=np.int64))


C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if inline int long "
    "register restrict return short signed sizeof static struct switch typedef union unsigned void volatile "
    "while _Bool _Complex _Imaginary bool true false".split())


def c_identifier(name: str) -> str:
    """``name`` as a C identifier: every character outside [A-Za-z0-9_] becomes '_' (so
    ``my-robot`` gives ``my_robot``). Raises PlanInputError when nothing usable is left, or
    the result starts with a digit or is a C keyword."""
    ident = re.sub(r"[^A-Za-z0-9_]", "_", name)
    if not ident.strip("_") or ident[0].isdigit() or ident in C_KEYWORDS:
        raise PlanInputError(f"--name {name!r}: expected a C identifier prefix (letters, digits and '_', "
                             "not starting with a digit, not a C keyword)")
    return ident


#: schedule.h's format (docs/interfaces-additions.md "schedule.h format 2").
HEADER_FORMAT = 2


@dataclass(frozen=True)
class HeaderCheck:
    """What a schedule.h records about the check its schedule passed (format 2): the sha256
    (64 hex) of plan.json's and schedule.csv's bytes as verified, of the robot description
    (``RobotDescription.sha256()``) and of the scene files (:func:`scene_files_sha256`);
    ``files``: (what, path, sha256) of every hashed file, listed in the header's comment;
    the clearance rule and what the verdict was checked against, in words; whether that was
    the planned scene and base pose; and the motors' position limits in counts."""

    plan_sha256: str
    schedule_sha256: str
    robot_sha256: str
    scene_sha256: str
    files: tuple[tuple[str, str, str], ...]
    clearance_rule: str
    checked_against: str
    planned_scene: bool
    count_min: tuple[int, ...]
    count_max: tuple[int, ...]
    verdict: str = "PASS"
    #: optional tension bands the controller's supervisor holds (N, motor order; planner/simulate/header.py):
    #: fixed (9,) and, for a statics plan, per row (rows, 9)
    tension_min_n: tuple[float, ...] | None = None
    tension_max_n: tuple[float, ...] | None = None
    row_tension_min_n: np.ndarray | None = None
    row_tension_max_n: np.ndarray | None = None


def scene_files_sha256(files: Sequence[dict], source: str) -> str:
    """The scene's hash in schedule.h: sha256 of the lines ``"<sha256>  <path>\n"`` of its
    files (plan.json's record order; the ``sha256sum`` format), or of ``"builtin  <source>\n"``
    for a scene built from no file (builtin:iss-rack)."""
    lines = [f"{f['sha256']}  {f['path']}\n" for f in files] or [f"builtin  {source}\n"]
    return hashlib.sha256("".join(lines).encode()).hexdigest()


def _c_float(v: float) -> str:
    """A C float literal (``200.0f``, ``38.2f``, ``1.5e-05f``)."""
    text = f"{float(v):.9g}"
    return (text if any(c in text for c in ".e") else text + ".0") + "f"


def _c_floats(values: Sequence[float]) -> str:
    return ", ".join(_c_float(v) for v in values)


def _comment_safe(text: str) -> str:
    """``text`` that cannot end a C comment (a path may hold ``*/``)."""
    return str(text).replace("*/", "*\\/")


def _header_comment(check: HeaderCheck) -> list[str]:
    """The comment block of a format-2 header: every hashed file, the rule, the verdict."""
    lines = ["/* Checked by tendril verify before export (schedule.h format 2).",
             "   Hashed files (sha256):"]
    lines += [f"     {what}: {sha}  {_comment_safe(path)}" for what, path, sha in check.files]
    if not any(what.startswith("scene") for what, _, _ in check.files):
        lines.append("     scene: built from no file (its hash: sha256 of \"builtin  <source>\\n\")")
    against = _comment_safe(check.checked_against) + ("" if check.planned_scene else
                                                      " (NOT the planned scene/base pose)")
    return [*lines, f"   Clearance rule: {_comment_safe(check.clearance_rule)}.",
            f"   Verify verdict: {check.verdict}, checked against {against}.", "*/"]


def _tension_band_lines(name: str, up: str, check: HeaderCheck) -> list[str]:
    """The optional tension bands (N): fixed per motor, and per row for a statics plan."""
    out: list[str] = []
    if check.tension_min_n is not None and check.tension_max_n is not None:
        out += [f"#define {up}_HAS_TENSION_BANDS 1",
                f"static const float {name}_tension_min_n[{up}_MOTORS] = {{{_c_floats(check.tension_min_n)}}};",
                f"static const float {name}_tension_max_n[{up}_MOTORS] = {{{_c_floats(check.tension_max_n)}}};"]
    if check.row_tension_min_n is not None and check.row_tension_max_n is not None:
        out.append(f"#define {up}_HAS_ROW_TENSION_BANDS 1")
        for key, arr in (("min", check.row_tension_min_n), ("max", check.row_tension_max_n)):
            out.append(f"static const float {name}_row_tension_{key}_n[{up}_STEPS][{up}_MOTORS] = {{")
            out += ["  {" + _c_floats(row) + "}," for row in np.asarray(arr, dtype=float)]
            out.append("};")
    return out


#: rows per block of a streamed header's integrity table (firmware/README.md "Streamed mode")
STREAM_BLOCK_ROWS = 16


def stream_row_bytes(k: int, t_ms: int, counts: Sequence[int]) -> bytes:
    """Row k as the firmware receives it (the ROW frame's 44-byte payload): u32 row index,
    u32 t_ms, 9 x i32 counts, little-endian."""
    return struct.pack("<II9i", k, t_ms, *(int(c) for c in counts))


def block_table(sched: Schedule, block_rows: int = STREAM_BLOCK_ROWS) -> list[tuple[int, int, int]]:
    """(first row, its t_ms, CRC-32/ISO-HDLC of the rows' ROW payloads) of each block of
    ``block_rows`` rows (the last block may be shorter)."""
    t_ms = [int(round(t * 1000)) for t in sched.t_s]
    out = []
    for first in range(0, len(t_ms), block_rows):
        data = b"".join(stream_row_bytes(k, t_ms[k], sched.counts[k])
                        for k in range(first, min(first + block_rows, len(t_ms))))
        out.append((first, t_ms[first], zlib.crc32(data)))
    return out


def _block_table_lines(name: str, up: str, sched: Schedule, block_rows: int) -> list[str]:
    """A streamed header's rows: none; the per-block table the controller checks each block against."""
    if not 2 <= block_rows <= 32:
        raise ValueError(f"streamed header: block_rows {block_rows}: expected 2..32 "
                         "(the controller's ring holds 4 blocks of 32)")
    table = block_table(sched, block_rows)
    return [f"#define {up}_STREAMED 1", f"#define {up}_BLOCK_ROWS {block_rows}", f"#define {up}_BLOCKS {len(table)}",
            f"static const uint32_t {name}_block_t0_ms[{up}_BLOCKS] = {{",
            "  " + ", ".join(str(t) for _, t, _ in table), "};",
            f"static const uint32_t {name}_block_crc32[{up}_BLOCKS] = {{",
            "  " + ", ".join(f"0x{c:08x}u" for _, _, c in table), "};"]


def c_header_text(sched: Schedule, robot: RobotDescription, name: str = "tendril_schedule",
                  check: HeaderCheck | None = None, streamed_block_rows: int | None = None) -> str:
    """A C header for the motor-controller sketch (format 2, docs/interfaces-additions.md):
    steps x 9 int32 counts plus times in ms, and what the schedule was checked against
    (``check``: the hashes, the verdict, the motors' limits; required). ``name`` is made a C
    identifier first (:func:`c_identifier`). ``streamed_block_rows``: a streamed header
    (``UP_STREAMED 1``): no row arrays (nor per-row tension bands), instead the per-block
    table of :func:`block_table`; the rows come over serial (firmware/README.md)."""
    if check is None:
        raise ValueError("a format-2 schedule.h needs the check the schedule passed (HeaderCheck)")
    name = c_identifier(name)
    K = len(sched.t_s)
    dt = np.diff(sched.t_s)
    uniform = K > 1 and np.allclose(dt, dt[0], atol=1e-9)
    up = name.upper()
    lines = [
        "/* Generated by tendril-planner. Do not edit. */",
        "/* Encoder-count targets relative to the zero reference (every extensible section fully",
        "   compressed, straight); motors 0-2 base, 3-5 middle, 6-8 tip. Times in milliseconds. */",
        f"/* robot_sha256: {robot.sha256()} */",
        *_header_comment(check),
        f"#ifndef {up}_H",
        f"#define {up}_H",
        "#include <stdint.h>",
        f"#define {up}_STEPS {K}",
        f"#define {up}_MOTORS 9",
    ]
    if uniform:
        lines.append(f"#define {up}_DT_MS {int(round(dt[0] * 1000))}")
    lines += [
        f"#define {up}_HEADER_FORMAT {HEADER_FORMAT}",
        f'#define {up}_PLAN_SHA256 "{check.plan_sha256}"',
        f'#define {up}_SCHEDULE_SHA256 "{check.schedule_sha256}"',
        f'#define {up}_ROBOT_SHA256 "{check.robot_sha256}"',
        f'#define {up}_SCENE_SHA256 "{check.scene_sha256}"',
        f'#define {up}_VERIFY_VERDICT "{check.verdict}"',
        f"#define {up}_CHECKED_AGAINST_PLANNED_SCENE {1 if check.planned_scene else 0}",
        f"static const float {name}_counts_per_mm[{up}_MOTORS] = {{{_c_floats(robot.motors.counts_per_mm)}}};",
        f"static const float {name}_rate_limit_counts_per_s[{up}_MOTORS] = "
        f"{{{_c_floats(robot.motors.rate_limit_counts_per_s)}}};",
        f"static const int32_t {name}_count_min[{up}_MOTORS] = {{{', '.join(str(int(v)) for v in check.count_min)}}};",
        f"static const int32_t {name}_count_max[{up}_MOTORS] = {{{', '.join(str(int(v)) for v in check.count_max)}}};",
    ]
    if streamed_block_rows is not None:
        lines += _tension_band_lines(name, up, dataclasses.replace(check, row_tension_min_n=None,
                                                                   row_tension_max_n=None))
        lines += _block_table_lines(name, up, sched, streamed_block_rows)
        lines.append(f"#endif /* {up}_H */")
        return "\n".join(lines) + "\n"
    lines += _tension_band_lines(name, up, check)
    lines.append(f"static const uint32_t {name}_t_ms[{up}_STEPS] = {{")
    lines.append("  " + ", ".join(str(int(round(t * 1000))) for t in sched.t_s))
    lines.append("};")
    lines.append(f"static const int32_t {name}_counts[{up}_STEPS][{up}_MOTORS] = {{")
    for row in sched.counts:
        lines.append("  {" + ", ".join(str(int(x)) for x in row) + "},")
    lines.append("};")
    lines.append(f"#endif /* {up}_H */")
    return "\n".join(lines) + "\n"


def schedule_json_text(meta: dict) -> str:
    return json.dumps(meta, indent=2) + "\n"
