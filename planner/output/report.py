"""The plan report: one self-contained HTML page (``report.html``) that works offline.

The page holds a status banner, a summary, the metrics table, attachment and contact
information, an interactive 3-D view (plotly, with the full plotly.js inlined: nothing is
fetched from the network) of the scene and of the robot moving over time (play / pause
buttons and a time slider driven by plotly frames), and the PNG plots embedded as base64.

Positions in the plan and in the 3-D view are in the world frame (the scene's), metres;
times in seconds. See ../shared/spec/interfaces.md for the plan fields.
"""

from __future__ import annotations

import base64
import html
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import plotly.graph_objects as go
import trimesh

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

MAX_FRAMES = 150
MAX_DISPLAY_TRIANGLES = 50_000
MAX_TRAIL_POINTS = 300
PLOT_DIV_ID = "tendril-3d"
SCENE_COLOR = "lightgrey"
FEATURE_COLOR = "orange"
ROBOT_COLOR = "#b2182b"
TIP_COLOR = "#2166ac"


# ----------------------------------------------------------------------------- meshes
def decimate_vertex_clustering(vertices: np.ndarray, faces: np.ndarray,
                               cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Simplify a triangle mesh by merging vertices on a grid of ``cell`` (same unit as vertices).

    Returns (vertices, faces) with degenerate and duplicate faces removed. Good enough for
    display (not for collision checks).
    """
    keys = np.floor(vertices / cell).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    new_v = np.zeros((len(counts), 3))
    np.add.at(new_v, inverse, vertices)
    new_v /= counts[:, None]
    f = inverse[faces]
    keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
    f = f[keep]
    if len(f):
        _, first = np.unique(np.sort(f, axis=1), axis=0, return_index=True)
        f = f[np.sort(first)]
    return new_v, f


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
    area = sum(float(trimesh.Trimesh(v, f, process=False).area) for *_, v, f in out)
    cell = max(math.sqrt(2.0 * area / max_triangles), 1e-6 * float(np.max(hi - lo)))
    for _ in range(40):
        dec = [(i, k, *decimate_vertex_clustering(v, f, cell)) for i, k, v, f in out]
        if sum(len(f) for *_, f in dec) <= max_triangles:
            return dec
        cell *= 1.4
    return dec


def _mesh_trace(name: str, v: np.ndarray, f: np.ndarray, color: str, opacity: float,
                legendgroup: str, showlegend: bool) -> go.Mesh3d:
    return go.Mesh3d(x=v[:, 0], y=v[:, 1], z=v[:, 2], i=f[:, 0], j=f[:, 1], k=f[:, 2],
                     color=color, opacity=opacity, flatshading=True, name=name, hoverinfo="name",
                     legendgroup=legendgroup, showlegend=showlegend,
                     lighting={"ambient": 0.6, "diffuse": 0.6, "specular": 0.1})


# ----------------------------------------------------------------------------- figure
def _trail(tip: np.ndarray, k: int, stride: int) -> np.ndarray:
    idx = np.arange(0, k + 1, stride)
    if not len(idx) or idx[-1] != k:
        idx = np.append(idx, k)
    return tip[idx]


def build_figure(plan: Mapping[str, Any], meshes: MeshList | None = None,
                 features: FeatureList | None = None, max_frames: int = MAX_FRAMES) -> go.Figure:
    """The interactive 3-D figure (world frame, m): scene, features, reference path, tip trace,
    and an animated backbone with play / pause and a time slider (at most ``max_frames`` frames)."""
    t = plan_array(plan, "t_s", ()).ravel()
    tip = plan_array(plan, "tip_m", (3,))
    ref = plan_array(plan, "reference_tip_m", (3,))
    bb = plan_backbone(plan)
    features = feature_dicts(features)
    origin = np.asarray((plan.get("base_pose") or {}).get("position_m", [0.0, 0.0, 0.0]), dtype=float)
    feature_ids = {str(f["id"]) for f in features or []}

    fig = go.Figure()
    shown: set[str] = set()
    for mid, kind, v, f in display_meshes(meshes):
        is_feature = mid in feature_ids or kind.lower() in ("feature", "attachable")
        group = "features" if is_feature else "scene"
        fig.add_trace(_mesh_trace(f"{mid} ({kind})", v, f, FEATURE_COLOR if is_feature else SCENE_COLOR,
                                  0.85 if is_feature else 0.35, group, group not in shown))
        shown.add(group)
    mesh_ids = {m[0] for m in meshes or []}
    for feat in features or []:
        fid = str(feat["id"])
        p0, p1 = np.asarray(feat["p0"], dtype=float), np.asarray(feat["p1"], dtype=float)
        if fid in mesh_ids or np.linalg.norm(p1 - p0) < 1e-9:
            continue
        cyl = trimesh.creation.cylinder(radius=max(float(feat.get("diameter_m", 0.01)) / 2, 1e-4),
                                        segment=np.array([p0, p1]), sections=16)
        fig.add_trace(_mesh_trace(f"feature {fid}", np.asarray(cyl.vertices), np.asarray(cyl.faces),
                                  FEATURE_COLOR, 0.85, "features", "features" not in shown))
        shown.add("features")
    if len(ref):
        fig.add_trace(go.Scatter3d(x=ref[:, 0], y=ref[:, 1], z=ref[:, 2], mode="lines",
                                   name="reference tip path",
                                   line={"color": "grey", "width": 3, "dash": "dash"}))
    if len(tip):
        fig.add_trace(go.Scatter3d(x=tip[:, 0], y=tip[:, 1], z=tip[:, 2], mode="lines",
                                   name="tip trace (all)", line={"color": TIP_COLOR, "width": 2},
                                   opacity=0.35))
    fig.add_trace(go.Scatter3d(x=[origin[0]], y=[origin[1]], z=[origin[2]], mode="markers", name="robot base",
                               marker={"color": "black", "size": 5, "symbol": "square"}))
    att = plan.get("attachment")
    if att and att.get("point_m") is not None:
        p = np.asarray(att["point_m"], dtype=float)
        fig.add_trace(go.Scatter3d(x=[p[0]], y=[p[1]], z=[p[2]], mode="markers", name="attachment point",
                                   marker={"color": FEATURE_COLOR, "size": 7, "symbol": "diamond",
                                           "line": {"color": "black", "width": 1}},
                                   hovertext=f"{att.get('feature')} / {att.get('prickle')}"))

    K = min(len(t), len(tip), len(bb)) if len(bb) else 0
    idx = frame_indices(K, max_frames)
    if K:
        k0 = int(idx[0])
        stride = max(1, math.ceil(K / MAX_TRAIL_POINTS))
        animated = [len(fig.data), len(fig.data) + 1, len(fig.data) + 2]

        def robot_traces(k: int) -> list[go.Scatter3d]:
            b = np.vstack([origin, bb[k]]) if np.linalg.norm(bb[k, 0] - origin) > 1e-6 else bb[k]
            tr = _trail(tip, k, stride)
            return [
                go.Scatter3d(x=b[:, 0], y=b[:, 1], z=b[:, 2], mode="lines", name="backbone",
                             line={"color": ROBOT_COLOR, "width": 12}),
                go.Scatter3d(x=tr[:, 0], y=tr[:, 1], z=tr[:, 2], mode="lines", name="tip trace (so far)",
                             line={"color": TIP_COLOR, "width": 5}),
                go.Scatter3d(x=[tip[k, 0]], y=[tip[k, 1]], z=[tip[k, 2]], mode="markers", name="tip",
                             marker={"color": TIP_COLOR, "size": 5}),
            ]

        for tr in robot_traces(k0):
            fig.add_trace(tr)
        fig.frames = [go.Frame(name=f"k{k:05d}", data=robot_traces(int(k)), traces=animated) for k in idx]
        steps = [{"method": "animate", "label": f"{t[k]:.2f}",
                  "args": [[f"k{k:05d}"], {"mode": "immediate", "frame": {"duration": 0, "redraw": True},
                                           "transition": {"duration": 0}}]} for k in idx]
        duration_ms = int(np.clip(1000 * (t[K - 1] - t[0]) / max(len(idx), 1) / 4, 30, 200))
        fig.update_layout(
            updatemenus=[{
                "type": "buttons", "direction": "left", "x": 0.0, "y": 0.0,
                "xanchor": "left", "yanchor": "top",
                "pad": {"r": 10, "t": 40}, "showactive": False,
                "buttons": [
                    {"label": "▶ Play", "method": "animate",
                     "args": [None, {"frame": {"duration": duration_ms, "redraw": True}, "fromcurrent": True,
                                     "transition": {"duration": 0}, "mode": "immediate"}]},
                    {"label": "❚❚ Pause", "method": "animate",
                     "args": [[None], {"frame": {"duration": 0, "redraw": False}, "mode": "immediate",
                                       "transition": {"duration": 0}}]},
                ]}],
            sliders=[{"active": 0, "x": 0.12, "len": 0.88, "y": 0.0, "yanchor": "top", "pad": {"t": 30},
                      "currentvalue": {"prefix": "t = ", "suffix": " s"}, "steps": steps}],
        )

    pts = [origin[None, :], tip, ref, bb.reshape(-1, 3)]
    pts += [np.asarray([f["p0"], f["p1"]], dtype=float) for f in features or []]
    pts = np.concatenate([p for p in pts if len(p)])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = (lo + hi) / 2
    half = np.maximum((hi - lo) / 2 + 0.3, 0.1)
    ranges = [[float(c - h), float(c + h)] for c, h in zip(centre, half, strict=True)]
    ratio = half / half.max()
    fig.update_layout(
        scene={"xaxis": {"title": {"text": "x (m)"}, "range": ranges[0]},
               "yaxis": {"title": {"text": "y (m)"}, "range": ranges[1]},
               "zaxis": {"title": {"text": "z (m)"}, "range": ranges[2]},
               "aspectmode": "manual",
               "aspectratio": {"x": float(ratio[0]), "y": float(ratio[1]), "z": float(ratio[2])}},
        height=720, margin={"l": 0, "r": 0, "t": 30, "b": 90},
        legend={"x": 0.0, "y": 1.0, "bgcolor": "rgba(255,255,255,0.6)"},
        title={"text": "Scene and robot (world frame, m)", "x": 0.5},
        uirevision="keep",
    )
    return fig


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
    return rows


def render_html(plan: Mapping[str, Any], meshes: MeshList | None = None, features: FeatureList | None = None,
                png_paths: Sequence[Path | str] = ()) -> str:
    """The report page as one HTML string (everything inlined; see :func:`write_report`)."""
    status = str(plan.get("status", "failed"))
    ok = status == "ok"
    message = plan.get("message") or ("plan is feasible" if ok else "(no message)")
    title = f"Tendril plan — {plan.get('method', '?')} / {plan.get('task', '?')}"
    metrics = plan.get("metrics") or {}
    fig = build_figure(plan, meshes, features)
    n_frames = len(fig.frames)
    plot_div = fig.to_html(full_html=False, include_plotlyjs=True, div_id=PLOT_DIV_ID, auto_play=False,
                           config={"displaylogo": False, "responsive": True, "showSendToCloud": False})

    head = (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{html.escape(title)}</title><style>{_CSS}</style>"
            # plotly.js rejects the promise of an animation that Pause (or a slider drag) interrupts,
            # with no reason; that is not an error, so keep it off the console.
            "<script>window.addEventListener('unhandledrejection',"
            "function(e){if(e.reason===undefined){e.preventDefault();}});</script></head><body>")
    banner_cls = "ok" if ok else "notok"
    parts = [head, f"<h1>{html.escape(title)}</h1>",
             f'<div id="status-banner" class="banner {banner_cls}" data-status="{html.escape(status)}">'
             f"Status: {html.escape(status.upper())} — {html.escape(str(message))}</div>"]
    parts += ["<h2>3-D view</h2>",
              f'<p class="small">World frame, metres. {n_frames} animation frames; '
              "press ▶ Play or drag the time slider. Grey: scene; orange: attachable features; "
              "red: backbone; blue: tip trace.</p>",
              f'<div id="tendril-3d-wrap" data-frames="{n_frames}">{plot_div}</div>']

    parts.append('<div class="cols"><div class="col"><h2>Summary</h2>')
    parts.append(_table(_summary_rows(plan), ("item", "value"), "summary"))
    metric_rows = [(k, v, _unit_of(k)) for k, v in metrics.items()]
    parts += ['</div><div class="col"><h2>Metrics</h2>',
              _table(metric_rows, ("metric", "value", "unit"), "metrics"), "</div>"]

    att = plan.get("attachment")
    parts.append('<div class="col"><h2>Attachment</h2>')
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
    parts.append("</div></div>")

    if png_paths:
        parts.append('<h2>Plots</h2><div class="plots">')
        for p in png_paths:
            p = Path(p)
            data = base64.b64encode(p.read_bytes()).decode("ascii")
            parts.append(f'<figure><img alt="{html.escape(p.stem)}" src="data:image/png;base64,{data}">'
                         f"<figcaption>{html.escape(p.name)}</figcaption></figure>")
        parts.append("</div>")

    meta = {"frames": n_frames, "status": status, "knots": len(plan_array(plan, "t_s", ()).ravel())}
    parts.append(f'<script type="application/json" id="tendril-meta">{json.dumps(meta)}</script>')
    parts.append("</body></html>\n")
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
