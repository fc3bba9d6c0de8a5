"""The plan options: one schema (names, types, units, defaults, checks) for the command line,
batch sweeps, options files and the Python API, and the builders from option values to a
:class:`~planner.core.plan_types.PlanRequest`.

One name per thing: :attr:`Option.name` is the Python keyword and the key of a values dict
(``amplitude_mm``); its flag is the same with dashes (``--amplitude-mm``); a sweep or an
options file may use either spelling. Values carry the unit their name says (mm, s) as the
user types them; the builders convert to SI. Where a setting comes from is decided in one
place, :func:`resolve`: the command line, then an options file, then the defaults.

From Python, as ``tendril plan`` does it::

    from planner.methods import plan
    from planner.options import plan_request
    res = plan(plan_request(scene="builtin:iss-rack", task="attach", method="optimal", knots=100))

Imports: the standard library only at module level, so that the command line builds its
parser without numpy, CasADi or the mesh libraries (``tendril --help`` stays fast); the
builders import the planner when they are called.
"""

from __future__ import annotations

import math
import tomllib
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from planner.core.errors import PlanInputError

if TYPE_CHECKING:
    from planner.core.plan_types import PlanRequest
    from planner.heuristic.sequence import HeuristicOptions
    from planner.optimal.params import OptimalOptions

METHOD_NAMES = ("optimal", "heuristic")
TASK_NAMES = ("circumnutate", "attach")
#: ``--match``: which method's size the other is set to (docs/metrics.md, "Matched size").
MATCH_RULES = ("optimal", "heuristic", "none")
BOTH = METHOD_NAMES
#: The time step when none is given, s (the heuristic's replay; the optimal plan's engage motion).
DEFAULT_DT_S = 0.1


class DefaultBasePoseWarning(UserWarning):
    """The scene has no base pose of its own and none was given: the robot stands at the default."""


@dataclass(frozen=True)
class Option:
    """One plan option.

    ``parse(value)`` turns text (command line, sweep) or a Python value into the option's
    value and raises ValueError("expected ...") otherwise. ``methods``: which methods read
    it (empty: the request itself). ``kind``: "value", "flag" (``--x``), "switch"
    (``--x/--no-x``) or "append" (repeatable). ``aliases``: deprecated flags, still accepted.
    """

    name: str
    parse: Callable[[Any], Any]
    default: Any
    help: str
    unit: str = ""
    group: str = "plan"
    methods: tuple[str, ...] = BOTH
    kind: str = "value"
    aliases: tuple[str, ...] = ()
    sweepable: bool = True
    default_text: str | None = None
    metavar: str | None = None

    @property
    def shown_as(self) -> str:
        """The value's placeholder in ``--help``: the metavar, else the unit (``MM``), else ``VALUE``."""
        return self.metavar or (self.unit.upper() if self.unit else "VALUE")

    @property
    def flag(self) -> str:
        return "--" + self.name.replace("_", "-")

    def default_help(self) -> str:
        """How ``--help`` shows the default, with its unit: ``default: 30 mm``."""
        if self.default_text is not None:
            return f"default: {self.default_text}"
        if self.kind == "flag":
            return "default: off"
        value = self.default
        shown = ",".join(value) if isinstance(value, tuple) else f"{value:g}" if isinstance(value, float) else value
        return f"default: {shown}" + (f" {self.unit}" if self.unit else "")


# ----------------------------------------------------------------------------- converters
def _integer(lo: int, hi: int | None = None, what: str = "") -> Callable[[Any], int]:
    span = f"{lo} to {hi}" if hi is not None else f"at least {lo}"

    def parse(v: Any) -> int:
        try:
            n = int(v) if isinstance(v, str) or (isinstance(v, int) and not isinstance(v, bool)) else None
        except ValueError:
            n = None
        if n is None or n < lo or (hi is not None and n > hi):
            raise ValueError(f"expected an integer, {span}{what}")
        return n

    return parse


def _number(unit: str = "", positive: bool = True, allow_none: bool = False) -> Callable[[Any], float | None]:
    sign = "positive" if positive else "non-negative"
    what = f"a {sign} number" + (f" in {unit}" if unit else "")

    def parse(v: Any) -> float | None:
        if v is None and allow_none:
            return None
        try:
            x = float(v) if isinstance(v, (str, int, float)) and not isinstance(v, bool) else math.nan
        except ValueError:
            x = math.nan
        if not math.isfinite(x) or x < 0 or (positive and x == 0):
            raise ValueError(f"expected {what}")
        return x

    return parse


