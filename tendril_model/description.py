"""Robot description: loading, validation and the built-in default.

The description file is TOML in millimetres and degrees (hardware people think in mm).
Everything in the returned :class:`RobotDescription` is SI: metres, radians, seconds.
The original (validated, mm) mapping is kept as :attr:`RobotDescription.document`, which is
what ``plan.json`` carries under ``robot`` and what ``tendril robot show --json`` prints.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from tendril_model.errors import RobotInputError

SECTION_NAMES = ("base", "middle", "tip")
SECTION_INDEX = {name: j for j, name in enumerate(SECTION_NAMES)}
N_SECTIONS = 3
TENDONS_PER_SECTION = 3
N_MOTORS = 9
MM = 1e-3
DEG = math.pi / 180.0


CALIBRATION_KEYS = ("bending_gain", "extension_gain", "zero_length_mm", "bending_gain_per_mm", "compression_mm_per_mm")
"""The keys of a ``[sections.calibration]`` table (mm where the name says so)."""


@dataclass(frozen=True)
class Calibration:
    """Per-section calibration (docs/model.md §9). Dimensionless gains; lengths in m.

    With s the (effective) section length, the bend the section shows is
    ``b = g_b(s) * b_geometric`` with ``g_b(s) = bending_gain + bending_gain_slope_per_m *
    (s - zero_length_m)``, and its extension from the zero reference is ``extension_gain``
    times the geometric one, plus ``distal_coupling`` times the next distal section's
    geometric extension.
    """

    bending_gain: float
    extension_gain: float
    zero_length_m: float
    bending_gain_slope_per_m: float = 0.0
    # m of this section's length per m of the next distal section's geometric extension (the
    # robot file's ``compression_mm_per_mm``): the distal tendons' tension, which falls as that
    # section extends, loads this section's springs. 0 for the tip (no distal section).
    distal_coupling: float = 0.0

    def bending_gain_at(self, length_m: float) -> float:
        """g_b at section length ``length_m`` (m)."""
        return self.bending_gain + self.bending_gain_slope_per_m * (length_m - self.zero_length_m)

    def vector(self) -> tuple[float, float, float, float]:
        """(extension_gain, bending_gain, bending_gain_slope_per_m, zero_length_m): the order of
        :data:`tendril_model.kinematics.CALIBRATION_FIELDS`."""
        return (self.extension_gain, self.bending_gain, self.bending_gain_slope_per_m, self.zero_length_m)


@dataclass(frozen=True)
class Section:
    """One section of the robot. Lengths in m, angles in rad, in the section's own base frame."""

    name: str
    extensible: bool
    length_min_m: float
    length_max_m: float
    outer_radius_m: float
    spacer_count: int
    tendon_radius_m: float
    tendon_angles_rad: tuple[float, float, float]
    motors: tuple[int, int, int]
    bend_max_rad: float
    capsules: int
    calibration: Calibration


@dataclass(frozen=True)
class Motors:
    """Motor side: counts per mm of tendon pay-out, rate limits in counts/s, count sign."""

    counts_per_mm: tuple[float, ...]
    rate_limit_counts_per_s: tuple[float, ...]
    count_sign: int

    @property
    def counts_per_m(self) -> tuple[float, ...]:
        return tuple(c * 1e3 for c in self.counts_per_mm)


@dataclass(frozen=True)
class Prickles:
    """Attachment hardware. Lengths in m, angles in rad.

    ``design`` is ``"ring"`` (design A: ``hooks`` hooks around one spacer of ``section``)
    or ``"opposed"`` (design B, the paper: one set on the first spacer of the tip section,
    pointing proximally, and one on the last spacer of the middle section, pointing
    distally; they close on a bar between them when the middle extends while the tip
    compresses by the same amount). ``opposed_tip_spacer`` is the tip spacer that carries
    the tip set: the tip's spacer 0 sits on the middle's last spacer (the junction), so its
    first spacer of its own is 1 [ASSUMED].
    """

    design: str
    section: str
    spacer: int
    hooks: int
    hook_angle_offset_rad: float
    hook_bend_rad: float
    collar_radius_m: float
    hook_length_m: float
    capture_distance_m: float
    opposed_tip_spacer: int = 1


