"""The plan report: one self-contained HTML page (``report.html``) that works offline.

The page holds a status banner, a summary, the metrics table, attachment and contact
information, an interactive 3-D view of the scene and of the robot moving over time, and the
PNG plots embedded as base64. The 3-D view is drawn by the vendored plotly.js gl3d bundle
(``vendor/plotly-gl3d.min.js``, inlined: nothing is fetched from the network) from a JSON
figure made here without the Python plotly package: the scene merged into one mesh trace per
colour, one trace per animated element (backbone, tip trace so far, tip) and the frames as
arrays that a small inline script (``report.js``) shows with play / pause / a time slider.
The default camera frames the robot's workspace out to the nearest scene surface on each axis
(the walls of the cavity the tip works in, drawn translucent); a button shows the whole scene.

Positions in the plan and in the 3-D view are in the world frame (the scene's), metres;
times in seconds. See docs/interfaces.md for the plan fields.
"""

from __future__ import annotations

import base64
import html
import json
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from planner.core.plan_identity import json_safe
from planner.output.atomic import write_text_atomic
from planner.output.plots import (
    FeatureList,
    MeshList,
    contact_knot,
    feature_dicts,
    frame_indices,
    plan_array,
    plan_backbone,
)
from scenes.tessellate import row_groups

MAX_FRAMES = 150
MAX_DISPLAY_TRIANGLES = 50_000
MAX_TRAIL_POINTS = 300
PLOT_DIV_ID = "tendril-3d"
SCENE_COLOR = "lightgrey"
FEATURE_COLOR = "orange"
ROBOT_COLOR = "#b2182b"
TIP_COLOR = "#2166ac"
# plotly scene units (the box's largest side is 1); far enough that a cube-like box keeps its tick labels in the canvas
CAMERA_EYE = {"x": 1.65, "y": 1.65, "z": 1.05}
VIEW_LABELS = {"workspace": "tip workspace", "robot": "whole robot", "scene": "whole scene"}
PLAYBACK_SPEEDUP = 4.0  # a full play lasts the plan's duration / this (frame time clipped to 30-200 ms)
WORKSPACE_MARGIN_M = 0.05  # around the robot's swept points in the default view, at least
WORKSPACE_WALL_M = 0.01  # the default view reaches this far past the nearest scene surface on each axis
MIN_VIEW_FRACTION = 0.35  # every axis of a view spans at least this fraction of its longest (no slivers)
COORD_DIGITS = 5  # positions in the page rounded to 10 µm
_HERE = Path(__file__).resolve().parent
PLOTLY_JS = _HERE / "vendor" / "plotly-gl3d.min.js"
REPORT_JS = _HERE / "report.js"


@cache
def plotly_js() -> str:
    """The vendored plotly.js gl3d bundle (text)."""
    return PLOTLY_JS.read_text(encoding="utf-8")


def plotly_js_version() -> str:
    """The vendored bundle's version, from its header line ``plotly.js (gl3d - minified) vX.Y.Z``."""
    m = re.search(r"plotly\.js \(gl3d - minified\) v(\d+\.\d+\.\d+)", plotly_js()[:400])
    if m is None:
        raise RuntimeError(f"{PLOTLY_JS}: no version in the header")
    return m.group(1)


def _xyz(pts: np.ndarray) -> dict[str, list[float]]:
    """Columns x, y, z of points (N, 3), m, rounded for the page."""
    p = np.round(np.asarray(pts, dtype=float).reshape(-1, 3), COORD_DIGITS)
    return {"x": p[:, 0].tolist(), "y": p[:, 1].tolist(), "z": p[:, 2].tolist()}