def _choice(*choices: str) -> Callable[[Any], str]:
    def parse(v: Any) -> str:
        if v not in choices:
            raise ValueError(f"expected one of {', '.join(choices)}")
        return v

    return parse


def _names(allowed: tuple[str, ...]) -> Callable[[Any], tuple[str, ...]]:
    """Comma-separated names (or a sequence of them) among ``allowed``, at least one."""
    def parse(v: Any) -> tuple[str, ...]:
        items = v.split(",") if isinstance(v, str) else v
        if not isinstance(items, Iterable):
            raise ValueError(f"expected comma-separated sections among {', '.join(allowed)}")
        names = tuple(s.strip() for s in items if isinstance(s, str) and s.strip())
        bad = [s for s in names if s not in allowed]
        if bad or not names:
            raise ValueError(f"expected comma-separated sections among {', '.join(allowed)}"
                             + (f" ({bad[0]!r} is not one)" if bad else ""))
        return names

    return parse


def _flag(v: Any) -> bool:
    if isinstance(v, bool):
        return v
    if isinstance(v, str) and v.lower() in ("true", "yes", "on", "1", "false", "no", "off", "0"):
        return v.lower() in ("true", "yes", "on", "1")
    raise ValueError("expected true or false")


def _switch(v: Any) -> bool | None:
    return None if v is None else _flag(v)


def _text(v: Any) -> str:
    if not isinstance(v, str) or not v.strip():
        raise ValueError("expected a non-empty text")
    return v.strip()


def _optional_text(v: Any) -> str | None:
    return None if v is None else _text(v)


def _optional_path(v: Any) -> str | None:
    return None if v is None else _text(str(v) if isinstance(v, Path) else v)


def _base_pose(v: Any) -> str | None:
    """``x,y,z[,qx,qy,qz,qw]`` (m; quaternion x y z w), text or numbers -> the text form."""
    if v is None:
        return None
    if isinstance(v, str) and v.strip() == "auto":
        return "auto"
    parts = [p.strip() for p in v.split(",")] if isinstance(v, str) else list(v)
    try:
        nums = [float(p) for p in parts]
    except (TypeError, ValueError):
        nums = []
    if len(nums) not in (3, 7) or not all(math.isfinite(x) for x in nums):
        raise ValueError("expected auto or 3 or 7 finite numbers x,y,z[,qx,qy,qz,qw] (m; quaternion x, y, z, w)")
    return v.strip() if isinstance(v, str) else ",".join(repr(float(x)) for x in nums)


def _orders(v: Any) -> dict[str, tuple[int, ...]]:
    """Repeatable ``SECTION=m,m,m`` (or a dict of them) -> {section: motors}."""
    if isinstance(v, Mapping):
        items = [(str(k), m) for k, m in v.items()]
    else:
        texts = [v] if isinstance(v, str) else list(v or [])
        items = [tuple(t.partition("=")[::2]) for t in texts if isinstance(t, str)]
        if len(items) != len(texts) or any(not m for _, m in items):
            raise ValueError("expected SECTION=m,m,m (e.g. tip=6,7,8)")
    out: dict[str, tuple[int, ...]] = {}
    for name, motors in items:
        try:
            out[name.strip()] = tuple(int(m) for m in (motors.split(",") if isinstance(motors, str) else motors))
        except (TypeError, ValueError):
            raise ValueError("expected SECTION=m,m,m (e.g. tip=6,7,8)") from None
    return out


#: The most knots the optimal planner is allowed: measured on this project's 2-core machine
#: (attach on the built-in rack, 2026-12-22, under load): 800 knots 15 s and 220 MB, 1600 knots
#: 36 s and 345 MB, both converged; 5000 knots ran 4.5 min at 940 MB and failed (issue 22).
MAX_KNOTS = 2000
KNOTS_BOUND_TEXT = (" knots (on a 2-core machine an attach took 36 s at 1600 knots; 5000 ran 4.5 min at 940 MB "
                    "and failed)")

