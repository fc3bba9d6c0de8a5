"""The robot description, read again from its own document (the TOML file or plan.json's
``robot``), without tendril_model. The file is in mm and degrees; everything returned is SI
(m, rad, s). What the fields mean is taken from /work/shared/design/model.md §1-8 and the
default robot file's comments: tendon i of section j sits at radius ``tendon_radius_mm`` and
angle ``tendon_angles_deg[i]`` in every section frame k <= j; ``spacer_diameter_mm`` / 2 is the
section's collision radius; ``capsules`` equal arc pieces per section; counts are
``count_sign * counts_per_mm * pay-out`` relative to the zero reference (every section at its
calibration ``zero_length_mm``, straight).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from planner.independent.errors import IndependentInputError

NAMES = ("base", "middle", "tip")
MM = 1e-3
DEG = math.pi / 180.0


@dataclass(frozen=True)
class SectionSpec:
    """One section, SI: lengths m, angles rad. ``gain_*``: the calibration (docs/model.md §9):
    shown length s = z + g_e (s_g - z) + c (s_g' - z') (c = ``coupling``, primes the next distal
    section), shown bend b = (g_b + k (s - z)) b_g."""

    name: str
    length_min: float
    length_max: float
    radius: float              # collision radius (spacer radius), m
    tendon_radius: float       # m
    angles: tuple[float, ...]  # rad
    motors: tuple[int, ...]
    bend_max: float            # rad
    capsules: int
    spacers: int
    zero_length: float         # m
    gain_extension: float
    gain_bend: float
    gain_bend_slope: float     # 1/m
    coupling: float = 0.0      # m of length per m of the next distal section's geometric extension

    @property
    def extensible(self) -> bool:
        return self.length_max > self.length_min


@dataclass(frozen=True)
class RobotSpec:
    """The robot as the independent check reads it (SI). ``counts_per_m`` carries the count sign."""

    sections: tuple[SectionSpec, ...]
    counts_per_m: tuple[float, ...]     # per motor, signed
    rate_limit: tuple[float, ...]       # counts/s per motor
    shape_model: str                    # "kinematic" or "statics"
    prickles: dict[str, Any]


def _num(table: dict, key: str, where: str, default: float | None = None) -> float:
    v = table.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise IndependentInputError(f"{where}{key}: expected a finite number, got {v!r}")
    return float(v)


def _section(sd: Any, j: int, source: str) -> SectionSpec:
    where = f"{source}: sections[{j}]."
    if not isinstance(sd, dict) or sd.get("name") != NAMES[j]:
        raise IndependentInputError(f"{where}name: expected {NAMES[j]!r}")
    angles, motors = sd.get("tendon_angles_deg"), sd.get("motors")
    if not isinstance(angles, list) or len(angles) != 3 or not isinstance(motors, list) or len(motors) != 3:
        raise IndependentInputError(f"{where}tendon_angles_deg/motors: expected 3 each")
    cal = sd.get("calibration", {})
    lmin, lmax = _num(sd, "length_min_mm", where) * MM, _num(sd, "length_max_mm", where) * MM
    return SectionSpec(
        name=NAMES[j], length_min=lmin, length_max=lmax,
        radius=_num(sd, "spacer_diameter_mm", where) / 2 * MM,
        tendon_radius=_num(sd, "tendon_radius_mm", where) * MM,
        angles=tuple(_num({"a": a}, "a", f"{where}tendon_angles_deg.") * DEG for a in angles),
        motors=tuple(int(m) for m in motors), bend_max=_num(sd, "bend_max_deg", where) * DEG,
        capsules=int(_num(sd, "capsules", where)), spacers=int(_num(sd, "spacer_count", where)),
        zero_length=_num(cal, "zero_length_mm", where + "calibration.", lmin / MM) * MM,
        gain_extension=_num(cal, "extension_gain", where + "calibration.", 1.0),
        gain_bend=_num(cal, "bending_gain", where + "calibration.", 1.0),
        gain_bend_slope=_num(cal, "bending_gain_per_mm", where + "calibration.", 0.0) / MM,
        coupling=_num(cal, "compression_mm_per_mm", where + "calibration.", 0.0))


def read_robot(doc: dict, source: str) -> RobotSpec:
    """The robot from its document (mm, deg); bad fields raise IndependentInputError."""
    if not isinstance(doc, dict):
        raise IndependentInputError(f"{source}: expected a robot description table")
    secs = doc.get("sections")
    if not isinstance(secs, list) or len(secs) != 3:
        raise IndependentInputError(f"{source}: sections: expected base, middle, tip")
    md = doc.get("motors", {})
    cpm, rate = md.get("counts_per_mm"), md.get("rate_limit_counts_per_s")
    if not isinstance(cpm, list) or len(cpm) != 9 or not isinstance(rate, list) or len(rate) != 9:
        raise IndependentInputError(f"{source}: motors: expected 9 counts_per_mm and 9 rate_limit_counts_per_s")
    sign = md.get("count_sign", 1)
    if sign not in (1, -1):
        raise IndependentInputError(f"{source}: motors.count_sign: expected 1 or -1, got {sign!r}")
    counts = tuple(sign * _num({"c": c}, "c", f"{source}: motors.counts_per_mm.") / MM for c in cpm)
    return RobotSpec(sections=tuple(_section(sd, j, source) for j, sd in enumerate(secs)), counts_per_m=counts,
                     rate_limit=tuple(_num({"r": r}, "r", f"{source}: motors.rate_limit.") for r in rate),
                     shape_model=str(doc.get("statics", {}).get("model", "kinematic")),
                     prickles=dict(doc.get("prickles", {})))


def read_robot_toml(path: str | Path) -> RobotSpec:
    """The robot from a description TOML file."""
    try:
        return read_robot(tomllib.loads(Path(path).read_text()), str(path))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise IndependentInputError(f"{path}: cannot read the robot description ({exc})") from None
