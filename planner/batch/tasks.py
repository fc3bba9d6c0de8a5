"""What a batch runs (docs/batch.md): ``--scenes`` and ``--sweep`` parsing, the tasks and
their stable ids, and the results-table columns (SI units)."""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from planner.core.errors import PlanInputError
from planner.options import (
    BY_NAME,
    OPTIONS,
    check_request,
    check_values,
    deprecated_names,
    find_option,
    optimal_options,
    parse_value,
    request_fields,
)

if TYPE_CHECKING:
    from planner.heuristic.sequence import HeuristicOptions

BATCH_FORMAT = "tendril-batch/1"
RESULTS_NAME, SPEC_NAME, LOCK_NAME, PLANS_NAME = "results.csv", "batch.json", ".batch.lock", "plans"
BATCH_FILES = frozenset({RESULTS_NAME, SPEC_NAME, LOCK_NAME, PLANS_NAME, "summary.json", "summary.png",
                         "sweep.png"})

#: plan.json's ``metrics`` keys (interfaces.md), then the optimal circumnutation's tracking errors.
METRIC_COLUMNS = ("solve_time_s", "min_clearance_m", "collision_free", "tip_path_length_m", "mean_squared_jerk",
                  "max_strain_rate_per_s", "attached", "time_to_contact_s", "explored_area_m2")
EXTRA_METRIC_COLUMNS = ("tracking_rms_m", "tracking_max_m")
COLUMNS = ("task_id", "scene", "seed", "method", "task", "options", "status", "message", *METRIC_COLUMNS,
           *EXTRA_METRIC_COLUMNS, "metrics_extra", "attached_feature", "wall_time_s", "worker", "finished_utc")
FLOAT_COLUMNS = frozenset({"solve_time_s", "min_clearance_m", "tip_path_length_m", "mean_squared_jerk",
                           "max_strain_rate_per_s", "time_to_contact_s", "explored_area_m2", *EXTRA_METRIC_COLUMNS,
                           "wall_time_s"})
BOOL_COLUMNS = frozenset({"collision_free", "attached"})
ERROR, NO_FEATURE = "error", "no_feature"
MESSAGE_MAX_CHARS = 2000

#: ``--scenes PRESET:RANGES`` -> one builtin scene spec per seed.
PRESETS = {"iss-rack": "builtin:iss-rack?seed={seed}"}
MAX_SEEDS_PER_RANGE = 100_000
SCENE_EXTENSIONS = (".toml", ".yaml", ".yml", ".urdf", ".stl", ".obj", ".ply", ".glb", ".gltf")

DEFAULT_RETRIES = 2
CONNECT_TIMEOUT_S = 10


# ----------------------------------------------------------------------------- scenes
def parse_scenes(items: Sequence[str]) -> list[str]:
    """``--scenes`` values -> scene specs, in order, duplicates dropped.

    Each item is ``PRESET:RANGES`` (``iss-rack:0-99``, ``iss-rack:0-3,7,10-12``: one
    ``builtin:iss-rack?seed=N`` per seed), a ``builtin:`` spec, a scene file (recorded by
    absolute path), or ``@LIST`` (a text file of such items, one a line, ``#`` comments;
    relative file paths in it are relative to the list). Raises PlanInputError.
    """
    specs: list[str] = []
    for item in items:
        if item.startswith("@"):
            specs += [s for line, base in _list_lines(item) for s in _scene_item(line, base)]
        else:
            specs += _scene_item(item, Path.cwd())
    if not specs:
        raise PlanInputError("--scenes: expected at least one scene (iss-rack:A-B, builtin:iss-rack?seed=N or files)")
    return list(dict.fromkeys(specs))


def _list_lines(item: str) -> list[tuple[str, Path]]:
    path = Path(item[1:]).expanduser()
    try:
        text = path.read_text()
    except OSError as exc:
        raise PlanInputError(f"--scenes {item}: cannot read the scene list ({exc.strerror}); expected @FILE "
                             "naming a text file of scenes, one a line") from None
    lines = [ln.split("#", 1)[0].strip() for ln in text.splitlines()]
    return [(ln, path.resolve().parent) for ln in lines if ln]


def _scene_item(item: str, base: Path) -> list[str]:
    item = item.strip()
    if not item:
        raise PlanInputError("--scenes: empty scene; expected iss-rack:A-B, builtin:iss-rack?seed=N or a file")
    if item.startswith("builtin:"):
        _check_builtin(item)
        return [item]
    m = re.fullmatch(r"([A-Za-z][A-Za-z0-9_-]*):(.*)", item)
    if m and not (base / item).exists():
        preset, ranges = m.groups()
        if preset not in PRESETS:
            raise PlanInputError(f"--scenes {item!r}: unknown preset {preset!r}; expected "
                                 f"{' or '.join(PRESETS)}:A-B[,C,...] (rack seeds), builtin:... or scene files")
        return [PRESETS[preset].format(seed=s) for s in parse_seed_ranges(ranges, item)]
    return [_scene_file(item, base)]


