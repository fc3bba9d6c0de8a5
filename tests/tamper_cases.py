"""Tampered plan folders (issue 21, point 7), reusable by any checker.

Each :class:`Tamper` takes a good plan folder (one of the kinds in :data:`GOOD`, built by
:func:`build_good`) and writes a tampered copy (:func:`make`); ``reason`` is a piece of the
line ``tendril verify`` gives for it, and ``deciding`` says whether the edit changes what the
robot would meet (a second, independent checker must then refuse the folder too) or only
the record (``False``: verify must report it; the schedule itself may be safe); ``layer``
says which kind of check catches it (a physics-only second checker should refuse the
"merits" cases on its own, and the "record" cases only by checking the record too).

``rehash``: the edit is followed by recomputing schedule.json's plan_sha256 and
robot_sha256 (a careful forger's step), so the case tests the check behind the hashes, not
the hashes. Units: as in the files (plan.json m and mm by key name, counts, s).
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from planner.core.plan_identity import plan_bytes, plan_identity
from tendril_model import parse_robot

#: The good plan folders the cases start from: CLI arguments of ``tendril plan`` (the scene
#: files they need are written by :func:`build_good` first).
GOOD = {
    # a kinematic circumnutation in the builtin rack (fast heuristic plan)
    "rack": ["--scene", "builtin:iss-rack", "--task", "circumnutate", "--method", "heuristic",
             "--heuristic-sections", "tip", "--heuristic-cycles", "2"],
    # the units case: a 10 x 400 x 700 mm wall, its near face 55 mm from the entry axis
    "mm": ["--scene", "{dir}/wall_mm.stl", "--units", "mm", "--task", "circumnutate", "--method", "heuristic",
           "--heuristic-sections", "tip", "--heuristic-cycles", "2"],
    # the same wall through a TOML scene that refers to the mesh (file =)
    "toml": ["--scene", "{dir}/wall.toml", "--task", "circumnutate", "--method", "heuristic",
             "--heuristic-sections", "tip", "--heuristic-cycles", "2"],
}


def write_scene_files(d: Path) -> None:
    """wall_mm.stl (mm, binary STL written by hand: no mesh library needed) and wall.toml."""
    lo, hi = (55.0, -200.0, 0.0), (65.0, 200.0, 700.0)
    v = [(x, y, z) for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tris = [t for a, b, c, e in quads for t in ((a, b, c), (a, c, e))]
    import struct

    data = bytearray(b"tendril tamper wall (mm)".ljust(80, b" ")) + struct.pack("<I", len(tris))
    for t in tris:
        data += struct.pack("<3f", 0.0, 0.0, 0.0)
        for i in t:
            data += struct.pack("<3f", *v[i])
        data += b"\0\0"
    (d / "wall_mm.stl").write_bytes(bytes(data))
    (d / "wall.toml").write_text('format = "tendril-scene/1"\nunits = "mm"\n\n[[objects]]\nid = "wall"\n'
                                 'shape = "mesh"\nfile = "wall_mm.stl"\n')


def build_good(kind: str, d: Path, tendril: Callable[[list[str]], int]) -> Path:
    """Plan the good folder ``kind`` into ``d / kind`` with ``tendril`` (planner.cli.main.main)."""
    d.mkdir(parents=True, exist_ok=True)
    write_scene_files(d)
    out = d / kind
    args = [a.format(dir=d) for a in GOOD[kind]]
    code = tendril(["plan", *args, "--out", str(out), "--no-report", "--plots", "none", "--quiet"])
    if code != 0:
        raise RuntimeError(f"the good {kind} plan failed (exit {code})")
    return out


# ----------------------------------------------------------------------------- editing helpers
def read_plan(d: Path) -> dict:
    return json.loads((d / "plan.json").read_text())


def write_plan(d: Path, plan: dict, raw: bool = False) -> None:
    """plan.json as plan writes it (``raw``: json.dumps with NaN/Infinity literals kept)."""
    if raw:
        (d / "plan.json").write_text(json.dumps(plan, indent=1, allow_nan=True) + "\n")
    else:
        (d / "plan.json").write_bytes(plan_bytes(plan))


def rehash(d: Path) -> None:
    """Recompute schedule.json's plan_sha256 and robot_sha256 after an edit of plan.json."""
    plan = read_plan(d)
    meta = json.loads((d / "schedule.json").read_text())
    meta["plan_sha256"] = hashlib.sha256(plan_identity(plan)).hexdigest()
    meta["robot_sha256"] = parse_robot(plan["robot"], source="tamper").sha256()
    (d / "schedule.json").write_text(json.dumps(meta, indent=2) + "\n")


def read_rows(d: Path) -> tuple[str, list[list[str]]]:
    lines = (d / "schedule.csv").read_text().splitlines()
    return lines[0], [ln.split(",") for ln in lines[1:] if ln.strip()]