# ----------------------------------------------------------------------------- the schema
_HEURISTIC, _OPTIMAL, _NONE = ("heuristic",), ("optimal",), ()
_SECTIONS_ALL, _SECTIONS_MOVING = ("base", "middle", "tip"), ("middle", "tip")

OPTIONS: tuple[Option, ...] = (
    # where: the scene and the robot (not swept)
    Option("scene", _text, "builtin:iss-rack", "scene file or builtin:iss-rack[?seed=N]", group="scene",
           methods=_NONE, sweepable=False, metavar="SCENE"),
    Option("units", _choice("m", "mm"), "m", "units of a bare mesh scene: m or mm", group="scene", methods=_NONE,
           sweepable=False, metavar="m|mm"),
    Option("base_pose", _base_pose, None, "robot base x,y,z[,qx,qy,qz,qw] in m, quaternion x y z w (x,y,z alone "
           "keeps the scene's orientation); auto: place the robot outside every object, entering toward the "
           "attachable features, else the scene centre; a first number may be negative", group="scene",
           methods=_NONE, sweepable=False,
           default_text="the scene's own, else the world origin with entry direction +z",
           metavar="X,Y,Z[,QX,QY,QZ,QW]"),
    Option("attachable", _optional_text, None, "mark these scene objects attachable, comma-separated ids (bars "
           "of hookable diameter; the reason is given when one is not)", group="scene", methods=_NONE,
           sweepable=False, default_text="the scene's own features", metavar="ID[,ID...]"),
    Option("robot", _optional_path, None, "robot description TOML", group="scene", methods=_NONE,
           sweepable=False, default_text="the built-in robot", metavar="FILE.toml"),
    # what: the request
    Option("task", _choice(*TASK_NAMES), None, "circumnutate or attach", methods=_NONE, sweepable=False,
           default_text="none, required", metavar="TASK"),
    Option("method", _choice(*METHOD_NAMES), "optimal", "optimal or heuristic", methods=_NONE, sweepable=False,
           metavar="METHOD"),
    Option("seed", _integer(0), 0, "seed for the method's random choices", metavar="N"),
    Option("dt", _number("s", allow_none=True), None, "plan time step", unit="s",
           default_text=f"{DEFAULT_DT_S} s for the heuristic; the optimal plan's follows from --knots"),
    Option("feature", _optional_text, None, "attach: id of the attachable feature to go for",
           default_text="the nearest reachable one", metavar="ID"),
    Option("engage_mm", _number("mm"), 10.0, "attach: the engage stroke's limit (it ends where the hooks hold the "
           "bar best)", unit="mm"),
    Option("release", _flag, False, "attach: release the feature after engaging (the plan then ends detached)",
           kind="flag"),
    # the heuristic method (the paper's staircase)
    Option("heuristic_sections", _names(_SECTIONS_ALL), ("tip",), "circumnutating sections, comma-separated "
           "(the paper's Table 3: the tip alone)", group="heuristic", methods=_HEURISTIC, aliases=("--sections",),
           metavar="SECTIONS"),
    Option("step_mm", _number("mm"), 5.1, "step delta (paper: 5.1 mm)", unit="mm", group="heuristic",
           methods=_HEURISTIC),
    Option("heuristic_cycles", _integer(1), 7, "number of 3-step cycles", group="heuristic", methods=_HEURISTIC,
           aliases=("--cycles",), metavar="N"),
    Option("order", _orders, None, "motor order, SECTION=m,m,m (repeatable)", group="heuristic",
           methods=_HEURISTIC, kind="append", sweepable=False, default_text="each section's motors in order",
           metavar="SECTION=M,M,M"),
    Option("heuristic_direction", _choice("ccw", "cw"), "ccw", "ccw or cw (cw reverses the motor order)",
           group="heuristic", methods=_HEURISTIC, aliases=("--direction",), metavar="ccw|cw"),
    Option("compensate", _flag, False, "apply coupling compensation (paper: off)", group="heuristic",
           methods=_HEURISTIC, kind="flag"),
    Option("variant", _choice("extensible", "literal", "clean"), "extensible", "the heuristic's tendon sequence "
           "(docs/planner.md): extensible (the paper's Table 3 staircase: step k pulls the next motor in turn "
           "to k x step, so the section grows), literal (non-extensible, as printed: pull a, pull b, release a, "
           "...) or clean (non-extensible, each tendon following a cosine of its angle, six rows per cycle)",
           group="heuristic", methods=_HEURISTIC, metavar="VARIANT"),
    # the optimal method (the OCP tracking a circumnutation loop)
    Option("knots", _integer(10, MAX_KNOTS, KNOTS_BOUND_TEXT), 200, "number of knots", group="optimal",
           methods=_OPTIMAL, metavar="N"),
    Option("bend_sections", _names(_SECTIONS_MOVING), ("tip",), "sections that bend to make the loop",
           group="optimal", methods=_OPTIMAL, metavar="SECTIONS"),
    Option("grow_sections", _names(_SECTIONS_MOVING), ("middle", "tip"), "sections that extend", group="optimal",
           methods=_OPTIMAL, metavar="SECTIONS"),
    Option("period_s", _number("s"), 20.0, "circumnutation period", unit="s", group="optimal", methods=_OPTIMAL),
    Option("amplitude_mm", _number("mm"), 30.0, "tip loop radius", unit="mm", group="optimal", methods=_OPTIMAL),
    Option("growth_per_cycle_mm", _number("mm", positive=False), 30.0, "growth per loop", unit="mm",
           group="optimal", methods=_OPTIMAL),
    Option("amplitude_growth_mm", _number("mm", positive=False), 10.0, "widening of the tip loop radius per "
           "loop (the paper's widening circumnutation; bounded by the bend limits)", unit="mm", group="optimal",
           methods=_OPTIMAL),
    Option("loop_cycles", _number(), 2.0, "number of loops the tip sweeps", group="optimal", methods=_OPTIMAL,
           aliases=("--opt-cycles",), metavar="CYCLES"),
    Option("loop_direction", _choice("ccw", "cw"), "ccw", "loop sense, ccw or cw", group="optimal",
           methods=_OPTIMAL, aliases=("--opt-direction",), metavar="ccw|cw"),
    Option("initial_guess", _choice("reference", "straight", "heuristic"), "reference",
           "reference, straight or heuristic (the heuristic's options then shape it)", group="optimal",
           methods=_OPTIMAL, metavar="GUESS"),
    Option("d_safe_mm", _number("mm"), 8.0, "safety distance to the scene: the optimal plan "
           "keeps it, and the acceptance check refuses any plan closer than half of it to an object that is not "
           "attachable", unit="mm"),
    Option("d_safe_attachable_mm", _number("mm"), 2.0, "safety distance to attachable features "
           "(bars, pipes, handrails: the prickles are meant to touch them; below the capture distance, 5 mm, so a "
           "contact is possible); the attach target's too", unit="mm"),
    Option("uncertainty_k", _number(positive=False), 2.0, "clearance in prediction errors: every object that is "
           "not attachable is also kept K x the robot file's calibrated prediction error ([calibration] "
           "prediction_rms_mm, largest axis, in proportion to arc length from the base) at each capsule, by the "
           "plan and the acceptance check; 0 switches it off; no effect without a prediction error "
           "(docs/margins.md)", metavar="K"),
    Option("max_scp_iterations", _integer(1), 12, "collision (SCP) iterations", group="optimal", methods=_OPTIMAL,
           metavar="N"),
    # compare and batch: how the two methods are sized against each other (docs/metrics.md)
    Option("match", _choice(*MATCH_RULES), "optimal", "compare/batch: size the methods alike: optimal (scale "
           "the heuristic's step so its tip sweep equals the optimal loop's radius), heuristic (set the optimal "
           "loop from the heuristic's measured sweep) or none (the settings as given)", group="compare",
           methods=_NONE, sweepable=False, metavar="optimal|heuristic|none"),
    Option("expand", _switch, None, "expand the NLP's objective and constraints to CasADi SX (seconds to build "
           "at 200 knots) or keep them an MX graph (builds in about 0.4 s; its derivatives are assembled knot by "
           "knot, so it solves as fast: docs/ocp.md)", group="optimal",
           methods=_OPTIMAL, kind="switch", default_text="--no-expand"),
    Option("solver", _choice("ipopt", "fatrop"), "ipopt", "NLP solver: ipopt (sparse interior point) or fatrop "
           "(the OCP lifted stage by stage for FATROP's Riccati interior point; its C library is compiled once "
           "per problem and knot count, docs/ocp.md)", group="optimal", methods=_OPTIMAL, metavar="ipopt|fatrop"),
)