def parse_seed_ranges(text: str, item: str = "") -> list[int]:
    """``"0-3,7,10-12"`` -> [0, 1, 2, 3, 7, 10, 11, 12] (non-negative integers, inclusive ranges)."""
    where = f"--scenes {item or text!r}"
    seeds: list[int] = []
    for part in text.split(","):
        m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not m:
            raise PlanInputError(f"{where}: bad seed range {part.strip()!r}; expected non-negative integers "
                                 "A or A-B separated by commas, e.g. iss-rack:0-3,7,10-12")
        a = int(m.group(1))
        b = int(m.group(2)) if m.group(2) is not None else a
        if b < a:
            raise PlanInputError(f"{where}: seed range {a}-{b} runs backwards; expected A-B with A <= B")
        if b - a >= MAX_SEEDS_PER_RANGE:
            raise PlanInputError(f"{where}: seed range {a}-{b} has more than {MAX_SEEDS_PER_RANGE} seeds")
        seeds += range(a, b + 1)
    return seeds


def _check_builtin(spec: str) -> None:
    from scenes.loaders import load_scene

    load_scene(spec)  # SceneInputError names the field; a builtin rack builds in milliseconds


def _scene_file(item: str, base: Path) -> str:
    path = (base / Path(item).expanduser()).resolve()
    if not path.is_file():
        raise PlanInputError(f"--scenes {item!r}: no such scene file; expected iss-rack:A-B, builtin:iss-rack?seed=N "
                             "or an existing scene file")
    if path.suffix.lower() not in SCENE_EXTENSIONS:
        raise PlanInputError(f"--scenes {item!r}: unknown scene file type {path.suffix or 'none'!r}; expected one "
                             f"of {', '.join(SCENE_EXTENSIONS)}")
    return str(path)


def scene_fingerprint(spec: str) -> str | None:
    """SHA-256 of a scene file's bytes (None for builtin scenes, which their spec defines)."""
    if spec.startswith("builtin:"):
        return None
    return hashlib.sha256(Path(spec).read_bytes()).hexdigest()


# ----------------------------------------------------------------------------- sweeps
@dataclass(frozen=True)
class Sweep:
    """One ``--sweep NAME=v1,v2`` over a plan option: ``name`` as the options column shows
    it (the flag without dashes), ``dest`` the option's name in planner.options, ``values``
    as typed options take them (comma lists as text)."""

    name: str
    dest: str
    values: tuple


def sweepable_names() -> list[str]:
    """The names ``--sweep`` takes (flags without dashes)."""
    return [o.flag[2:] for o in OPTIONS if o.sweepable]


def parse_sweeps(texts: Sequence[str]) -> list[Sweep]:
    """``--sweep`` values (``NAME=v1,v2,...``; ``;`` separates values that contain commas,
    e.g. ``heuristic-sections=tip;middle,tip``) -> sweeps, each value parsed and checked as
    the plan option's own. NAME is an option of ``tendril plan`` (with or without dashes; a
    deprecated spelling is accepted and recorded under the new name)."""
    sweeps: list[Sweep] = []
    for text in texts:
        name, eq, raw = text.partition("=")
        if not eq or not name.strip().lstrip("-"):
            raise PlanInputError(f"--sweep {text!r}: expected NAME=v1,v2,... (e.g. period-s=10,20,40)")
        try:
            opt, _ = find_option(name)
        except KeyError:
            opt = None
        if opt is None or not opt.sweepable:
            raise PlanInputError(f"--sweep {text!r}: {name.strip()!r} is not a sweepable plan option; expected one "
                                 f"of {', '.join(sorted(sweepable_names()))}")
        if any(s.dest == opt.name for s in sweeps):
            raise PlanInputError(f"--sweep {text!r}: {opt.flag[2:]} is swept twice; expected each option once")
        parts = [v.strip() for v in raw.split(";" if ";" in raw else ",")]
        if not raw.strip() or any(not v for v in parts):
            raise PlanInputError(f"--sweep {text!r}: empty value; expected NAME=v1,v2,...")
        label = f"--sweep {text!r}: {opt.flag}"
        values = tuple(dict.fromkeys(_point_value(parse_value(opt, v, label)) for v in parts))
        sweeps.append(Sweep(name=opt.flag[2:], dest=opt.name, values=values))
    return sweeps


def sweep_notes(texts: Sequence[str]) -> list[str]:
    """The deprecation line of each old option spelling among the ``--sweep`` names."""
    return deprecated_names(t.partition("=")[0] for t in texts)


