"""Writing the plan folder (interfaces.md): plan.json, schedule.csv/json, report, plots.

The folder is assembled in a temporary sibling directory and renamed into place, so a
failed run leaves nothing half-written (with ``plots="background"`` the PNGs follow from a
detached writer, planner/output/plot_writer.py, each written atomically), and an existing
folder is replaced only when it is a plan folder (it holds plan.json and nothing but
plan-folder files); anything else is refused rather than overwritten. A plan that is not
``ok`` gets plan.json, the report and the plots (so it can be inspected) but never a schedule.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from planner.core.errors import PlanInputError
from planner.core.evaluation import ClearanceRule, capsule_sigma_m
from planner.core.plan_identity import json_safe, plan_bytes, plan_identity  # noqa: F401 (re-exported)
from planner.core.plan_types import PlanResult
from planner.core.schedule import (
    HeaderCheck,
    c_header_text,
    csv_text,
    metadata,
    scene_files_sha256,
    schedule_json_text,
)
from planner.output.atomic import check_output_path, folder_mode
from planner.output.plot_files import PLOTS_DONE, PLOTS_ERROR, PNG_FILES, WRITER_PREFIX
from scenes.record import scene_record
from tendril_model import Actuation

PLAN_FORMAT = "tendril-plan/1"
DISPLAY_SECTIONS = 12  # segments of tessellated primitives in the report and plots
PLAN_FILES = {"plan.json", "schedule.csv", "schedule.json", "report.html", "schedule.h", PLOTS_DONE, PLOTS_ERROR}
PLOT_MODES = ("background", "wait", "none")


def _round(x, digits: int = 9):
    """Round floats in nested lists for stable, compact JSON."""
    return np.round(np.asarray(x, dtype=float), digits).tolist()


def plan_json(res: PlanResult) -> dict:
    """The plan.json object (units in key names; world frame = the scene's). A statics robot's
    plan also has ``tension_n`` (K, 9, N, tendon order): the tensions holding the planned shapes."""
    req = res.request
    scene = req.scene
    Q = res.Q
    section_q = Q.reshape(len(Q), 3, 3).copy()
    section_q[:, :, 0] *= 1e3
    pose = scene.base_pose
    plan = {
        "format": PLAN_FORMAT,
        "method": req.method,
        "task": req.task,
        "status": res.status,
        "message": res.message,
        "seed": req.seed,
        "robot": req.robot.to_json_dict(),
        "scene": scene_json(scene),
        "base_pose": {"position_m": _round(pose.position_m), "quaternion_xyzw": _round(pose.quaternion_xyzw)},
        "entry_direction": _round(res.rw.entry_direction),
        "t_s": _round(res.t, 6),
        "tendon_length_mm": _round(res.lengths * 1e3, 6),
        "section_q": _round(section_q, 9),
        "tip_m": _round(res.tip),
        "backbone_m": _round(res.backbone, 6),
        "clearance_m": _round(res.clearance.distance, 6),
        "clearance_object": res.clearance.object_id,
        "reference_tip_m": None if res.reference_tip is None else _round(res.reference_tip),
        "metrics": res.metrics,
        "attachment": res.attachment,
        "allowed_contacts": {"pairs": [[int(c), o] for c, o in res.allowed.pairs], "start_knot": res.allowed.start},
        # the safety distance of each object the acceptance check held the plan to (verify reuses it)
        "clearance_rule": ClearanceRule.for_acceptance(req.safety, scene.attachable_features(), req.robot).to_json(),
        "contact_events": [e.to_json() for e in res.contacts[:200]],
        "options": res.extra.get("options", {}),
        "details": {k: v for k, v in res.extra.items() if k not in ("options", "rows_mm", "timing", "start_state")},
        # wall-clock seconds of each step (start-up, scene load, method, acceptance, plots,
        # report); left out of plan_sha256 like every wall-clock figure
        "timing": dict(res.extra.get("timing", {})),
    }
    rule = ClearanceRule.for_acceptance(req.safety, scene.attachable_features(), req.robot)
    if rule.prediction_rms_m > 0.0:  # the k-sigma rule as acceptance applies it at each knot's nearest pair
        plan["clearance_required_m"] = _round(knot_requirement(res, rule), 6)
    if "start_state" in res.extra:  # declared (statics robots): where the schedule starts
        plan["start_state"] = res.extra["start_state"]
    if res.tension_n is not None:   # absent for a kinematic robot: its plan.json is as before
        plan["tension_n"] = _round(res.tension_n, 6)
    return plan


def knot_requirement(res: PlanResult, rule: ClearanceRule) -> np.ndarray:
    """(K,) the clearance (m) the acceptance rule requires of each knot's nearest pair (its
    object and capsule, ``res.clearance``): the k-sigma part at that capsule included."""
    sig = capsule_sigma_m(res.rw.model, res.Q, rule)
    cap = np.clip(res.clearance.capsule, 0, sig.shape[1] - 1)
    sig_k = sig[np.arange(len(cap)), cap]
    return np.array([float(rule.required_at(o, s)) if o is not None else np.nan
                     for o, s in zip(res.clearance.object_id, sig_k, strict=True)])


def plan_header_check(res: PlanResult, plan: dict, plan_data: bytes, csv: bytes, out: Path) -> HeaderCheck:
    """The check a schedule.h written with the plan folder records: the plan's own acceptance
    (the same check ``tendril verify`` runs) against the planned scene and base pose, over
    the bytes of plan.json and schedule.csv as written."""
    robot = res.request.robot
    files = plan["scene"].get("files", [])
    rule = ClearanceRule.from_json(plan["clearance_rule"])
    lo, hi = Actuation(res.rw.model).position_limits()
    hashed = (("plan.json", str(out / "plan.json"), hashlib.sha256(plan_data).hexdigest()),
              ("schedule.csv", str(out / "schedule.csv"), hashlib.sha256(csv).hexdigest()),
              ("robot", f"{out / 'plan.json'}:robot", robot.sha256()),
              *((f"scene {f['role']}", f["path"], f["sha256"]) for f in files))
    return HeaderCheck(hashed[0][2], hashed[1][2], robot.sha256(), scene_files_sha256(files, plan["scene"]["source"]),
                       hashed, rule.words(), f"the planned scene {plan['scene']['source']} (the plan's acceptance)",
                       True, tuple(int(v) for v in lo), tuple(int(v) for v in hi))


def scene_json(scene) -> dict:
    """plan.json's ``scene``: the load record (scenes/record.py) of a scene loaded by
    ``planner.options.load_plan_scene``; for a scene built or placed in Python, the same
    record with what is known (metres, the files the loader read) and ``base_pose_from =
    "auto"``: the caller set it, so verify holds the plan to plan.json's pose alone."""
    rec = (scene.metadata or {}).get("record")
    if rec is None:
        units = (scene.metadata or {}).get("units_in", "m")      # a bare mesh's units as loaded
        rec = scene_record(scene, units=units, units_from="default" if units == "m" else "command-line",
                           base_pose_from="auto")
    return dict(rec)