#: How the PNG plots are written (``--plots``): in a detached process once the rest of the
#: folder is on disk, drawn before the command returns, or not at all (docs/interfaces.md).
PLOT_MODES = ("background", "wait", "none")

#: Options of the output files rather than of the plan (``tendril plan`` and ``compare``): the
#: same schema, parsed and shown the same way, but no plan option, so neither a sweep, an options
#: file nor batch.json's ``plan_options`` carries them (a plan does not depend on them).
OUTPUT_OPTIONS: tuple[Option, ...] = (
    Option("plots", _choice(*PLOT_MODES), "background", "PNG plots: background (drawn by a detached process "
           "after plan.json, the schedule and report.html are written; plots.done appears beside them when "
           "they are, plots.error if they fail; report.html is then rewritten with them), wait (drawn before "
           "the command returns) or none; --no-report skips them too", group="output",
           methods=_NONE, sweepable=False, metavar="background|wait|none"),
)

BY_NAME: dict[str, Option] = {o.name: o for o in OPTIONS}
_ALIASES: dict[str, Option] = {a[2:].replace("-", "_"): o for o in OPTIONS for a in o.aliases}


def find_option(name: str) -> tuple[Option, str | None]:
    """The option a name means (``amplitude_mm``, ``amplitude-mm`` or ``--amplitude-mm``, or a
    deprecated spelling) and, for a deprecated spelling, the line saying so. KeyError otherwise."""
    key = name.strip().lstrip("-").replace("-", "_")
    if key in BY_NAME:
        return BY_NAME[key], None
    if key in _ALIASES:
        opt = _ALIASES[key]
        return opt, deprecation_note("--" + key.replace("_", "-"), opt)
    raise KeyError(name)