# ----------------------------------------------------------------------------- meshes
def decimate_vertex_clustering(vertices: np.ndarray, faces: np.ndarray,
                               cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Simplify a triangle mesh by merging vertices on a grid of ``cell`` (same unit as vertices).

    Returns (vertices, faces) with degenerate and duplicate faces removed. Good enough for
    display (not for collision checks).
    """
    keys = np.floor(vertices / cell).astype(np.int64)
    # the grid cells in lexicographic order, as np.unique(keys, axis=0) gives them
    order, start = row_groups(keys)
    inverse = np.empty(len(keys), dtype=np.int64)
    inverse[order] = np.cumsum(start) - 1
    counts = np.diff(np.append(np.nonzero(start)[0], len(keys)))
    new_v = np.zeros((len(counts), 3))
    np.add.at(new_v, inverse, vertices)
    new_v /= counts[:, None]
    f = inverse[faces]
    keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
    f = f[keep]
    if len(f):
        order, start = row_groups(np.sort(f, axis=1))
        f = f[np.sort(order[start])]  # the first of each set of duplicate faces
    return new_v, f


def _area(v: np.ndarray, f: np.ndarray) -> float:
    """Surface area of a triangle mesh (unit of ``v`` squared)."""
    if not len(f):
        return 0.0
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())


def display_meshes(meshes: MeshList | None, max_triangles: int = MAX_DISPLAY_TRIANGLES
                   ) -> list[tuple[str, str, np.ndarray, np.ndarray]]:
    """(id, kind, vertices (N, 3) m, faces (F, 3)) per mesh, decimated when the total exceeds
    ``max_triangles`` (vertex clustering with a grid that grows until the total fits)."""
    out = [(str(i), str(k), np.asarray(m.vertices, dtype=float), np.asarray(m.faces, dtype=np.int64))
           for i, k, m in (meshes or [])]
    total = sum(len(f) for *_, f in out)
    if total <= max_triangles:
        return out
    lo = np.min([v.min(axis=0) for *_, v, _f in out if len(v)], axis=0)
    hi = np.max([v.max(axis=0) for *_, v, _f in out if len(v)], axis=0)
    area = sum(_area(v, f) for *_, v, f in out)
    cell = max(math.sqrt(2.0 * area / max_triangles), 1e-6 * float(np.max(hi - lo)))
    for _ in range(40):
        dec = [(i, k, *decimate_vertex_clustering(v, f, cell)) for i, k, v, f in out]
        if sum(len(f) for *_, f in dec) <= max_triangles:
            return dec
        cell *= 1.4
    return dec


def _cylinder(p0: np.ndarray, p1: np.ndarray, radius: float, sections: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """Closed cylinder from ``p0`` to ``p1`` (m) of ``radius`` (m): (vertices (2s+2, 3), faces)."""
    axis = (p1 - p0) / np.linalg.norm(p1 - p0)
    u = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    w = np.cross(axis, u)
    a = np.linspace(0.0, 2 * np.pi, sections, endpoint=False)
    ring = radius * (np.cos(a)[:, None] * u + np.sin(a)[:, None] * w)
    v = np.vstack([p0 + ring, p1 + ring, p0, p1])
    s = np.arange(sections)
    n = (s + 1) % sections
    side = np.vstack([np.column_stack([s, n, s + sections]), np.column_stack([n, n + sections, s + sections])])
    caps = np.vstack([np.column_stack([np.full(sections, 2 * sections), n, s]),
                      np.column_stack([np.full(sections, 2 * sections + 1), s + sections, n + sections])])
    return v, np.vstack([side, caps])


def _merged_mesh(parts: Sequence[tuple[str, np.ndarray, np.ndarray]], name: str, color: str,
                 opacity: float) -> dict[str, Any]:
    """One plotly mesh3d trace (dict) of several meshes (name, vertices m, faces); hovering a
    vertex names its mesh."""
    offsets = np.cumsum([0] + [len(v) for _, v, _f in parts])
    v = np.concatenate([p[1] for p in parts])
    f = np.concatenate([p[2] + o for p, o in zip(parts, offsets, strict=False)]).astype(np.int64)
    text = [n for n, pv, _f in parts for _ in range(len(pv))]
    return {"type": "mesh3d", **_xyz(v), "i": f[:, 0].tolist(), "j": f[:, 1].tolist(), "k": f[:, 2].tolist(),
            "color": color, "opacity": opacity, "flatshading": True, "name": name, "text": text,
            "hovertemplate": "%{text}<extra></extra>", "showlegend": True,
            "lighting": {"ambient": 0.6, "diffuse": 0.6, "specular": 0.1}}


def _near(parts: Sequence[tuple[str, np.ndarray, np.ndarray]], box: dict[str, Any]
          ) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """The triangles of ``parts`` whose bounding box meets the view ``box`` (m), unused vertices kept."""
    lo = np.array([box["x"][0], box["y"][0], box["z"][0]])
    hi = np.array([box["x"][1], box["y"][1], box["z"][1]])
    out = []
    for name, v, f in parts:
        a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
        keep = np.all((np.maximum(np.maximum(a, b), c) >= lo) & (np.minimum(np.minimum(a, b), c) <= hi), axis=1)
        if keep.any():
            out.append((name, v, f[keep]))
    return out


def scene_traces(meshes: MeshList | None, features: list[dict[str, Any]], box: dict[str, Any]
                 ) -> list[dict[str, Any]]:
    """The scene as at most three mesh3d traces: the grey scene objects near the view ``box``
    (full resolution, shown in the default view; none when nothing is near), all of them
    (decimated to :data:`MAX_DISPLAY_TRIANGLES`, hidden until a wider view is chosen) and the orange
    attachable features (meshes named like a feature or of kind feature/attachable, and a
    cylinder per feature without a mesh). Trace ``meta`` says which is which."""
    feature_ids = {str(f["id"]) for f in features}
    scene, feats = [], []
    for mid, kind, m in meshes or []:
        v, f = np.asarray(m.vertices, dtype=float), np.asarray(m.faces, dtype=np.int64)
        if len(f):
            is_feature = mid in feature_ids or str(kind).lower() in ("feature", "attachable")
            (feats if is_feature else scene).append((f"{mid} ({kind})", v, f))
    mesh_ids = {str(m[0]) for m in meshes or []}
    for feat in features:
        p0, p1 = np.asarray(feat["p0"], dtype=float), np.asarray(feat["p1"], dtype=float)
        if str(feat["id"]) not in mesh_ids and np.linalg.norm(p1 - p0) >= 1e-9:
            feats.append((f"feature {feat['id']}",
                          *_cylinder(p0, p1, max(float(feat.get("diameter_m", 0.01)) / 2, 1e-4))))
    out = []
    near = _near(scene, box)
    if near:
        out.append({**_merged_mesh(near, "scene", SCENE_COLOR, 0.35), "meta": "scene-near"})
    if scene:
        full = [(n, v, f) for n, _k, v, f in display_meshes([(n, "", _Mesh(v, f)) for n, v, f in scene])]
        out.append({**_merged_mesh(full, "scene", SCENE_COLOR, 0.35), "meta": "scene-all", "visible": False})
    if feats:
        out.append({**_merged_mesh(feats, "attachable features", FEATURE_COLOR, 0.85), "meta": "features"})
    return out


class _Mesh:
    """Vertices and faces with the attribute names of a trimesh (for :func:`display_meshes`)."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray) -> None:
        self.vertices, self.faces = vertices, faces


# ----------------------------------------------------------------------------- figure
def _line(pts: np.ndarray, name: str, line: dict[str, Any], **extra: Any) -> dict[str, Any]:
    return {"type": "scatter3d", "mode": "lines", **_xyz(pts), "name": name, "line": line, **extra}


def _marker(p: np.ndarray, name: str, marker: dict[str, Any], **extra: Any) -> dict[str, Any]:
    return {"type": "scatter3d", "mode": "markers", **_xyz(p), "name": name, "marker": marker, **extra}


def static_traces(plan: Mapping[str, Any], origin: np.ndarray) -> list[dict[str, Any]]:
    """Reference path, whole tip trace, robot base and attachment point (world, m)."""
    tip = plan_array(plan, "tip_m", (3,))
    ref = plan_array(plan, "reference_tip_m", (3,))
    out = []
    if len(ref):
        out.append(_line(ref, "reference tip path", {"color": "grey", "width": 3, "dash": "dash"}))
    if len(tip):
        out.append(_line(tip, "tip trace (all)", {"color": TIP_COLOR, "width": 2}, opacity=0.35))
    # the robot base and the attachment point share one markers trace (per-point colour and
    # size, the tip's circle glyph): each scatter3d markers trace costs the browser ~6 WebGL
    # program links and a glyph triangulation at load
    pts, colors, sizes, hover = [origin], ["black"], [5], ["robot base"]
    att = plan.get("attachment")
    if att and att.get("point_m") is not None:
        pts.append(np.asarray(att["point_m"], dtype=float))
        colors.append(FEATURE_COLOR)
        sizes.append(7)
        hover.append(f"attachment point: {att.get('feature')} / {att.get('prickle')}")
    out.append(_marker(np.vstack(pts), "robot base" if len(pts) == 1 else "robot base, attachment point",
                       {"color": colors, "size": sizes}, hovertext=hover, hoverinfo="text"))
    return out


def animation_spec(plan: Mapping[str, Any], origin: np.ndarray, max_frames: int = MAX_FRAMES
                   ) -> dict[str, Any] | None:
    """The frames as arrays for report.js: ``t`` (s) and ``knots`` per frame, the ``backbone``
    per frame (x, y, z lists, m, starting at the base), the whole ``tip`` (m), the trail
    ``stride`` (knots) and ``frame_ms`` (intended frame time, ms). None without a trajectory."""
    t = plan_array(plan, "t_s", ()).ravel()
    tip = plan_array(plan, "tip_m", (3,))
    bb = plan_backbone(plan)
    K = min(len(t), len(tip), len(bb)) if len(bb) else 0
    if not K:
        return None
    idx = frame_indices(K, max_frames)
    backbone = [_xyz(np.vstack([origin, bb[k]]) if np.linalg.norm(bb[k, 0] - origin) > 1e-6 else bb[k])
                for k in idx]
    frame_ms = int(np.clip(1000 * (t[K - 1] - t[0]) / max(len(idx), 1) / PLAYBACK_SPEEDUP, 30, 200))
    return {"t": np.round(t[idx], 6).tolist(), "knots": idx.tolist(), "backbone": backbone,
            "tip": _xyz(tip[:K]), "stride": max(1, math.ceil(K / MAX_TRAIL_POINTS)), "frame_ms": frame_ms}


def robot_traces(anim: dict[str, Any]) -> list[dict[str, Any]]:
    """The three animated traces at the first frame: backbone, tip trace so far, tip."""
    b, tip = anim["backbone"][0], anim["tip"]
    first = {c: [tip[c][0]] for c in "xyz"}
    return [{"type": "scatter3d", "mode": "lines", **b, "name": "backbone",
             "line": {"color": ROBOT_COLOR, "width": 12}},
            {"type": "scatter3d", "mode": "lines", **first, "name": "tip trace (so far)",
             "line": {"color": TIP_COLOR, "width": 5}},
            {"type": "scatter3d", "mode": "markers", **first, "name": "tip", "marker": {"color": TIP_COLOR, "size": 5}}]


def _box_view(lo: np.ndarray, hi: np.ndarray) -> dict[str, Any]:
    """Axis ranges (m) and the equal-scale aspect ratio of the box [lo, hi], each axis widened
    to at least :data:`MIN_VIEW_FRACTION` of the longest (a sliver has unreadable ticks)."""
    centre, half = (lo + hi) / 2, np.maximum((hi - lo) / 2, 1e-3)
    half = np.maximum(half, MIN_VIEW_FRACTION * half.max())
    ratio = half / half.max()
    r = [[round(float(c - h), 4), round(float(c + h), 4)] for c, h in zip(centre, half, strict=True)]
    return {"x": r[0], "y": r[1], "z": r[2],
            "aspect": {"x": float(ratio[0]), "y": float(ratio[1]), "z": float(ratio[2])}}


def _points(*arrays: Any) -> np.ndarray:
    """The non-empty arrays of points as one (N, 3) array (N may be 0)."""
    return np.concatenate([np.zeros((0, 3))] + [np.asarray(a, dtype=float).reshape(-1, 3)
                                                for a in arrays if np.size(a)])


def axis_hits(parts: Sequence[tuple[str, np.ndarray, np.ndarray]], origin: np.ndarray) -> np.ndarray:
    """(3, 2) distances (m) from ``origin`` to the first triangle of ``parts`` along -x, +x, -y,
    +y, -z, +z (rows x, y, z; columns minus, plus); inf where a ray meets none (Moller-Trumbore)."""
    out = np.full((3, 2), np.inf)
    for _n, v, f in parts:
        a, b, c = v[f[:, 0]] - origin, v[f[:, 1]] - origin, v[f[:, 2]] - origin
        e1, e2 = b - a, c - a
        for ax in range(3):
            for col, sign in enumerate((-1.0, 1.0)):
                d = np.zeros(3)
                d[ax] = sign
                p = np.cross(d, e2)
                det = np.einsum("ij,ij->i", e1, p)
                ok = np.abs(det) > 1e-15
                inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
                s = -a
                u = np.einsum("ij,ij->i", s, p) * inv
                q = np.cross(s, e1)
                w = (q @ d) * inv
                t = np.einsum("ij,ij->i", e2, q) * inv
                hit = ok & (u >= 0) & (w >= 0) & (u + w <= 1) & (t > 0)
                if hit.any():
                    out[ax, col] = min(out[ax, col], float(t[hit].min()))
    return out


def views(plan: Mapping[str, Any], origin: np.ndarray, meshes: MeshList | None,
          features: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """The camera boxes (world, m) of the view buttons: ``workspace``, the default, where the tip
    works (tip trace, reference path and attachment point, with a margin of half their extent,
    at least :data:`WORKSPACE_MARGIN_M`, grown until some of the scene other than the features
    is inside, so the default view shows what the tip works among); ``robot`` (base and every
    backbone shape, margin 5 %); ``scene`` (that and every mesh and feature)."""
    att = plan.get("attachment") or {}
    tipwork = _points(plan_array(plan, "tip_m", (3,)), plan_array(plan, "reference_tip_m", (3,)),
                      np.asarray(att["point_m"] if att.get("point_m") is not None else [], dtype=float))
    robot = _points(origin, tipwork, plan_backbone(plan))
    if not len(tipwork):
        tipwork = robot
    lo, hi = tipwork.min(axis=0), tipwork.max(axis=0)
    margin = max(WORKSPACE_MARGIN_M, 0.5 * float((hi - lo).max()))
    rlo, rhi = robot.min(axis=0), robot.max(axis=0)
    rmargin = max(0.01, 0.05 * float((rhi - rlo).max()))
    rlo, rhi = rlo - rmargin, rhi + rmargin
    every = _points(robot, *(m.vertices for _i, _k, m in meshes or []), *([f["p0"], f["p1"]] for f in features))
    feature_ids = {str(f["id"]) for f in features}
    parts = [(i, np.asarray(m.vertices, dtype=float), np.asarray(m.faces, dtype=np.int64))
             for i, _k, m in meshes or [] if i not in feature_ids and len(m.faces)]
    wlo, whi = lo - margin, hi + margin
    if parts:  # reach out to the nearest surface along each axis (the walls of the cavity the tip works in)
        limit = max(float((rhi - rlo).max()), margin)
        hits = axis_hits(parts, 0.5 * (lo + hi))
        for a in range(3):
            if hits[a, 0] <= limit:
                wlo[a] = min(wlo[a], 0.5 * (lo[a] + hi[a]) - hits[a, 0] - WORKSPACE_WALL_M)
            if hits[a, 1] <= limit:
                whi[a] = max(whi[a], 0.5 * (lo[a] + hi[a]) + hits[a, 1] + WORKSPACE_WALL_M)
    return {"workspace": _box_view(wlo, whi), "robot": _box_view(rlo, rhi),
            "scene": _box_view(np.minimum(every.min(axis=0), rlo), np.maximum(every.max(axis=0), rhi))}


def _layout(view: dict[str, Any]) -> dict[str, Any]:
    axis = {"showspikes": False, "nticks": 6}
    return {
        "scene": {"xaxis": {**axis, "title": {"text": "x (m)"}, "range": view["x"]},
                  "yaxis": {**axis, "title": {"text": "y (m)"}, "range": view["y"]},
                  "zaxis": {**axis, "title": {"text": "z (m)"}, "range": view["z"]},
                  "aspectmode": "manual", "aspectratio": view["aspect"],
                  "camera": {"eye": CAMERA_EYE},
                  "domain": {"x": [0.0, 1.0], "y": [0.0, 1.0]}},
        "height": 640, "margin": {"l": 10, "r": 10, "t": 36, "b": 10},
        "legend": {"x": 0.0, "y": 1.0, "bgcolor": "rgba(255,255,255,0.6)"},
        "title": {"text": "Scene and robot (world frame, m)", "x": 0.5},
        "uirevision": "keep",
    }


def figure_spec(plan: Mapping[str, Any], meshes: MeshList | None = None, features: FeatureList | None = None,
                max_frames: int = MAX_FRAMES) -> dict[str, Any]:
    """What report.js draws: plotly ``data``, ``layout`` and ``config``, the ``animation`` (see
    :func:`animation_spec`; None without a trajectory, else its three traces are the last
    ones, indices ``animation["traces"]``) and the camera ``views`` (world frame, m)."""
    feats = feature_dicts(features)
    origin = np.asarray((plan.get("base_pose") or {}).get("position_m", [0.0, 0.0, 0.0]), dtype=float)
    boxes = views(plan, origin, meshes, feats)
    data = scene_traces(meshes, feats, boxes["workspace"]) + static_traces(plan, origin)
    anim = animation_spec(plan, origin, max_frames)
    if anim is not None:
        anim["traces"] = [len(data), len(data) + 1, len(data) + 2]
        data += robot_traces(anim)
    config = {"displaylogo": False, "responsive": True, "plotGlPixelRatio": 1}
    return {"div": PLOT_DIV_ID, "data": data, "layout": _layout(boxes["workspace"]), "config": config,
            "animation": anim, "views": boxes}


# ----------------------------------------------------------------------------- html
_UNITS = (("_m2", "m²"), ("_per_s", "1/s"), ("_s", "s"), ("_m", "m"), ("_mm", "mm"), ("_rad", "rad"))


def _unit_of(key: str) -> str:
    for suffix, unit in _UNITS:
        if key.endswith(suffix):
            return unit
    return ""


def _fmt(v: Any) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.6g}" if math.isfinite(v) else str(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return str(v)


def _table(rows: Iterable[Sequence[Any]], header: Sequence[str], css: str = "") -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(_fmt(c))}</td>" for c in r) + "</tr>" for r in rows)
    return f'<table class="{css}"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


_CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',Roboto,sans-serif;margin:0 auto;max-width:1200px;
padding:12px 20px;color:#222}
h1{font-size:1.5em;margin:.3em 0} h2{font-size:1.2em;margin-top:1.4em;border-bottom:1px solid #ddd}
.banner{padding:10px 14px;border-radius:6px;font-weight:600;margin:8px 0}
.banner.ok{background:#e6f4ea;border:1px solid #34a853;color:#1e6b34}
.banner.notok{background:#fdecea;border:1px solid #d93025;color:#a50e0e}
table{border-collapse:collapse;margin:6px 0;font-size:.92em}
th,td{border:1px solid #ddd;padding:3px 9px;text-align:left} th{background:#f4f4f4}
td.num{text-align:right;font-variant-numeric:tabular-nums}
.plots{display:flex;flex-wrap:wrap;gap:12px}
figure{margin:0;flex:1 1 520px} figure img{max-width:100%;border:1px solid #eee}
figcaption{font-size:.85em;color:#555}
.small{font-size:.85em;color:#666}
.cols{display:flex;flex-wrap:wrap;gap:24px} .col{flex:0 1 auto}
.controls{display:flex;flex-wrap:wrap;align-items:center;gap:10px;margin:6px 0 0}
.controls input[type=range]{flex:1 1 300px} .controls output{min-width:7em;font-variant-numeric:tabular-nums}
.controls button.active{font-weight:600}
"""


def _summary_rows(plan: Mapping[str, Any]) -> list[tuple[str, Any]]:
    t = plan_array(plan, "t_s", ()).ravel()
    pose = plan.get("base_pose") or {}
    scene = plan.get("scene") or {}
    rows: list[tuple[str, Any]] = [
        ("format", plan.get("format")), ("method", plan.get("method")), ("task", plan.get("task")),
        ("status", plan.get("status")), ("knots K", len(t)),
        ("duration (s)", float(t[-1] - t[0]) if len(t) else None),
        ("base position (m, world)", pose.get("position_m")),
        ("base quaternion [x, y, z, w]", pose.get("quaternion_xyzw")),
        ("entry direction (world)", plan.get("entry_direction")),
    ]
    if scene:
        rows.append(("scene", f"{scene.get('source')} (sha256 {str(scene.get('sha256', ''))[:12]}…)"))
    margin = ((plan.get("details") or {}).get("acceptance") or {}).get("margin")
    if margin:   # the smallest clearance in mm and in prediction errors (docs/margins.md)
        rows.append(("clearance margin", margin))
    return rows


def _json_for_script(obj: Any) -> str:
    """JSON safe inside a ``<script>`` element (no ``</``), non-finite numbers as null."""
    return json.dumps(json_safe(obj), separators=(",", ":"), allow_nan=False).replace("</", "<\\/")


def _view_section(spec: Mapping[str, Any]) -> list[str]:
    """The 3-D view: the plot div and the controls under it (the scripts come at the page's end)."""
    anim = spec["animation"]
    n = 0 if anim is None else len(anim["t"])
    controls = ['<div id="tendril-controls" class="controls">']
    if n:
        controls += ['<button type="button" id="tendril-play">▶ Play</button>',
                     '<button type="button" id="tendril-pause">❚❚ Pause</button>',
                     f'<input type="range" id="tendril-slider" min="0" max="{n - 1}" value="0" step="1" '
                     'aria-label="time">',
                     f'<output id="tendril-time">t = {anim["t"][0]:.2f} s</output>']
    active = ' class="active"'
    buttons = " ".join(f'<button type="button" id="tendril-view-{key}"{active if key == "workspace" else ""}>'
                       f"{label}</button>" for key, label in VIEW_LABELS.items())
    controls += [f'<span class="views">view: {buttons}</span></div>']
    return ["<h2>3-D view</h2>",
            f'<p class="small">World frame, metres. {n} animation frames; press ▶ Play or drag the time slider. '
            "Grey: scene; orange: attachable features; red: backbone; blue: tip trace. "
            f"Drawn with plotly.js {plotly_js_version()} (gl3d bundle, MIT licence).</p>",
            f'<div id="tendril-3d-wrap" data-frames="{n}"><div id="{PLOT_DIV_ID}" class="plot3d"></div>',
            *controls, "</div>"]


def _scripts(spec: Mapping[str, Any]) -> list[str]:
    """The figure JSON, the inlined plotly.js bundle and report.js."""
    return [f'<script type="application/json" id="tendril-spec">{_json_for_script(spec)}</script>',
            f"<script>{plotly_js()}</script>", f"<script>{REPORT_JS.read_text(encoding='utf-8')}</script>"]


def _attachment_section(plan: Mapping[str, Any]) -> list[str]:
    """Attachment table, contact events (first 100) and the contact knot."""
    att = plan.get("attachment")
    parts = ['<div class="col"><h2>Attachment</h2>']
    if att:
        parts.append(_table([(k, v) for k, v in att.items()], ("item", "value"), "attachment"))
    else:
        parts.append('<p class="attachment">No attachment.</p>')
    events = plan.get("contact_events") or []
    if events:
        shown = events[:100]
        parts.append(_table([(e.get("t_s"), e.get("feature"), e.get("prickle"),
                              None if e.get("distance_m") is None else float(e["distance_m"]) * 1e3)
                             for e in shown], ("t (s)", "feature", "prickle", "distance (mm)"), "contacts"))
        if len(events) > len(shown):
            parts.append(f'<p class="small">… {len(events) - len(shown)} more contact events.</p>')
    k = contact_knot(plan, plan_array(plan, "t_s", ()).ravel())
    if k is not None:
        parts.append(f'<p class="small">First contact / engage knot: {k}.</p>')
    parts.append("</div>")
    return parts


def _png_section(png_paths: Sequence[Path | str]) -> list[str]:
    if not png_paths:
        return []
    parts = ['<h2>Plots</h2><div class="plots">']
    for p in map(Path, png_paths):
        data = base64.b64encode(p.read_bytes()).decode("ascii")
        parts.append(f'<figure><img alt="{html.escape(p.stem)}" src="data:image/png;base64,{data}">'
                     f"<figcaption>{html.escape(p.name)}</figcaption></figure>")
    return [*parts, "</div>"]


def render_html(plan: Mapping[str, Any], meshes: MeshList | None = None, features: FeatureList | None = None,
                png_paths: Sequence[Path | str] = ()) -> str:
    """The report page as one HTML string (everything inlined; see :func:`write_report`)."""
    status = str(plan.get("status", "failed"))
    ok = status == "ok"
    message = plan.get("message") or ("plan is feasible" if ok else "(no message)")
    title = f"Tendril plan — {plan.get('method', '?')} / {plan.get('task', '?')}"
    spec = figure_spec(plan, meshes, features)
    n_frames = 0 if spec["animation"] is None else len(spec["animation"]["t"])
    parts = [f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
             f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
             f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>",
             f"<h1>{html.escape(title)}</h1>",
             f'<div id="status-banner" class="banner {"ok" if ok else "notok"}" data-status="{html.escape(status)}">'
             f"Status: {html.escape(status.upper())} — {html.escape(str(message))}</div>",
             *_view_section(spec),
             '<div class="cols"><div class="col"><h2>Summary</h2>',
             _table(_summary_rows(plan), ("item", "value"), "summary"),
             '</div><div class="col"><h2>Metrics</h2>',
             _table([(k, v, _unit_of(k)) for k, v in (plan.get("metrics") or {}).items()],
                    ("metric", "value", "unit"), "metrics"), "</div>",
             *_attachment_section(plan), "</div>", *_png_section(png_paths)]
    meta = {"frames": n_frames, "status": status, "knots": len(plan_array(plan, "t_s", ()).ravel()),
            "plotly_js": plotly_js_version()}
    parts.append(f'<script type="application/json" id="tendril-meta">{json.dumps(meta)}</script>')
    parts += [*_scripts(spec), "</body></html>\n"]
    return "".join(parts)


def write_report(plan: dict, out_path: Path, meshes: MeshList | None = None,
                 features: FeatureList | None = None, png_paths: Sequence[Path | str] = ()) -> Path:
    """Write the self-contained, offline ``report.html`` for ``plan`` at ``out_path`` atomically.

    ``meshes``: (id, kind, world-frame trimesh) triples (m); ``features``: attachable features
    ``{id, p0, p1, diameter_m}`` (world, m); ``png_paths``: PNGs to embed (base64). The page is
    written to a temporary file in the same folder and moved into place with ``os.replace``.
    """
    out_path = Path(out_path)
    text = render_html(plan, meshes, features, png_paths)
    write_text_atomic(out_path, text)
    return out_path