def outputs_record(report: bool, plots: str) -> dict:
    """plan.json's ``outputs``: the report, and the PNG plots with their state when plan.json
    was written (``written``; ``pending``: the background writer draws them, ``plots.done``
    appears when it has, ``plots.error`` if it failed; ``none``). Left out of plan_sha256
    (planner.core.plan_identity.OUTPUT_KEYS)."""
    files = list(PNG_FILES) if plots != "none" else []
    state = {"wait": "written", "background": "pending", "none": "none"}[plots]
    rec: dict = {"mode": plots, "state": state, "files": files}
    if plots == "background":
        rec.update(done_marker=PLOTS_DONE, error_file=PLOTS_ERROR)
    elif plots == "wait":
        rec.update(done_marker=PLOTS_DONE)
    return {"report": "report.html" if report else None, "plots": rec}


def check_out_dir(out: Path) -> None:
    """Refuse (PlanInputError naming --out) a plan folder that cannot be written: a file, a
    folder holding anything but a previous plan, or a location where nothing can be written
    (:func:`planner.output.atomic.check_output_path`). Creates nothing."""
    if out.exists() and not out.is_dir():
        raise PlanInputError(f"--out {out}: expected a folder, found a file")
    if out.is_dir():
        entries = {p.name for p in out.iterdir()}
        ours = {n for n in entries if n in PLAN_FILES or n.endswith(".png") or n.startswith(WRITER_PREFIX)
                or (n.startswith(".") and n.endswith(".tmp"))}  # a background writer's files
        if entries and ("plan.json" not in entries or entries - ours):
            raise PlanInputError(f"--out {out}: folder exists and is not a plan folder; expected a new or empty "
                                 "folder (nothing was changed)")
    check_output_path(out, "--out", folder=True)


_check_out_dir = check_out_dir  # old private name, kept until its last caller is gone