def deprecation_note(spelling: str, opt: Option) -> str:
    """The stderr line for a deprecated spelling (kept for one release)."""
    return f"{spelling} is deprecated and will be removed in the next release; use {opt.flag}"


# ----------------------------------------------------------------------------- values
def _shown(value: Any) -> str:
    return repr(value) if isinstance(value, str) else repr(list(value) if isinstance(value, tuple) else value)


def parse_value(opt: Option, value: Any, label: str | None = None) -> Any:
    """``opt.parse(value)``; bad input -> PlanInputError naming ``label`` (default the flag)."""
    try:
        return opt.parse(value)
    except ValueError as exc:
        raise PlanInputError(f"{label or opt.flag}: {exc}, got {_shown(value)}") from None


def parse_values(given: Mapping[str, Any], labels: Mapping[str, str] | None = None,
                 where: str = "") -> dict[str, Any]:
    """Values by any spelling -> {option name: parsed value}. ``labels`` (name -> text) say how
    an error names an option (default its flag); ``where`` prefixes unknown-name errors."""
    out: dict[str, Any] = {}
    for key, value in given.items():
        try:
            opt, _ = find_option(key)
        except KeyError:
            raise PlanInputError(f"{where}{key!r}: not a plan option; expected one of "
                                 f"{', '.join(o.name for o in OPTIONS)}") from None
        out[opt.name] = parse_value(opt, value, (labels or {}).get(key))
    return out


def deprecated_names(names: Iterable[str]) -> list[str]:
    """The deprecation line of each old spelling among ``names`` (see :func:`find_option`)."""
    notes = []
    for name in names:
        try:
            note = find_option(name)[1]
        except KeyError:
            continue
        if note:
            notes.append(note)
    return list(dict.fromkeys(notes))


def read_options_file(path: str | Path) -> dict[str, Any]:
    """A TOML file of plan options (``knots = 100``, ``bend-sections = "middle,tip"``): the
    parsed values by option name. Errors name the file and the key."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text())
    except OSError as exc:
        raise PlanInputError(f"--options {path}: cannot read the file ({exc.strerror}); expected a TOML "
                             "file of plan options") from None
    except tomllib.TOMLDecodeError as exc:
        raise PlanInputError(f"{path}: not TOML ({exc}); expected `name = value` lines of plan options") from None
    labels = {k: f"{path}: key {k!r}" for k in doc}
    return parse_values(doc, labels, where=f"{path}: key ")


def resolve(command_line: Mapping[str, Any], file: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Every option's value: the command line's, else the options file's, else the default.
    Both layers hold parsed values by option name (:func:`parse_values`, :func:`read_options_file`)."""
    file = file or {}
    return {o.name: command_line.get(o.name, file.get(o.name, o.default)) for o in OPTIONS}