def _point_value(value: Any) -> Any:
    """A parsed option value as a sweep point (and the options column) records it: comma lists as text."""
    return ",".join(value) if isinstance(value, tuple) else value


def sweep_points(sweeps: Sequence[Sweep]) -> list[dict[str, Any]]:
    """Cartesian product of the sweeps as {option name: value} dicts ([{}] without sweeps)."""
    return [dict(zip([s.name for s in sweeps], combo, strict=True))
            for combo in itertools.product(*[s.values for s in sweeps])]


def options_text(point: dict[str, Any]) -> str:
    """The compact JSON of a sweep point, as the ``options`` column holds it."""
    return json.dumps(point, separators=(",", ":"))


# ----------------------------------------------------------------------------- tasks
@dataclass(frozen=True)
class BatchTask:
    """One (scene, method, options) run: everything a worker needs, nothing it must read
    from the driver's disk except a scene file (same absolute path on every machine)."""

    task_id: str
    scene: str
    scene_sha256: str | None
    units: str
    base_pose: str | None
    method: str
    task: str
    seed: int
    dt: float
    feature: str | None
    engage_mm: float
    heuristic: HeuristicOptions
    optimal: Any
    release: bool = False
    safety: Any = None   # planner.core.evaluation.SafetyDistances, m (None: the defaults)
    attachable: str | None = None
    point: dict = field(default_factory=dict)
    robot: dict = field(default_factory=dict, repr=False)
    robot_sha256: str = ""

    @property
    def options(self) -> str:
        return options_text(self.point)


@dataclass(frozen=True)
class RunSettings:
    """How tasks are run (not part of their identity): ``plans_dir`` keeps each plan folder."""

    plans_dir: str | None = None
    report: bool = True
    c_header: bool = False


@dataclass(frozen=True)
class Batch:
    """The tasks of one batch (in submission order) and the spec ``batch.json`` records."""

    tasks: tuple[BatchTask, ...]
    methods: tuple[str, ...]
    task: str
    spec: dict
    notes: tuple[str, ...] = ()


def parse_methods(text: str) -> tuple[str, ...]:
    """``--methods optimal,heuristic`` -> ("optimal", "heuristic")."""
    from planner.methods import METHODS

    methods = tuple(dict.fromkeys(m.strip() for m in text.split(",") if m.strip()))
    bad = [m for m in methods if m not in METHODS]
    if bad or not methods:
        raise PlanInputError(f"--methods: expected a comma-separated list of {', '.join(METHODS)}, "
                             f"got {bad[0] if bad else text!r}")
    return methods


def _method_setup(values: Mapping[str, Any], method: str, robot, model) -> dict[str, Any]:
    """The checked plan inputs one method reads from the (swept) option values."""
    from planner.core.plan_types import PlanRequest  # lazy: the CLI imports this module to parse

    # a worker runs many plans: the expanded NLP's one-off build pays for itself
    fields = request_fields(values, method)
    check_request(PlanRequest(scene=None, robot=robot, **fields), model)
    return {k: fields[k] for k in ("seed", "dt", "feature", "engage_mm", "release", "heuristic", "optimal", "safety")}


def _identity_options(setup: dict[str, Any]) -> dict[str, Any]:
    out = {k: setup[k] for k in ("seed", "dt", "feature", "engage_mm")}
    if setup["release"]:  # only when set, so the ids of tasks without it stay what they were
        out["release"] = True
    opt = setup["optimal"]
    reads_heuristic = opt is None or opt.task.initial_guess == "heuristic"  # the optimal method's initial guess
    out["heuristic"] = dataclasses.asdict(setup["heuristic"]) if reads_heuristic else None
    out["optimal"] = None if opt is None else opt.to_json()
    out["safety"] = setup["safety"].to_json()  # the acceptance's safety distances (every method)
    return out