@dataclass(frozen=True)
class PredictionError:
    """What a calibration expects its tip predictions to be off by (the ``[calibration]`` table
    ``tendril calibrate`` writes; docs/calibration.md). SI: m.

    ``rms_m``: RMS per axis (x, y, z) of the tip, in the frame the calibration measured in;
    ``kind``: how it was measured, ``"blocked-cv"`` (blocked cross-validation in time, the
    default), ``"held-out"`` or ``"fit"`` (on the fitted rows: optimistic); ``model``: the model
    it belongs to; ``euclidean_rmse_m``: the 3-D RMSE when given; ``robot_model_reproduces_fit``:
    whether this robot file's own model predicts what the calibration fitted (``False`` for a
    recordings calibration, whose slack mechanics the file's kinematics leave out; ``None`` when
    the file does not say); ``robot_model_rms_m``: when it does not, the same kind of error
    measured for this file's own kinematics (``robot_model_prediction_rms_mm``), the model
    plans are made with.
    """

    rms_m: tuple[float, float, float]
    kind: str
    model: str
    euclidean_rmse_m: float | None = None
    robot_model_reproduces_fit: bool | None = None
    robot_model_rms_m: tuple[float, float, float] | None = None

    @property
    def planning_rms_m(self) -> tuple[float, float, float]:
        """The error of the model plans use (m, x y z): the file's own kinematics' when the
        file gives it, else the calibration's (the key: :attr:`planning_key`)."""
        return self.rms_m if self.robot_model_rms_m is None else self.robot_model_rms_m

    @property
    def planning_key(self) -> str:
        """The ``[calibration]`` key :attr:`planning_rms_m` comes from."""
        return "prediction_rms_mm" if self.robot_model_rms_m is None else "robot_model_prediction_rms_mm"


PREDICTION_ERROR_KINDS = ("blocked-cv", "held-out", "fit")
STATICS_MODELS = ("kinematic", "statics")


@dataclass(frozen=True)
class Statics:
    """The statics layer's parameters (docs/statics.md), SI: N, N m^2, N/m.

    ``model`` is ``"kinematic"`` (the commanded lengths fix the shape, as without the table)
    or ``"statics"`` (the shape minimises the potential energy of springs, backbone and
    tendons). Per section (base, middle, tip): ``bending_stiffness_nm2`` (EI of the backbone),
    ``spring_rate_n_per_m`` (the spring stack's rate: one spring's rate / springs in series;
    0 for the base) and ``spring_preload_n`` (the stack's push at the section's minimum
    length). ``tendon_stiffness_n`` is EA: tension = EA * stretch / commanded length.
    """

    model: str
    tendon_stiffness_n: float
    tension_max_n: float
    hinge_width_n: float
    solid_stiffness_n_per_m: float
    base_pretension_n: float
    bending_stiffness_nm2: tuple[float, float, float]
    spring_rate_n_per_m: tuple[float, float, float]
    spring_preload_n: tuple[float, float, float]

    @property
    def enabled(self) -> bool:
        return self.model == "statics"