def write_plan_folder(res: PlanResult, out: Path, *, c_header: bool = False, report: bool = True,
                      plots: str = "wait") -> Path:
    """Write the plan folder atomically; returns the folder path. ``report``: report.html and
    the PNGs (False: neither). ``plots``: ``wait`` (drawn before this returns), ``background``
    (drawn by a detached writer started once the folder is in place; see
    planner/output/plot_writer.py) or ``none``."""
    if plots not in PLOT_MODES:
        raise ValueError(f"plots: expected one of {', '.join(PLOT_MODES)}, got {plots!r}")
    plots = plots if report else "none"
    out = Path(out)
    check_out_dir(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PlanInputError(f"--out {out}: cannot create the folder ({exc.strerror})") from None
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    token = None
    try:
        plan = plan_json(res)
        plan["outputs"] = outputs_record(report, plots)
        pictures = picture_inputs(res) if report else None      # the report's and the PNGs' scene
        if report:
            plan["timing"].update(write_visuals(plan, res, tmp, pngs=plots == "wait", pictures=pictures))
        if plots == "wait":  # the same marker as the background writer's: the PNGs are there
            _write_done(tmp, plan["timing"])
        if plots == "background":
            from planner.output import plot_writer

            token = plot_writer.new_token()
            plot_writer.write_job(tmp / plot_writer.job_name(token), *pictures)
        data = plan_bytes(plan)
        (tmp / "plan.json").write_bytes(data)
        if res.ok and res.schedule is not None:
            csv = csv_text(res.schedule).encode()
            (tmp / "schedule.csv").write_bytes(csv)
            meta = metadata(res.request.robot, plan_identity(plan), res.schedule_tension_n, schedule_bytes=csv)
            (tmp / "schedule.json").write_text(schedule_json_text(meta))
            if c_header:
                check = plan_header_check(res, plan, data, csv, out)
                (tmp / "schedule.h").write_text(c_header_text(res.schedule, res.request.robot, check=check))
        os.chmod(tmp, folder_mode())  # mkdtemp makes it 0700; a plan folder is the user's like any other
        if out.exists():
            trash = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
            os.replace(out, trash / out.name)
            os.replace(tmp, out)
            shutil.rmtree(trash, ignore_errors=True)
        else:
            os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if token is not None:
        from planner.output import plot_writer

        plot_writer.start(out, token)
    return out


def _write_done(folder: Path, timing: dict) -> None:
    """``plots.done`` of a ``--plots wait`` folder, as the background writer writes it (s)."""
    from planner.output.plot_writer import DONE_FORMAT

    done = {"format": DONE_FORMAT, "files": [n for n in PNG_FILES if (folder / n).exists()], "report": "report.html",
            "timing": {"plots_s": timing.get("plots_s"), "report_s": timing.get("report_s")}}
    (folder / PLOTS_DONE).write_text(json.dumps(done, indent=1) + "\n")


def picture_inputs(res: PlanResult) -> tuple[list, list[dict]]:
    """The scene's picture meshes (primitives tessellated in :data:`DISPLAY_SECTIONS` segments,
    without trimesh; world frame, m) and the attachable features as dicts (world, m)."""
    from scenes.model import picture_meshes

    scene = res.request.scene
    features = [{"id": f.id, "p0": f.p0.tolist(), "p1": f.p1.tolist(), "diameter_m": f.diameter_m}
                for f in scene.attachable_features()]
    return picture_meshes(scene, sections=DISPLAY_SECTIONS), features


def write_visuals(plan: dict, res: PlanResult, folder: Path, pngs: bool = True,
                  pictures: tuple[list, list[dict]] | None = None) -> dict[str, float]:
    """PNG plots (unless ``pngs`` is False) and report.html into ``folder``; returns their wall
    times (s) as ``plots_s`` and ``report_s``. The scene is drawn with primitives tessellated in
    :data:`DISPLAY_SECTIONS` segments (enough for pictures; collision checks use their own);
    ``pictures``: ``picture_inputs(res)`` if the caller has it already."""
    from planner.output.report import write_report

    meshes, features = pictures if pictures is not None else picture_inputs(res)
    t0 = time.perf_counter()
    paths = []
    if pngs:
        from planner.output.plot_writer import draw_pngs

        paths = draw_pngs(plan, folder, meshes, features)
    t1 = time.perf_counter()
    write_report(plan, folder / "report.html", meshes=meshes, features=features, png_paths=paths)
    times = {"plots_s": t1 - t0} if pngs else {}
    return {**times, "report_s": time.perf_counter() - t1}