def option_values(**given: Any) -> dict[str, Any]:
    """Every option's value from keyword arguments (any spelling), parsed, defaults filled in."""
    return resolve(parse_values(given))


def check_values(values: Mapping[str, Any]) -> None:
    """Checks across options that need no robot or scene (PlanInputError)."""
    if values["task"] is None:
        raise PlanInputError(f"--task: required; expected one of {', '.join(TASK_NAMES)}")
    if values["feature"] is not None and values["task"] != "attach":
        raise PlanInputError("--feature: only meaningful with --task attach")


# ----------------------------------------------------------------------------- builders
# The builders import the planner inside (numpy, CasADi, meshes): the schema above must stay
# importable by the command line's parser without them.
def heuristic_options(values: Mapping[str, Any]) -> HeuristicOptions:
    """The heuristic method's options from option values (mm, as the paper)."""
    from planner.heuristic.sequence import HeuristicOptions  # lazy: see the comment above

    return HeuristicOptions(sections=tuple(values["heuristic_sections"]), step_mm=values["step_mm"],
                            cycles=values["heuristic_cycles"], orders=dict(values["order"] or {}),
                            direction=values["heuristic_direction"], coupling_compensation=values["compensate"],
                            variant=values["variant"])


def optimal_options(values: Mapping[str, Any], expand_default: bool = False) -> OptimalOptions:
    """The optimal method's options from option values; ``expand_default`` applies when
    ``expand`` is None (neither --expand nor --no-expand)."""
    flat = {"knots": values["knots"], "bend_sections": tuple(values["bend_sections"]),
            "grow_sections": tuple(values["grow_sections"]), "period_s": values["period_s"],
            "amplitude_mm": values["amplitude_mm"], "growth_per_cycle_mm": values["growth_per_cycle_mm"],
            "amplitude_growth_mm": values["amplitude_growth_mm"],
            "cycles": values["loop_cycles"], "direction": values["loop_direction"],
            "initial_guess": values["initial_guess"], "d_safe_mm": values["d_safe_mm"],
            "d_safe_attachable_mm": values["d_safe_attachable_mm"],
            "max_scp_iterations": values["max_scp_iterations"],
            "expand": expand_default if values["expand"] is None else bool(values["expand"]),
            "solver": values["solver"]}
    from planner.optimal.params import optimal_options as build  # lazy: see the comment above

    return build(flat)


def scene_source(spec: str) -> str:
    """A scene spec as plans record it: files by absolute path (so ``verify`` works from anywhere)."""
    return spec if spec.startswith("builtin:") else str(Path(spec).resolve())


def load_plan_scene(scene: str, units: str = "m", base_pose: str | Sequence[float] | None = None,
                    attachable: str | None = None, robot: Any = None):
    """The scene to plan in. Base pose: ``base_pose`` (m, quaternion x y z w; x,y,z alone keeps
    the scene's own orientation; ``"auto"``: :func:`scenes.placement.auto_base_pose` for the
    robot ``robot``: a file, a RobotDescription or None for the built-in one), else the scene's
    own, else the default at the world origin, with a DefaultBasePoseWarning saying so.
    ``attachable``: comma-separated object ids to mark attachable (SceneInputError, naming
    the object, its diameter and the hookable range, when one cannot be)."""
    from scenes.loaders import parse_base_pose  # lazy: see the comment above

    text = parse_value(BY_NAME["base_pose"], base_pose)
    pose = parse_base_pose(text) if text not in (None, "auto") else None
    loaded = _load_sized(scene_source(scene), units, pose)
    if attachable:
        from scenes.features import mark_attachable  # lazy: see the comment above

        mark_attachable(loaded, [i for i in attachable.split(",") if i.strip()], "--attachable", "attachable")
    from scenes.record import scene_record  # lazy: see the comment above

    pose_from = "auto" if text == "auto" else "command-line" if pose is not None else \
        "scene" if loaded.base_pose_given else "default"
    loaded.metadata["record"] = scene_record(
        loaded, units=units, units_from="default" if units == BY_NAME["units"].default else "command-line",
        base_pose_from=pose_from, attachable=[i.strip() for i in (attachable or "").split(",") if i.strip()])
    if text == "auto":
        _place_automatically(loaded, robot)
    elif pose is not None:
        _apply_base_pose(loaded, pose, text)
    elif not loaded.base_pose_given:
        _warn_default_pose(loaded)
    return loaded