@dataclass(frozen=True)
class RobotDescription:
    """The validated robot, in SI, plus the mm document it came from."""

    name: str
    sections: tuple[Section, Section, Section]
    motors: Motors
    prickles: Prickles
    strain_rate_max_per_s: float
    document: dict[str, Any] = field(repr=False, compare=False)
    source: str = "builtin:default"
    statics: Statics | None = None   # always set by parse_robot (model "kinematic" without a table)
    prediction_error: PredictionError | None = None   # the [calibration] table, when calibrated

    def to_json_dict(self) -> dict[str, Any]:
        """The description as the JSON object plan.json carries under ``robot`` (units mm)."""
        return copy.deepcopy(self.document)

    def sha256(self) -> str:
        """SHA-256 of the canonical JSON form (sorted keys), stable across file formatting."""
        blob = json.dumps(self.document, sort_keys=True, separators=(",", ":")).encode()
        return hashlib.sha256(blob).hexdigest()

    def section(self, name: str) -> Section:
        for s in self.sections:
            if s.name == name:
                return s
        raise KeyError(name)

    def motor_of_tendon(self) -> tuple[int, ...]:
        """Motor index driving each of the 9 tendons, in section-major tendon order."""
        return tuple(m for s in self.sections for m in s.motors)


# ----------------------------------------------------------------------------------------
# loading


def default_robot_text() -> str:
    """The TOML text of the built-in default robot (with its ASSUMED comments)."""
    return resources.files("tendril_model").joinpath("data/default_robot.toml").read_text()


def load_default_robot() -> RobotDescription:
    """The paper's robot with the design note's assumed values."""
    return parse_robot(tomllib.loads(default_robot_text()), source="builtin:default")


def load_robot(path: str | Path | None) -> RobotDescription:
    """Load and validate a robot description TOML; ``None`` gives the built-in default."""
    if path is None:
        return load_default_robot()
    p = Path(path)
    try:
        text = p.read_text()
    except FileNotFoundError:
        raise RobotInputError(f"{p}: file not found (expected a robot description .toml)") from None
    except OSError as exc:
        raise RobotInputError(f"{p}: cannot read file ({exc.strerror})") from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise RobotInputError(f"{p}: not valid TOML ({exc})") from None
    return parse_robot(doc, source=str(p))