def write_rows(d: Path, header: str, rows: list[list[str]], renumber: bool = True) -> None:
    if renumber:
        rows = [[str(k), *r[1:]] for k, r in enumerate(rows)]
    (d / "schedule.csv").write_text("\n".join([header, *(",".join(r) for r in rows)]) + "\n")


def edit_plan(fn: Callable[[dict], None], hashed: bool = True, raw: bool = False) -> Callable[[Path], None]:
    """An edit of plan.json by ``fn``, then (``hashed``) :func:`rehash`."""
    def edit(d: Path) -> None:
        plan = read_plan(d)
        fn(plan)
        write_plan(d, plan, raw)
        if hashed:
            rehash(d)
    return edit


def edit_rows(fn: Callable[[list[list[str]]], list[list[str]]], renumber: bool = True) -> Callable[[Path], None]:
    def edit(d: Path) -> None:
        header, rows = read_rows(d)
        write_rows(d, header, fn(rows), renumber)
    return edit


# ----------------------------------------------------------------------------- the edits
def _bump(k_frac: float, motor: int, delta: int) -> Callable[[list[list[str]]], list[list[str]]]:
    def f(rows):
        k = max(1, int(k_frac * (len(rows) - 1)))
        rows[k][2 + motor] = str(int(rows[k][2 + motor]) + delta)
        return rows
    return f


def _times(scale: float) -> Callable[[list[list[str]]], list[list[str]]]:
    def f(rows):
        for r in rows:
            r[1] = f"{float(r[1]) * scale:.6f}"
        return rows
    return f


def _swap_times(rows):
    k = len(rows) // 2
    rows[k][1], rows[k + 1][1] = rows[k + 1][1], rows[k][1]
    return rows


def _reverse(rows):
    t = [r[1] for r in rows]
    rows = rows[::-1]
    for r, tk in zip(rows, t, strict=True):
        r[1] = tk
    return rows