def _load_sized(source: str, units: str, pose: Any) -> Any:
    """load_scene, its units warning (a scene of more than 20 m, or of less than 50 mm read as
    millimetres) made an input error: planning in it would fail slowly with a misleading reason."""
    from scenes.errors import SceneInputError, SceneUnitsWarning
    from scenes.loaders import load_scene

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        loaded = load_scene(source, units=units, base_pose=pose)
    for w in caught:
        if issubclass(w.category, SceneUnitsWarning) and "extent" in str(w.message):
            raise SceneInputError(source, "units", f"{str(w.message).split(': ', 1)[1]} (the robot is 1.3 m long: "
                                  "expected a scene between 5 cm and 20 m across)")
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return loaded


def _apply_base_pose(scene: Any, pose: Any, text: str) -> None:
    """``--base-pose``: all seven numbers replace the scene's pose; x,y,z alone moves the base
    and keeps the scene's orientation (identity for a scene without one), said in a warning."""
    from scenes.geometry import Pose

    if len(text.split(",")) == 3 and scene.base_pose_given:
        q = scene.base_pose.quaternion_xyzw
        ez = scene.base_pose.rotation[:, 2]
        warnings.warn(f"--base-pose {text}: position only; the scene's orientation is kept (quaternion "
                      f"{','.join(f'{x:.6g}' for x in q)}, entry direction {','.join(f'{x:.3g}' for x in ez)}); "
                      "give all seven numbers x,y,z,qx,qy,qz,qw to turn it", DefaultBasePoseWarning, stacklevel=3)
        pose = Pose(pose.position_m, q.copy())
    scene.base_pose = pose


def _warn_default_pose(scene: Any) -> None:
    from scenes.model import DEFAULT_BASE_POSE

    p, q = DEFAULT_BASE_POSE.position_m, DEFAULT_BASE_POSE.quaternion_xyzw
    warnings.warn(f"{scene.source}: the scene has no base pose of its own and no --base-pose was given; the "
                  f"robot base is at {','.join(f'{x:g}' for x in p)} m (the world origin), quaternion "
                  f"{','.join(f'{x:g}' for x in q)}, entry direction +z; --base-pose auto places it outside the "
                  "scene, entering toward its bars (or its centre)", DefaultBasePoseWarning, stacklevel=3)


def _place_automatically(scene: Any, robot: Any) -> None:
    """``--base-pose auto`` (m): the placement of :mod:`scenes.placement` for the robot's start
    length and thickness; the scene records ``base_pose_from = "auto"``; a warning says where."""
    from scenes.placement import auto_base_pose
    from tendril_model import load_robot

    secs = (robot if hasattr(robot, "sections") else load_robot(robot)).sections
    placed = auto_base_pose(scene, sum(s.length_min_m for s in secs), max(s.outer_radius_m for s in secs))
    scene.base_pose = placed.pose
    scene.base_pose_given = True
    scene.base_pose_from = "auto"
    warnings.warn(f"{scene.source}: --base-pose auto: robot base at "
                  f"{','.join(f'{x:.4f}' for x in placed.pose.position_m)} m, quaternion "
                  f"{','.join(f'{x:.6f}' for x in placed.pose.quaternion_xyzw)}, entering toward {placed.toward} "
                  f"(entry direction {','.join(f'{x:.3f}' for x in placed.entry)}, robot {placed.clearance_m * 1e3:.0f}"
                  " mm clear of the scene)", DefaultBasePoseWarning, stacklevel=3)


def request_fields(values: Mapping[str, Any], method: str, expand_default: bool = True) -> dict[str, Any]:
    """The PlanRequest fields other than scene, robot and progress, for ``method``."""
    dt = values["dt"] if values["dt"] is not None else DEFAULT_DT_S
    optimal = optimal_options(values, expand_default) if method == "optimal" else None
    return {"task": values["task"], "method": method, "seed": values["seed"], "dt": dt,
            "feature": values["feature"], "engage_mm": values["engage_mm"], "release": bool(values["release"]),
            "heuristic": heuristic_options(values), "optimal": optimal, "safety": safety_distances(values)}