class _Fields:
    """Typed field access that raises one clear line naming the file and the field."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, field_name: str, expected: str, got: Any = None) -> RobotInputError:
        got_txt = "" if got is None else f", got {got!r}"
        return RobotInputError(f"{self.source}: {field_name}: expected {expected}{got_txt}")

    def get(self, table: dict[str, Any], key: str, where: str) -> Any:
        if key not in table:
            raise self.fail(f"{where}{key}", "a value (missing)")
        return table[key]

    def number(self, table: dict[str, Any], key: str, where: str, *, positive: bool = False,
               nonneg: bool = False, default: float | None = None) -> float:
        if key not in table and default is not None:
            return float(default)
        v = self.get(table, key, where)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.fail(f"{where}{key}", "a finite number", v)
        if positive and v <= 0:
            raise self.fail(f"{where}{key}", "a positive number", v)
        if nonneg and v < 0:
            raise self.fail(f"{where}{key}", "a non-negative number", v)
        return float(v)

    def integer(self, table: dict[str, Any], key: str, where: str, *, minimum: int | None = None,
                default: int | None = None) -> int:
        if key not in table and default is not None:
            return default
        v = self.get(table, key, where)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(f"{where}{key}", "an integer", v)
        if minimum is not None and v < minimum:
            raise self.fail(f"{where}{key}", f"an integer >= {minimum}", v)
        return v

    def vector(self, table: dict[str, Any], key: str, where: str, n: int) -> list[float]:
        v = self.get(table, key, where)
        if not isinstance(v, list) or len(v) != n:
            raise self.fail(f"{where}{key}", f"a list of {n} numbers", v)
        for x in v:
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                raise self.fail(f"{where}{key}", f"a list of {n} finite numbers", v)
        return [float(x) for x in v]


def parse_robot(doc: dict[str, Any], source: str = "<robot>") -> RobotDescription:
    """Validate a robot document (mm, deg) and convert it to SI.

    Raises :class:`RobotInputError` with one line naming ``source`` and the field.
    """
    f = _Fields(source)
    if doc.get("format", "tendril-robot/1") != "tendril-robot/1":
        raise f.fail("format", '"tendril-robot/1"', doc.get("format"))
    units = doc.get("units", {})
    if not isinstance(units, dict):
        raise f.fail("units", "a table with length/angle/time")
    for key, allowed in (("length", "mm"), ("angle", "deg"), ("time", "s")):
        if key in units and units[key] != allowed:
            raise f.fail(f"units.{key}", f'"{allowed}" (robot files are written in mm, deg, s)', units[key])
    sections_doc = doc.get("sections")
    if not isinstance(sections_doc, list):
        raise f.fail("sections", "an array of 3 [[sections]] tables (base, middle, tip)")
    names = [s.get("name") if isinstance(s, dict) else None for s in sections_doc]
    for want in SECTION_NAMES:
        if want not in names:
            raise f.fail("sections", f"a section named {want!r} (missing section)", names)
    if len(sections_doc) != N_SECTIONS or names != list(SECTION_NAMES):
        raise f.fail("sections", "exactly the sections base, middle, tip in that order", names)

    sections: list[Section] = []
    used_motors: dict[int, str] = {}
    for j, sd in enumerate(sections_doc):
        w = f"sections[{j}].{sd['name']}."
        lmin = f.number(sd, "length_min_mm", w, positive=True)
        lmax = f.number(sd, "length_max_mm", w, positive=True)
        if lmin > lmax:
            raise f.fail(f"{w}length_min_mm", f"<= length_max_mm ({lmax})", lmin)
        extensible = sd.get("extensible", j > 0)
        if not isinstance(extensible, bool):
            raise f.fail(f"{w}extensible", "true or false", extensible)
        if not extensible and lmin != lmax:
            raise f.fail(f"{w}length_max_mm", f"equal to length_min_mm ({lmin}) for a non-extensible section", lmax)
        spacer_d = f.number(sd, "spacer_diameter_mm", w, positive=True)
        spacer_count = f.integer(sd, "spacer_count", w, minimum=2)
        r_tendon = f.number(sd, "tendon_radius_mm", w, positive=True)
        if r_tendon > spacer_d / 2:
            raise f.fail(f"{w}tendon_radius_mm", f"<= spacer radius ({spacer_d / 2} mm)", r_tendon)
        angles = sd.get("tendon_angles_deg")
        if not isinstance(angles, list) or len(angles) != TENDONS_PER_SECTION:
            raise f.fail(f"{w}tendon_angles_deg", f"{TENDONS_PER_SECTION} tendon angles (wrong tendon count)",
                         angles)
        angles = f.vector(sd, "tendon_angles_deg", w, TENDONS_PER_SECTION)
        motors = sd.get("motors")
        if not isinstance(motors, list) or len(motors) != TENDONS_PER_SECTION:
            raise f.fail(f"{w}motors", f"{TENDONS_PER_SECTION} motor indices (one per tendon)", motors)
        for m in motors:
            if isinstance(m, bool) or not isinstance(m, int) or not 0 <= m < N_MOTORS:
                raise f.fail(f"{w}motors", f"motor indices 0..{N_MOTORS - 1}", motors)
            if m in used_motors:
                raise f.fail(f"{w}motors", f"each motor used once (motor {m} is also used by {used_motors[m]})",
                             motors)
            used_motors[m] = sd["name"]
        bend_max = f.number(sd, "bend_max_deg", w, positive=True)
        capsules = f.integer(sd, "capsules", w, minimum=1)
        cal = sd.get("calibration", {})
        if not isinstance(cal, dict):
            raise f.fail(f"{w}calibration", "a table")
        cw = f"{w}calibration."
        g_b = f.number(cal, "bending_gain", cw, positive=True, default=1.0)
        g_e = f.number(cal, "extension_gain", cw, positive=True, default=1.0)
        z_len = f.number(cal, "zero_length_mm", cw, positive=True, default=lmin)
        if not lmin <= z_len <= lmax:
            raise f.fail(f"{cw}zero_length_mm", f"within [{lmin}, {lmax}] mm", z_len)
        g_b_slope = f.number(cal, "bending_gain_per_mm", cw, default=0.0)
        unknown = sorted(set(cal) - set(CALIBRATION_KEYS))
        if unknown:
            raise f.fail(f"{cw}{unknown[0]}", f"one of {', '.join(CALIBRATION_KEYS)}", cal[unknown[0]])
        coupling = f.number(cal, "compression_mm_per_mm", cw, default=0.0)
        if not -1.0 <= coupling <= 1.0:
            raise f.fail(f"{cw}compression_mm_per_mm", "within [-1, 1] (mm of length per mm of the distal "
                         "section's extension)", coupling)
        g_b_lowest = min(g_b + g_b_slope * (lmin - z_len), g_b + g_b_slope * (lmax - z_len))
        if g_b_lowest <= 0:
            raise f.fail(f"{cw}bending_gain_per_mm", f"a slope that keeps the bending gain positive over "
                         f"[{lmin}, {lmax}] mm (it reaches {g_b_lowest:.4g})", g_b_slope)
        if "spring" in sd:
            sp = sd["spring"]
            if not isinstance(sp, dict):
                raise f.fail(f"{w}spring", "a table")
            f.number(sp, "free_length_mm", f"{w}spring.", positive=True)
            f.number(sp, "rate_n_per_mm", f"{w}spring.", positive=True)
            f.integer(sp, "count", f"{w}spring.", minimum=1)
        for tube in ("tube_od_mm", "tube_id_mm"):
            if tube in sd:
                f.number(sd, tube, w, positive=True)
        sections.append(Section(
            name=sd["name"], extensible=extensible,
            length_min_m=lmin * MM, length_max_m=lmax * MM,
            outer_radius_m=spacer_d / 2 * MM, spacer_count=spacer_count,
            tendon_radius_m=r_tendon * MM,
            tendon_angles_rad=tuple(a * DEG for a in angles),  # type: ignore[arg-type]
            motors=tuple(motors),  # type: ignore[arg-type]
            bend_max_rad=bend_max * DEG, capsules=capsules,
            calibration=Calibration(g_b, g_e, z_len * MM, g_b_slope / MM, coupling),
        ))
        # geometric validity: every tendon length stays positive (R kappa < 1) at max bend,
        # for the geometric shape the tendons see (after the inverse calibration gains)
        s_geom_min = z_len + (lmin - z_len) / g_e
        if r_tendon * bend_max * DEG / g_b_lowest >= s_geom_min:
            raise f.fail(f"{w}bend_max_deg", "small enough that R*bend < length_min (R kappa < 1)", bend_max)
    for j, sec in enumerate(sections):          # the coupling needs a length to change and a distal one to follow
        distal_extends = j + 1 < N_SECTIONS and sections[j + 1].extensible
        if sec.calibration.distal_coupling and not (sec.extensible and distal_extends):
            raise f.fail(f"sections[{j}].{sec.name}.calibration.compression_mm_per_mm", "0 here: only an extensible "
                         "section with an extensible distal section has it", sec.calibration.distal_coupling)

    md = doc.get("motors")
    if not isinstance(md, dict):
        raise f.fail("motors", "a [motors] table with counts_per_mm and rate_limit_counts_per_s")
    cpm = f.vector(md, "counts_per_mm", "motors.", N_MOTORS)
    if any(c <= 0 for c in cpm):
        raise f.fail("motors.counts_per_mm", "positive numbers", cpm)
    rate = f.vector(md, "rate_limit_counts_per_s", "motors.", N_MOTORS)
    if any(r <= 0 for r in rate):
        raise f.fail("motors.rate_limit_counts_per_s", "positive numbers", rate)
    sign = md.get("count_sign", 1)
    if sign not in (1, -1) or isinstance(sign, bool):
        raise f.fail("motors.count_sign", "1 or -1", sign)
    motors = Motors(tuple(cpm), tuple(rate), int(sign))

    ld = doc.get("limits", {})
    if not isinstance(ld, dict):
        raise f.fail("limits", "a table")
    strain_max = f.number(ld, "strain_rate_max_per_s", "limits.", positive=True, default=0.05)

    pd = doc.get("prickles", {})
    if not isinstance(pd, dict):
        raise f.fail("prickles", "a table")
    design = pd.get("design", "ring")
    if design not in ("ring", "opposed"):
        raise f.fail("prickles.design", '"ring" or "opposed"', design)
    psec = pd.get("section", "tip")
    if psec not in ("middle", "tip"):
        raise f.fail("prickles.section", '"middle" or "tip"', psec)
    pspacer = f.integer(pd, "spacer", "prickles.", default=-1)
    n_sp = sections[SECTION_NAMES.index(psec)].spacer_count
    if not -n_sp <= pspacer < n_sp:
        raise f.fail("prickles.spacer", f"a spacer index in [{-n_sp}, {n_sp - 1}]", pspacer)
    n_tip = sections[SECTION_NAMES.index("tip")].spacer_count
    tip_spacer = f.integer(pd, "opposed_tip_spacer", "prickles.", default=1)
    if not 1 <= tip_spacer < n_tip:
        raise f.fail("prickles.opposed_tip_spacer", f"a tip spacer index in [1, {n_tip - 1}] (0 is the junction)",
                     tip_spacer)
    prickles = Prickles(
        design=design, section=psec, spacer=pspacer, opposed_tip_spacer=tip_spacer,
        hooks=f.integer(pd, "hooks", "prickles.", minimum=1, default=4),
        hook_angle_offset_rad=f.number(pd, "hook_angle_offset_deg", "prickles.", default=45.0) * DEG,
        hook_bend_rad=f.number(pd, "hook_bend_deg", "prickles.", positive=True, default=90.0) * DEG,
        collar_radius_m=f.number(pd, "collar_radius_mm", "prickles.", positive=True, default=8.0) * MM,
        hook_length_m=f.number(pd, "hook_length_mm", "prickles.", positive=True, default=4.0) * MM,
        capture_distance_m=f.number(pd, "capture_distance_mm", "prickles.", positive=True, default=5.0) * MM,
    )
    name = doc.get("name", "robot")
    if not isinstance(name, str):
        raise f.fail("name", "a string", name)
    document = copy.deepcopy(doc)
    document.setdefault("format", "tendril-robot/1")
    document["units"] = {"length": "mm", "angle": "deg", "time": "s"}
    statics = parse_statics(doc, sections_doc, f)
    return RobotDescription(name=name, sections=tuple(sections), motors=motors,  # type: ignore[arg-type]
                            prickles=prickles, strain_rate_max_per_s=strain_max,
                            document=document, source=source, statics=statics,
                            prediction_error=parse_prediction_error(doc, f))


def parse_prediction_error(doc: dict[str, Any], f: _Fields) -> PredictionError | None:
    """The ``[calibration]`` table's expected prediction error (file units mm), in SI; ``None``
    without the table. Other keys of the table (the fitted parameters) are informational."""
    cal = doc.get("calibration")
    if cal is None:
        return None
    if not isinstance(cal, dict):
        raise f.fail("calibration", "a table")
    rms = f.vector(cal, "prediction_rms_mm", "calibration.", 3)
    if any(not (math.isfinite(v) and v >= 0) for v in rms):
        raise f.fail("calibration.prediction_rms_mm", "3 non-negative numbers (mm, x y z)", rms)
    kind = cal.get("prediction_error_kind", "blocked-cv")
    if kind not in PREDICTION_ERROR_KINDS:
        raise f.fail("calibration.prediction_error_kind", " or ".join(f'"{k}"' for k in PREDICTION_ERROR_KINDS), kind)
    model = cal.get("model", "kinematic")
    if not isinstance(model, str):
        raise f.fail("calibration.model", "a string", model)
    eu = cal.get("prediction_euclidean_rmse_mm")
    if eu is not None:
        eu = f.number(cal, "prediction_euclidean_rmse_mm", "calibration.", nonneg=True) * MM
    same = cal.get("robot_model_reproduces_fit")
    if same is not None and not isinstance(same, bool):
        raise f.fail("calibration.robot_model_reproduces_fit", "true or false", same)
    own = None
    if "robot_model_prediction_rms_mm" in cal:
        own = f.vector(cal, "robot_model_prediction_rms_mm", "calibration.", 3)
        if any(not (math.isfinite(v) and v >= 0) for v in own):
            raise f.fail("calibration.robot_model_prediction_rms_mm", "3 non-negative numbers (mm, x y z)", own)
        if same is not False:
            raise f.fail("calibration.robot_model_prediction_rms_mm", "only with robot_model_reproduces_fit = false "
                         "(otherwise prediction_rms_mm is this file's own error)", own)
        own = tuple(v * MM for v in own)
    return PredictionError(tuple(v * MM for v in rms), kind, model, eu, same, own)  # type: ignore[arg-type]


# Defaults of the [statics] table, file units (mm, N). All ASSUMED (docs/statics.md): the paper
# gives the spring rates and free lengths (Table 2) and nothing else.
STATICS_DEFAULTS: dict[str, Any] = {
    "model": "kinematic", "tendon_stiffness_n": 2000.0, "tension_max_n": 40.0, "hinge_width_n": 1e-3,
    "solid_stiffness_n_per_mm": 5.0, "base_pretension_n": 1.0,
}
BENDING_STIFFNESS_DEFAULT_N_MM2 = {"base": 1.7e5, "middle": 2.4e4, "tip": 1.1e3}


def _section_statics(sd: dict[str, Any], sub: Any, f: _Fields) -> tuple[float, float, float]:
    """(EI in N m^2, spring stack rate in N/m, push at the minimum length in N) of one section.

    The stack: ``spring_count`` springs of [sections.spring] in series (rate / count), free
    length count * free length; its push at the minimum length defaults to rate * (stack free
    length - minimum length), or 0 when the stack is shorter. No [sections.spring]: no spring.
    """
    name = sd["name"]
    if not isinstance(sub, dict):
        raise f.fail(f"statics.{name}", "a table")
    w = f"statics.{name}."
    ei = f.number(sub, "bending_stiffness_n_mm2", w, positive=True, default=BENDING_STIFFNESS_DEFAULT_N_MM2[name])
    sp = sd.get("spring")
    if not isinstance(sp, dict):
        if any(k in sub for k in ("spring_count", "spring_preload_n")):
            raise f.fail(f"statics.{name}", f"no spring keys (section {name} has no [sections.spring] table)",
                         sorted(sub))
        return ei * MM**2, 0.0, 0.0
    count = f.number(sub, "spring_count", w, positive=True, default=sp["count"])
    rate = sp["rate_n_per_mm"] / count
    push = f.number(sub, "spring_preload_n", w, nonneg=True,
                    default=max(rate * (count * sp["free_length_mm"] - sd["length_min_mm"]), 0.0))
    return ei * MM**2, rate / MM, push


def parse_statics(doc: dict[str, Any], sections_doc: list[dict[str, Any]], f: _Fields) -> Statics:
    """The [statics] table (file units: mm, N; see docs/statics.md), in SI.

    Absent: model "kinematic" with the defaults. Per-section sub-tables [statics.base],
    [statics.middle], [statics.tip] may set ``bending_stiffness_n_mm2``, ``spring_count``
    (springs in series, a number: it may be fitted), ``spring_preload_n``; the spring rate
    comes from [sections.spring] (the paper's one-spring rate) divided by the count.
    """
    st = doc.get("statics", {})
    if not isinstance(st, dict):
        raise f.fail("statics", "a table")
    unknown = sorted(set(st) - set(STATICS_DEFAULTS) - set(SECTION_NAMES))
    if unknown:
        raise f.fail("statics", f"only the keys {', '.join([*STATICS_DEFAULTS, *SECTION_NAMES])}", unknown)
    for name in SECTION_NAMES:
        sub = st.get(name, {})
        extra = sorted(set(sub) - {"bending_stiffness_n_mm2", "spring_count", "spring_preload_n"}) \
            if isinstance(sub, dict) else []
        if extra:
            raise f.fail(f"statics.{name}", "only bending_stiffness_n_mm2, spring_count, spring_preload_n", extra)
    model = st.get("model", STATICS_DEFAULTS["model"])
    if model not in STATICS_MODELS:
        raise f.fail("statics.model", '"kinematic" or "statics"', model)
    num = {k: f.number(st, k, "statics.", positive=True, default=v)
           for k, v in STATICS_DEFAULTS.items() if k not in ("model", "base_pretension_n")}
    pretension = f.number(st, "base_pretension_n", "statics.", nonneg=True,
                          default=STATICS_DEFAULTS["base_pretension_n"])
    per_section = [_section_statics(sd, st.get(sd["name"], {}), f) for sd in sections_doc]
    ei, rate, preload = (tuple(v) for v in zip(*per_section, strict=True))
    return Statics(model=model, tendon_stiffness_n=num["tendon_stiffness_n"], tension_max_n=num["tension_max_n"],
                   hinge_width_n=num["hinge_width_n"], solid_stiffness_n_per_m=num["solid_stiffness_n_per_mm"] / MM,
                   base_pretension_n=pretension, bending_stiffness_nm2=tuple(ei),  # type: ignore[arg-type]
                   spring_rate_n_per_m=tuple(rate), spring_preload_n=tuple(preload))  # type: ignore[arg-type]


def _fmt(v: Any) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


#: Key suffix -> unit, longest first (``counts_per_mm`` is counts/mm, not mm).
_UNITS = (("counts_per_mm", "counts/mm"), ("_counts_per_s", "counts/s"), ("_n_per_mm", "N/mm"),
          ("_n_mm2", "N mm^2"), ("_per_mm", "1/mm"), ("_per_s", "1/s"), ("_mm", "mm"), ("_deg", "deg"),
          ("_n", "N"), ("_s", "s"))


def _unit_of(key: str) -> str:
    """The unit a key's name says (its suffix), or "" for a count, flag or name."""
    for suffix, unit in _UNITS:
        if key.endswith(suffix):
            return unit
    return ""


def describe_robot(robot: RobotDescription) -> str:
    """Human-readable listing of every value with its unit (for ``tendril robot show``); the
    values the robot file marks ASSUMED (:mod:`tendril_model.assumed`) say so, with the note."""
    from tendril_model.assumed import assumed_values  # tomlkit: only when a listing is asked for

    marks = assumed_values(robot)
    lines = [f"robot {robot.name}  (source: {robot.source}, sha256 {robot.sha256()[:12]})"]
    lines.append("  values marked ASSUMED are not from the paper; check them against your robot" if marks is not None
                 else "  (which values are ASSUMED is unknown: the robot file with its comments is not at hand)")
    _describe_table(robot.document, [], "", marks or {}, lines)
    return "\n".join(lines)


def _describe_table(table: dict[str, Any], path: list[str], indent: str, marks: dict[str, str],
                    lines: list[str]) -> None:
    for k, v in table.items():
        if k == "sections" and not path:
            for s in v:
                lines.append(f"section {s['name']}:")
                _describe_table({kk: vv for kk, vv in s.items() if kk != "name"}, ["sections", s["name"]],
                                indent + "  ", marks, lines)
        elif isinstance(v, dict):
            lines.append(f"{indent}{k}:")
            _describe_table(v, [*path, k], indent + "  ", marks, lines)
        else:
            unit = _unit_of(k) if path and path[0] != "units" else ""
            note = marks.get(".".join([*path, k]))
            lines.append(f"{indent}{k} = {_fmt(v)}" + (f" {unit}" if unit else "") + (f"  [{note}]" if note else ""))