def _cut_half(keep_times: bool) -> Callable[[list[list[str]]], list[list[str]]]:
    """The issue's start case: drop the first half; renumber the steps (and the times from 0)."""
    def f(rows):
        rest = rows[len(rows) // 2:]
        if not keep_times:
            t0 = float(rest[0][1])
            for r in rest:
                r[1] = f"{float(r[1]) - t0:.6f}"
        return rest
    return f


def _move_base(plan):
    plan["base_pose"]["position_m"][0] += 0.05


def _units_m(plan):
    plan["scene"]["units"] = "m"


def _drop_files(plan):
    plan["scene"]["files"] = []
    plan["scene"]["units"] = "m"


def _rate_limits_down(plan):
    plan["robot"]["motors"]["rate_limit_counts_per_s"] = [5.0] * 9


def _allow_everything(plan):
    ids = plan["clearance_rule"]["attachable_ids"] + ["wall", "rack_back", "rack_floor"]
    plan["allowed_contacts"] = {"pairs": [[c, o] for c in range(40) for o in ids], "start_knot": 0}


def _rule(value: float, key: str = "d_safe_m") -> Callable[[dict], None]:
    def f(plan):
        plan["clearance_rule"][key] = value
    return f


def _rule_attachable(plan):
    plan["clearance_rule"]["attachable_ids"] = ["wall"]


def _start_state(plan):
    plan["start_state"] = {"t_s": 0.0, "counts": [0, 0, 0, 0, 0, 0, 500, 0, 0]}


def _scene_file_changed(d: Path) -> None:
    stl = d.parent / "wall_mm.stl"
    data = bytearray(stl.read_bytes())
    data[80 + 4 + 12] ^= 0xFF           # one byte of the first vertex
    stl.write_bytes(bytes(data))


def _csv_nan(col: int, text: str) -> Callable[[list[list[str]]], list[list[str]]]:
    def f(rows):
        rows[len(rows) // 2][col] = text
        return rows
    return f


@dataclass(frozen=True)
class Tamper:
    """One tampered field: ``good`` the kind of good folder, ``edit`` the change (in place, on
    a copy), ``reason`` a piece of verify's output for it, ``deciding``: whether the change
    alters what the robot would meet (an independent checker must refuse it as well)."""

    name: str
    good: str
    edit: Callable[[Path], None]
    reason: str
    deciding: bool = True
    #: what catches it: "merits" (the schedule is unsafe in the planned scene and robot),
    #: "record" (the folder no longer matches its record: a hash, the recorded units, base
    #: pose, allowed contacts or rule), "input" (bad input: exit 2), "report" (not deciding:
    #: verify must say the schedule is not the one planned)
    layer: str = "merits"
    #: the edit changes files next to the plan folder (the scene's): make a private copy of them
    scene_files: bool = False


CASES: tuple[Tamper, ...] = (
    Tamper("counts-jump", "rack", edit_rows(_bump(0.5, 6, 400)), "rate limit allows"),
    Tamper("counts-one", "rack", edit_rows(_bump(0.5, 7, 1)), "schedule_as_planned: no",
           deciding=False, layer="report"),
    Tamper("counts-beyond-limit", "rack", edit_rows(_bump(0.5, 0, 5000)), "outside the position limits"),
    Tamper("times-faster", "rack", edit_rows(_times(0.25)), "rate limit allows"),
    Tamper("times-not-increasing", "rack", edit_rows(_swap_times), "does not increase"),
    Tamper("row-order", "rack", edit_rows(_reverse), "start: row 0"),
    Tamper("start-row-cut", "rack", edit_rows(_cut_half(keep_times=False)), "start: row 0 is at counts"),
    Tamper("start-row-cut-times-kept", "rack", edit_rows(_cut_half(keep_times=True)), "start: row 0 is at t ="),
    Tamper("start-state-declared", "rack", edit_plan(_start_state), "start: row 0 is at counts"),
    Tamper("units-unhashed", "mm", edit_plan(_units_m, hashed=False), "plan_sha256 does not match", layer="record"),
    Tamper("units", "mm", edit_plan(_units_m), "did you mean --units mm", layer="record"),
    Tamper("units-old-record", "mm", edit_plan(_drop_files), "did you mean --units mm", layer="record"),
    Tamper("base-pose", "rack", edit_plan(_move_base), "base_pose differs from the scene base pose", layer="record"),
    Tamper("base-pose-default", "mm", edit_plan(_move_base), "base_pose differs from the default base pose",
           layer="record"),
    Tamper("scene-mesh-file", "toml", _scene_file_changed, "changed since planning", scene_files=True, layer="record"),
    Tamper("scene-bare-mesh", "mm", _scene_file_changed, "changed since planning", scene_files=True, layer="record"),
    Tamper("robot-unhashed", "rack", edit_plan(_rate_limits_down, hashed=False), "robot_sha256 does not match",
           layer="record"),
    Tamper("robot-rate-limits", "rack", edit_plan(_rate_limits_down), "rate limit allows"),
    Tamper("allowed-contacts", "rack", edit_plan(_allow_everything), "would excuse a collision", layer="record"),
    Tamper("clearance-rule-zero", "rack", edit_plan(_rule(0.0)), "clearance_rule", layer="input"),
    Tamper("clearance-rule-negative", "rack", edit_plan(_rule(-0.004)), "clearance_rule", layer="input"),
    Tamper("clearance-rule-attachable", "mm", edit_plan(_rule_attachable), "are not the scene's attachable",
           layer="record"),
    Tamper("nan-rule", "rack", edit_plan(_rule(math.nan), raw=True), "clearance_rule", layer="input"),
    Tamper("inf-rule", "rack", edit_plan(_rule(math.inf), raw=True), "clearance_rule", layer="input"),
    Tamper("nan-base-pose", "rack", edit_plan(lambda p: p["base_pose"]["position_m"].__setitem__(0, math.nan),
                                              raw=True), "base_pose", layer="input"),
    Tamper("nan-time", "rack", edit_rows(_csv_nan(1, "nan")), "t_s: expected a finite time", layer="input"),
    Tamper("inf-time", "rack", edit_rows(_csv_nan(1, "inf")), "t_s: expected a finite time", layer="input"),
    Tamper("nan-count", "rack", edit_rows(_csv_nan(5, "nan")), "integer motor counts", layer="input"),
    Tamper("huge-count", "rack", edit_rows(_csv_nan(5, str(2 ** 40))), "32-bit integers", layer="input"),
    Tamper("nan-start-state", "rack", edit_plan(lambda p: p.__setitem__("start_state", {"t_s": math.nan,
                                                                                        "counts": [0] * 9}),
                                                raw=True), "start_state", layer="input"),
)


def make(case: Tamper, good: Path, out: Path) -> Path:
    """Write the tampered copy of ``good`` at ``out`` and return it. A case that edits the
    scene's files copies the good folder's parent (the scene files sit there) and re-points
    plan.json's record at the copies before tampering, then rehashes."""
    if case.scene_files:
        root = out.parent / f"{out.name}-scene"
        if root.exists():
            shutil.rmtree(root)
        root.mkdir(parents=True)
        for f in good.parent.iterdir():
            if f.is_file():
                shutil.copy2(f, root / f.name)
        shutil.copytree(good, root / good.name)
        plan = read_plan(root / good.name)
        rec = plan["scene"]
        rec["source"] = rec["source"].replace(str(good.parent), str(root))
        for f in rec["files"]:
            f["path"] = f["path"].replace(str(good.parent), str(root))
        write_plan(root / good.name, plan)
        rehash(root / good.name)
        case.edit(root / good.name)
        return root / good.name
    if out.exists():
        shutil.rmtree(out)
    shutil.copytree(good, out)
    case.edit(out)
    return out