def task_id(identity: dict[str, Any]) -> str:
    """Stable id of a run: 16 hex digits of the SHA-256 of its canonical JSON identity."""
    blob = json.dumps(identity, sort_keys=True, separators=(",", ":"), default=list).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def build_batch(values: Mapping[str, Any], *, scenes: Sequence[str], methods: str | Sequence[str],
                sweeps: Sequence[str] = ()) -> Batch:
    """Check everything (PlanInputError & co.) and build every task. ``values``: every plan
    option's value (planner.options.resolve); ``scenes``, ``methods`` and ``sweeps`` as
    ``--scenes``, ``--methods`` and ``--sweep`` take them."""
    from tendril_model import TendrilModel, load_robot  # lazy: the CLI imports this module to parse

    values = dict(values)
    check_values(values)
    methods = parse_methods(methods if isinstance(methods, str) else ",".join(methods))
    scenes = parse_scenes(scenes)
    swept = parse_sweeps(sweeps)
    robot = load_robot(values["robot"])
    model = TendrilModel(robot)
    robot_doc, robot_sha = robot.to_json_dict(), robot.sha256()
    points = sweep_points(swept)
    setups = [(point, {m: _point_setup(values, point, swept, m, robot, model) for m in methods}) for point in points]
    prints = {s: scene_fingerprint(s) for s in scenes}
    where = {"units": values["units"], "base_pose": values["base_pose"], "task": values["task"]}
    if values["attachable"]:  # only when set, so the ids of tasks without it stay what they were
        where["attachable"] = values["attachable"]
    tasks = []
    for scene in scenes:
        for point, per_method in setups:
            for method in methods:
                setup = per_method[method]
                identity = {"format": BATCH_FORMAT, "scene": scene, "scene_sha256": prints[scene], **where,
                            "method": method, "sweep": point, "options": _identity_options(setup),
                            "robot_sha256": robot_sha}
                tasks.append(BatchTask(task_id=task_id(identity), scene=scene, scene_sha256=prints[scene],
                                       method=method, point=point, robot=robot_doc, robot_sha256=robot_sha,
                                       **where, **setup))
    spec = _spec(values, scenes, prints, swept, methods, robot, tasks)
    notes = sweep_notes(sweeps) + _unread_sweep_notes(swept, setups, methods)
    return Batch(tasks=tuple(tasks), methods=methods, task=values["task"], spec=spec, notes=tuple(notes))


def _unread_sweep_notes(sweeps: Sequence[Sweep], setups: list, methods: Sequence[str]) -> list[str]:
    """Say which swept options a method does not read: its runs repeat for each value
    (kept, so that every sweep point has a pair)."""
    notes = []
    for m in methods:
        ignored = []
        for s in sweeps:
            groups: dict[str, set[str]] = {}
            for point, per_method in setups:
                rest = options_text({k: v for k, v in point.items() if k != s.name})
                groups.setdefault(rest, set()).add(json.dumps(_identity_options(per_method[m]), sort_keys=True,
                                                              default=list))
            if all(len(g) == 1 for g in groups.values()):
                ignored.append(f"--{s.name}")
        if ignored:
            notes.append(f"the {m} method does not read {', '.join(ignored)}: its runs repeat for each value "
                         "(so that every sweep point is paired)")
    return notes


def _point_setup(values, point, sweeps, method, robot, model) -> dict[str, Any]:
    here = dict(values)
    for s in sweeps:
        here[s.dest] = parse_value(BY_NAME[s.dest], point[s.name])
    try:
        return _matched_setup(here, _method_setup(here, method, robot, model), method, robot)
    except PlanInputError as exc:
        if not point:
            raise
        raise PlanInputError(f"--sweep point {options_text(point)}: {exc}") from None


def _matched_setup(values: Mapping[str, Any], setup: dict[str, Any], method: str, robot) -> dict[str, Any]:
    """``setup`` at the size ``--match`` gives it against the other method's settings of the
    same sweep point (planner.methods.match_options): with ``optimal`` the heuristic's step
    changes, with ``heuristic`` the optimal loop; ``none`` changes nothing."""
    from planner.methods import match_options  # lazy: the CLI imports this module to parse

    rule = values.get("match", "none")
    if (rule, method) not in (("optimal", "heuristic"), ("heuristic", "optimal")):
        return setup
    other = optimal_options(values) if setup["optimal"] is None else setup["optimal"]
    heuristic, optimal, _ = match_options(rule, robot, setup["heuristic"], other, setup["dt"])
    return {**setup, "heuristic": heuristic} if method == "heuristic" else {**setup, "optimal": optimal}


def _json_value(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: list(v) for k, v in value.items()}
    return _point_value(value)


def _spec(values, scenes, prints, sweeps, methods, robot, tasks) -> dict[str, Any]:
    plan_options = {o.name: _json_value(values[o.name]) for o in OPTIONS
                    if o.group != "scene" and o.name not in ("task", "method")}
    ids = "\n".join(sorted(t.task_id for t in tasks)).encode()
    return {"format": BATCH_FORMAT, "task": values["task"], "methods": list(methods), "scenes": scenes,
            "scene_sha256": {s: h for s, h in prints.items() if h is not None},
            "sweeps": {s.name: list(s.values) for s in sweeps}, "units": values["units"],
            "base_pose": values["base_pose"], "robot": {"source": robot.source, "sha256": robot.sha256()},
            "plan_options": plan_options, "n_tasks": len(tasks), "task_ids_sha256": hashlib.sha256(ids).hexdigest()}
