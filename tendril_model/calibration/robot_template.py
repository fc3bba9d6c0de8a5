"""A complete robot description for any robot of the class (three sections, three tendons each),
written from a lab's own numbers: ``tendril robot init``.

Every value the caller did not give is written with an ``ASSUMED`` comment saying what it
was derived from; values given are marked ``given``. Units: the file's (mm, deg, s).
"""

from __future__ import annotations

from dataclasses import dataclass

from tendril_model.calibration.data import CalibrationDataError

SECTIONS = ("base", "middle", "tip")


@dataclass(frozen=True)
class InitOptions:
    """What ``tendril robot init`` was given; ``None`` = not given (an ASSUMED default)."""

    name: str
    lengths_mm: tuple[float, float, float]
    extensible: tuple[str, ...] = ()
    max_lengths_mm: tuple[float, float, float] | None = None
    tendon_radius_mm: float | None = None
    outer_diameter_mm: float | None = None
    tendon_angles_deg: tuple[float, ...] | None = None
    spacer_count: int | None = None
    source_note: str = ""


def parse_numbers(text: str, option: str, n: int, positive: bool = True) -> tuple[float, ...]:
    """``A,B,C`` -> n floats; one-line error naming the option."""
    try:
        vals = tuple(float(x) for x in text.split(","))
    except ValueError:
        vals = ()
    if len(vals) != n or (positive and any(not v > 0 for v in vals)):
        kind = "positive numbers" if positive else "numbers"
        raise CalibrationDataError(f"{option} {text!r}: expected {n} comma-separated {kind}")
    return vals


def _line(key: str, value: str, note: str) -> str:
    text = f"{key} = {value}"
    return f"{text:<31} # {note}" if note else text


def _section(j: int, o: InitOptions) -> list[str]:
    name = SECTIONS[j]
    ext = name in o.extensible
    lmin = o.lengths_mm[j]
    lmax = o.max_lengths_mm[j] if (ext and o.max_lengths_mm) else (lmin * 1.5 if ext else lmin)
    lmax_note = ("given" if (ext and o.max_lengths_mm) else "ASSUMED: 1.5 x the minimum length") if ext else \
        "non-extensible: the same as length_min_mm"
    r = o.tendon_radius_mm if o.tendon_radius_mm is not None else max(2.0, 0.05 * sum(o.lengths_mm) / 3)
    r_note = "given" if o.tendon_radius_mm is not None else "ASSUMED: 5 % of the mean section length, at least 2 mm"
    od = o.outer_diameter_mm if o.outer_diameter_mm is not None else 2 * r + 2.0
    od_note = "given" if o.outer_diameter_mm is not None else "ASSUMED: tendon circle + 1 mm rim"
    if o.tendon_angles_deg is not None:
        ang = o.tendon_angles_deg[3 * j:3 * j + 3]
        ang_note = "given"
    else:
        ang = tuple(40.0 * j + 120.0 * k for k in range(3))
        ang_note = "ASSUMED: 120 deg apart, each section turned 40 deg from the one below; calibrate fits them"
    count = o.spacer_count if o.spacer_count is not None else max(2, round(lmin / 5.0))
    lines = [
        "[[sections]]",
        _line("name", f'"{name}"', ""),
        _line("extensible", "true" if ext else "false", "given (--extensible)"),
        _line("length_min_mm", f"{lmin:g}", "given" + ("" if not ext else ": fully compressed")),
        _line("length_max_mm", f"{lmax:g}", lmax_note),
        _line("spacer_diameter_mm", f"{od:g}", od_note),
        _line("spacer_count", str(count), "given" if o.spacer_count is not None else "ASSUMED: one per 5 mm"),
        _line("tendon_radius_mm", f"{r:g}", r_note),
        _line("tendon_angles_deg", "[" + ", ".join(f"{a:g}" for a in ang) + "]", ang_note),
        _line("motors", f"[{3 * j}, {3 * j + 1}, {3 * j + 2}]",
              "ASSUMED: motor = tendon order; tendril calibrate identifies the real mapping"),
        _line("bend_max_deg", "90.0", "ASSUMED: no value given"),
        _line("capsules", str(max(4, round(lmin / 10.0))), "collision capsules along the section (one per 10 mm)"),
        "",
        "[sections.calibration]",
        _line("bending_gain", "1.0", "ASSUMED: geometry until calibrated"),
        _line("extension_gain", "1.0", "ASSUMED: geometry until calibrated"),
        _line("zero_length_mm", f"{lmin:g}", "the zero reference: the minimum length"),
        "",
    ]
    return lines


def robot_init_text(o: InitOptions) -> str:
    """The TOML text of a complete robot description (see the module docstring)."""
    if len(o.lengths_mm) != 3:
        raise CalibrationDataError("--section-lengths-mm: expected 3 lengths (base, middle, tip)")
    bad = [s for s in o.extensible if s not in ("middle", "tip")]
    if bad:
        raise CalibrationDataError(f"--extensible {','.join(o.extensible)}: expected none or middle,tip (or one of "
                                   f"them); got {bad[0]!r}")
    head = [
        "# Tendril robot description written by `tendril robot init` (docs/calibration.md).",
        "# Units: lengths in mm, angles in degrees, time in s. Values tagged ASSUMED were not given;",
        "# replace them with your robot's, or let `tendril calibrate` fit what it can.",
    ]
    if o.source_note:
        head += [f"# {line}" for line in o.source_note.splitlines()]
    head += ['format = "tendril-robot/1"', f'name = "{o.name}"', "", "[units]", 'length = "mm"', 'angle = "deg"',
             'time = "s"', ""]
    body: list[str] = []
    for j in range(3):
        body += _section(j, o)
    tail = [
        "[motors]",
        _line("counts_per_mm", "[" + ", ".join(["100.0"] * 9) + "]", "ASSUMED: no encoder resolution given"),
        _line("rate_limit_counts_per_s", "[" + ", ".join(["500.0"] * 9) + "]", "ASSUMED: 5 mm/s of tendon"),
        _line("count_sign", "1", "ASSUMED: + = pay-out"),
        "",
        "[limits]",
        _line("strain_rate_max_per_s", "0.02", "ASSUMED: |tendon strain rate| bound for the optimiser"),
        "",
        "[prickles]",
        _line("design", '"ring"', "ASSUMED: attachment hardware not given"),
        _line("section", '"tip"', "ASSUMED"),
        _line("spacer", "-1", "ASSUMED: the distal spacer"),
        _line("hooks", "4", "ASSUMED"),
        _line("collar_radius_mm", f"{(o.outer_diameter_mm or 10.0) / 2 + 1.0:g}", "ASSUMED: spacer rim + 1 mm"),
        _line("hook_length_mm", "4.0", "ASSUMED"),
        _line("capture_distance_mm", "5.0", "ASSUMED"),
        "",
    ]
    return "\n".join(head + body + tail)