def safety_distances(values: Mapping[str, Any]) -> Any:
    """The request's safety distances (m) from ``d_safe_mm`` and ``d_safe_attachable_mm``."""
    from planner.core.evaluation import SafetyDistances  # lazy: see the comment above

    return SafetyDistances(d_safe_m=values["d_safe_mm"] * 1e-3,
                           d_safe_attachable_m=values["d_safe_attachable_mm"] * 1e-3,
                           uncertainty_k=values["uncertainty_k"])


def check_time_steps(req: PlanRequest) -> None:
    """Refuse (PlanInputError naming the flags) a time step too short for the robot's motor
    rate limits: ``--dt`` where the heuristic reads it, and the optimal circumnutation's knot
    step, duration / (knots - 1) with duration = loop cycles x period. (The attach duration
    follows from the chosen feature: :func:`check_knot_step` applies once it is known.)"""
    from planner.core.schedule import check_knot_step, step_is_too_short, step_needed  # lazy: see the comment above

    rates = list(req.robot.motors.rate_limit_counts_per_s)
    opt = req.optimal
    if (req.method == "heuristic" or (opt is not None and opt.task.initial_guess == "heuristic")) \
            and step_is_too_short(rates, req.dt):
        raise PlanInputError(f"--dt {req.dt:g}: too short for the motor rate limits; expected {step_needed(rates)}")
    if opt is not None and req.task == "circumnutate":
        check_knot_step(rates, opt.task.cycles * opt.task.period_s, opt.problem.knots,
                        f"--loop-cycles {opt.task.cycles:g} x --period-s {opt.task.period_s:g} s")


def check_request(req: PlanRequest, model: Any = None) -> None:
    """Everything about a request that can be refused before planning: the task, the time
    step (against the motor rate limits, :func:`check_time_steps`), the heuristic's sections
    and motor orders (against the robot; ``model``: a TendrilModel of ``req.robot`` to
    reuse), and the feature id (when the scene is loaded)."""
    from planner.core.plan_types import robot_model, validate_request  # lazy: see the comment above
    from planner.heuristic.sequence import heuristic_rows

    validate_request(req)
    check_time_steps(req)
    if req.method == "heuristic" or (req.optimal is not None and req.optimal.task.initial_guess == "heuristic"):
        heuristic_rows(model or robot_model(req.robot), req.heuristic)
    if req.feature is not None and req.scene is not None and req.scene.attachable_features():
        from planner.core.targets import check_feature  # lazy: see the comment above

        check_feature(req.scene, req.feature)


def request_from_values(values: Mapping[str, Any], *, method: str | None = None, scene: Any = None,
                        robot: Any = None, progress: Callable[[str], None] | None = None,
                        expand_default: bool = False) -> PlanRequest:
    """A checked PlanRequest from resolved option values (:func:`resolve`). ``method``
    overrides ``values["method"]``; ``scene``/``robot``: loaded objects that replace the
    ``scene``/``robot`` options."""
    from planner.core.plan_types import PlanRequest  # lazy: see the comment above
    from tendril_model import load_robot

    check_values(values)
    robot = robot if robot is not None else load_robot(values["robot"])
    if scene is None:
        scene = load_plan_scene(values["scene"], values["units"], values["base_pose"], values["attachable"],
                                values["robot"])
    req = PlanRequest(scene=scene, robot=robot, progress=progress,
                      **request_fields(values, method or values["method"], expand_default))
    check_request(req)
    return req


def plan_request(*, progress: Callable[[str], None] | None = None, expand_default: bool = True,
                 **given: Any) -> PlanRequest:
    """What ``tendril plan`` plans, from Python, with the same option names::

        plan_request(scene="builtin:iss-rack", task="attach", method="optimal", amplitude_mm=25)

    ``scene`` and ``robot`` may also be a loaded Scene / RobotDescription. Raises
    PlanInputError (or the scene's / robot's input error) for bad values."""
    objects = {k: given.pop(k) for k in ("scene", "robot") if k in given and not isinstance(given[k], (str, Path))}
    return request_from_values(option_values(**given), progress=progress, expand_default=expand_default, **objects)
