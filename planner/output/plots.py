"""Static plots of a plan (PNG, matplotlib Agg): tip trace, backbone stop-motion, tendons, clearance.

Every function takes the plan as the dict that ``plan.json`` holds (see
docs/interfaces.md). Positions in the plan are in the world frame (the scene's),
metres; the figures show millimetres. The "top view" projects onto the plane through the
robot base normal to the entry direction (the base z axis), with in-plane axes the base x
and y axes, so it is the robot-base-frame x/y view of the classic circumnutation figure.

Figures are drawn on :class:`matplotlib.figure.Figure` objects with the Agg canvas (no
pyplot global state), written deterministically (no timestamp metadata) and atomically (a
temporary file in the same folder, then ``os.replace``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.output.atomic import atomic_open
from planner.output.plot_files import PLOT_FILES
from scenes.geometry import quat_to_matrix

if TYPE_CHECKING:
    import trimesh
    from matplotlib.figure import Figure

    from scenes.tessellate import TriangleMesh

DPI = 110
SECTION_NAMES = ("base", "middle", "tip")
MeshList = Sequence[tuple[str, str, "trimesh.Trimesh | TriangleMesh"]]
FeatureList = Sequence[Mapping[str, Any]]
# Figures pass no timestamp / software metadata so the same plan gives the same bytes.
_PNG_METADATA = {"Software": None}
_MAX_PLOT_TRIANGLES = 3000


# ----------------------------------------------------------------------------- plan access
def plan_array(plan: Mapping[str, Any], key: str, tail: tuple[int, ...]) -> np.ndarray:
    """``plan[key]`` as a float array of shape (K, *tail); (0, *tail) when missing, null or empty."""
    value = plan.get(key)
    if value is None:
        return np.zeros((0, *tail))
    arr = np.asarray(value, dtype=float)
    if arr.size == 0:
        return np.zeros((0, *tail))
    return arr.reshape((-1, *tail))


def feature_dicts(features: Sequence[Any] | None) -> list[dict[str, Any]]:
    """Attachable features as dicts ``{id, p0, p1, diameter_m}`` (world, m); also accepts objects
    with those attributes (e.g. ``scenes.model.Feature``)."""
    out = []
    for f in features or []:
        if isinstance(f, Mapping):
            out.append({"id": str(f["id"]), "p0": np.asarray(f["p0"], dtype=float),
                        "p1": np.asarray(f["p1"], dtype=float), "diameter_m": float(f.get("diameter_m", 0.01))})
        else:
            out.append({"id": str(f.id), "p0": np.asarray(f.p0, dtype=float), "p1": np.asarray(f.p1, dtype=float),
                        "diameter_m": float(getattr(f, "diameter_m", 0.01))})
    return out


def plan_backbone(plan: Mapping[str, Any]) -> np.ndarray:
    """``plan["backbone_m"]`` as a (K, P, 3) array (world, m); (0, 0, 3) when missing or malformed."""
    value = plan.get("backbone_m")
    if not value:
        return np.zeros((0, 0, 3))
    arr = np.asarray(value, dtype=float)
    return arr if arr.ndim == 3 and arr.shape[2] == 3 else np.zeros((0, 0, 3))


def safety_distance_m(plan: Mapping[str, Any]) -> float | None:
    """The optimal plan's safety distance (m) from plan.json's options, None for other plans."""
    solver = ((plan.get("options") or {}).get("solver") or {})
    return solver.get("d_safe_m")


def base_frame(plan: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """(origin (3,), R (3, 3)) of the robot base frame in the world frame, metres.

    Columns of R are the base x, y, z axes in world coordinates. The z axis is the plan's
    ``entry_direction`` when given (x is then the base-pose x axis made orthogonal to it).
    """
    pose = plan.get("base_pose") or {}
    origin = np.asarray(pose.get("position_m", [0.0, 0.0, 0.0]), dtype=float)
    quat = pose.get("quaternion_xyzw")
    R = quat_to_matrix(quat) if quat is not None else np.eye(3)
    entry = plan.get("entry_direction")
    z = R[:, 2] if entry is None else np.asarray(entry, dtype=float)
    z = z / np.linalg.norm(z)
    x = R[:, 0] - np.dot(R[:, 0], z) * z
    if np.linalg.norm(x) < 1e-9:  # entry direction along base x: pick any perpendicular
        x = np.cross(z, [0.0, 1.0, 0.0] if abs(z[1]) < 0.9 else [1.0, 0.0, 0.0])
    x = x / np.linalg.norm(x)
    return origin, np.column_stack([x, np.cross(z, x), z])


def to_base(plan: Mapping[str, Any], pts_world: np.ndarray) -> np.ndarray:
    """World points (..., 3) in metres -> base-frame coordinates (..., 3) in metres."""
    origin, R = base_frame(plan)
    return (np.asarray(pts_world, dtype=float) - origin) @ R


def frame_indices(K: int, max_frames: int) -> np.ndarray:
    """At most ``max_frames`` knot indices evenly spread over 0..K-1, first and last included."""
    if K <= 0:
        return np.zeros(0, dtype=int)
    if K <= max_frames:
        return np.arange(K)
    return np.unique(np.round(np.linspace(0, K - 1, max_frames)).astype(int))


def contact_knot(plan: Mapping[str, Any], t: np.ndarray) -> int | None:
    """Knot of the attachment (``engage_knot``) or of the first contact event, else None."""
    att = plan.get("attachment")
    if att and att.get("engage_knot") is not None and 0 <= int(att["engage_knot"]) < len(t):
        return int(att["engage_knot"])
    events = plan.get("contact_events") or []
    if events and len(t):
        return int(np.argmin(np.abs(t - float(events[0]["t_s"]))))
    return None


# ----------------------------------------------------------------------------- figure helpers
def new_figure(**kwargs: Any) -> Figure:
    """A :class:`matplotlib.figure.Figure` (imported here: the helpers above, which the report
    uses, need no plotting library)."""
    from matplotlib.figure import Figure

    return Figure(**kwargs)


def save_figure(fig: Figure, path: Path) -> Path:
    """Write ``fig`` as PNG at ``path`` atomically (temp file in the same folder + os.replace)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    with atomic_open(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=DPI, metadata=_PNG_METADATA)
    return path


def _title(plan: Mapping[str, Any], what: str) -> str:
    status = plan.get("status", "?")
    tail = "" if status == "ok" else f"  [{status}]"
    return f"{what} — {plan.get('method', '?')} / {plan.get('task', '?')}{tail}"


def _no_data(ax: Any, text: str = "no trajectory in this plan") -> None:
    put = ax.text2D if hasattr(ax, "text2D") else ax.text
    put(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="0.4")


def _finish_3d(ax, pts, title: str) -> None:
    """Base marker, equal axes, labels (mm, robot base frame) and title of a 3-D plot."""
    ax.scatter([0], [0], [0], color="k", marker="^", s=40)
    _set_equal_3d(ax, pts)
    ax.set_xlabel("x_base (mm)")
    ax.set_ylabel("y_base (mm)")
    ax.set_zlabel("z_base (mm)")
    ax.set_title(title, fontsize=10)


def _set_equal_3d(ax: Any, pts: np.ndarray) -> None:
    """Equal-scale 3-D axes around ``pts`` (N, 3)."""
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2, 1e-3) * 1.1
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))


def _mesh_triangles_near(plan: Mapping[str, Any], meshes: MeshList | None, lo: np.ndarray,
                         hi: np.ndarray) -> np.ndarray:
    """Scene triangles (T, 3, 3) in base-frame mm that lie inside [lo, hi] (mm), capped."""
    if not meshes:
        return np.zeros((0, 3, 3))
    tris = []
    for _id, _kind, mesh in meshes:
        tri = to_base(plan, np.asarray(mesh.triangles)) * 1e3
        inside = np.all((tri >= lo) & (tri <= hi), axis=(1, 2))  # whole triangle in the box
        tris.append(tri[inside])
    all_tris = np.concatenate(tris) if tris else np.zeros((0, 3, 3))
    if len(all_tris) > _MAX_PLOT_TRIANGLES:
        all_tris = all_tris[np.linspace(0, len(all_tris) - 1, _MAX_PLOT_TRIANGLES).astype(int)]
    return all_tris


def _time_colored_line(ax: Any, xy: np.ndarray, t: np.ndarray, cmap: str = "viridis") -> Any:
    from matplotlib.collections import LineCollection

    segs = np.stack([xy[:-1], xy[1:]], axis=1)
    lc = LineCollection(segs, cmap=cmap, linewidths=2.0)
    lc.set_array(0.5 * (t[:-1] + t[1:]))
    ax.add_collection(lc)
    return lc


# ----------------------------------------------------------------------------- the plots
def plot_tip_trace_top(plan: Mapping[str, Any], features: FeatureList | None = None) -> Figure:
    """Tip trace projected on the base plane (base-frame x/y, mm), coloured by time."""
    fig = new_figure(figsize=(6.4, 6.0))
    ax = fig.add_subplot()
    t = plan_array(plan, "t_s", ()).ravel()
    tip = to_base(plan, plan_array(plan, "tip_m", (3,))) * 1e3
    ref = to_base(plan, plan_array(plan, "reference_tip_m", (3,))) * 1e3
    ax.plot([0], [0], "+", color="0.3", ms=12, label="base axis")
    if len(ref):
        ax.plot(ref[:, 0], ref[:, 1], "--", color="tab:gray", lw=1.2, label="reference path")
    if len(tip) >= 2:
        lc = _time_colored_line(ax, tip[:, :2], t)
        fig.colorbar(lc, ax=ax, label="t (s)", shrink=0.8)
    if len(tip):
        ax.plot(*tip[0, :2], "o", color="tab:green", ms=8, label="start")
        ax.plot(*tip[-1, :2], "s", color="tab:red", ms=8, label="end")
        k = contact_knot(plan, t)
        if k is not None:
            att = plan.get("attachment")
            p = (to_base(plan, np.asarray(att["point_m"])) * 1e3 if att and att.get("point_m") is not None
                 else tip[k])
            ax.plot(p[0], p[1], "*", color="tab:orange", ms=16, mec="k",
                    label="attachment" if att else "first contact")
    for f in features or []:
        seg = to_base(plan, np.array([f["p0"], f["p1"]], dtype=float)) * 1e3
        ax.plot(seg[:, 0], seg[:, 1], "-", color="tab:orange", alpha=0.5,
                lw=max(2.0, float(f.get("diameter_m", 0.01)) * 1e3 / 4))
    if not len(tip):
        _no_data(ax)
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set_xlabel("x_base (mm)")
    ax.set_ylabel("y_base (mm)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(_title(plan, "Tip trace, top view"), fontsize=10)
    return fig


def plot_tip_trace_3d(plan: Mapping[str, Any], meshes: MeshList | None = None,
                      features: FeatureList | None = None) -> Figure:
    """Tip trace in 3-D in the robot base frame (mm), with nearby scene triangles and features."""
    fig = new_figure(figsize=(6.8, 6.0))
    ax = fig.add_subplot(projection="3d")
    t = plan_array(plan, "t_s", ()).ravel()
    tip = to_base(plan, plan_array(plan, "tip_m", (3,))) * 1e3
    ref = to_base(plan, plan_array(plan, "reference_tip_m", (3,))) * 1e3
    bb = to_base(plan, plan_backbone(plan).reshape(-1, 3)) * 1e3
    pts = np.concatenate([np.zeros((1, 3)), tip, ref, bb])
    _draw_scene_3d(ax, plan, meshes, features, pts)
    if len(ref):
        ax.plot(ref[:, 0], ref[:, 1], ref[:, 2], "--", color="tab:gray", lw=1, label="reference path")
    if len(tip):
        sc = ax.scatter(tip[:, 0], tip[:, 1], tip[:, 2], c=t, cmap="viridis", s=6)
        ax.plot(tip[:, 0], tip[:, 1], tip[:, 2], color="tab:blue", lw=0.8, alpha=0.6)
        ax.scatter(*tip[0], color="tab:green", s=50, label="start")
        ax.scatter(*tip[-1], color="tab:red", marker="s", s=50, label="end")
        fig.colorbar(sc, ax=ax, label="t (s)", shrink=0.6, pad=0.1)
        ax.legend(loc="upper left", fontsize=8)
    else:
        _no_data(ax)
    _finish_3d(ax, pts, _title(plan, "Tip trace, 3-D (base frame)"))
    return fig


def _draw_scene_3d(ax: Any, plan: Mapping[str, Any], meshes: MeshList | None,
                   features: FeatureList | None, pts: np.ndarray) -> None:
    """Scene triangles (light grey) and features (orange) near ``pts`` (base frame, mm)."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    lo, hi = pts.min(axis=0), pts.max(axis=0)
    margin = 0.25 * max(float((hi - lo).max()), 50.0)
    tris = _mesh_triangles_near(plan, meshes, lo - margin, hi + margin)
    if len(tris):
        ax.add_collection3d(Poly3DCollection(tris, facecolor=(0.7, 0.7, 0.7, 0.25),
                                             edgecolor=(0.5, 0.5, 0.5, 0.15), linewidths=0.2),
                            axlim_clip=True)
    for f in features or []:
        seg = to_base(plan, np.array([f["p0"], f["p1"]], dtype=float)) * 1e3
        seg = seg[0] + np.linspace(0.0, 1.0, 50)[:, None] * (seg[1] - seg[0])
        ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], color="tab:orange", lw=4, alpha=0.8, axlim_clip=True)


def plot_backbone_stopmotion(plan: Mapping[str, Any], meshes: MeshList | None = None,
                             features: FeatureList | None = None, n_shapes: int = 10) -> Figure:
    """Backbone at ``n_shapes`` evenly spaced knots (base frame, mm), coloured by time, with its
    projection on the base plane (z_base = 0) drawn thin and dashed."""
    import matplotlib

    fig = new_figure(figsize=(7.2, 6.4))
    ax = fig.add_subplot(projection="3d")
    t = plan_array(plan, "t_s", ()).ravel()
    bb_w = plan_backbone(plan)
    bb = to_base(plan, bb_w) * 1e3 if bb_w.size else np.zeros((0, 0, 3))
    pts = np.concatenate([np.zeros((1, 3)), bb.reshape(-1, 3)])
    _draw_scene_3d(ax, plan, meshes, features, pts)
    if len(bb):
        from mpl_toolkits.mplot3d.art3d import Line3DCollection

        idx = frame_indices(len(bb), n_shapes)
        cmap = matplotlib.colormaps["viridis"]
        tmin, tmax = (float(t[0]), float(t[-1])) if len(t) == len(bb) else (0.0, float(len(bb) - 1))
        tt = t if len(t) == len(bb) else np.arange(len(bb), dtype=float)
        colors = cmap((tt[idx] - tmin) / max(tmax - tmin, 1e-12))
        shapes = bb[idx]
        flat = shapes.copy()
        flat[:, :, 2] = 0.0  # projection on the base plane
        ax.add_collection3d(Line3DCollection(shapes, colors=colors, linewidths=2.2))
        ax.add_collection3d(Line3DCollection(flat, colors=colors, linewidths=0.9, linestyles="--", alpha=0.7))
        ax.scatter(shapes[:, -1, 0], shapes[:, -1, 1], shapes[:, -1, 2], color=colors, s=12, depthshade=False)
        sm = matplotlib.cm.ScalarMappable(cmap=cmap, norm=matplotlib.colors.Normalize(tmin, tmax))
        fig.colorbar(sm, ax=ax, label="t (s)", shrink=0.6, pad=0.1)
        fig.text(0.02, 0.02, f"{len(idx)} shapes; dashed: projection on the base plane (z_base = 0)",
                 fontsize=8)
    else:
        _no_data(ax)
    _finish_3d(ax, pts, _title(plan, "Backbone stop-motion"))
    return fig


def plot_tendon_lengths(plan: Mapping[str, Any]) -> Figure:
    """The 9 tendon path lengths (mm) over time (s), one panel per section (3 tendons each)."""
    fig = new_figure(figsize=(7.6, 7.0))
    axes = fig.subplots(3, 1, sharex=True)
    t = plan_array(plan, "t_s", ()).ravel()
    L = plan_array(plan, "tendon_length_mm", (9,))
    colors = ("tab:blue", "tab:orange", "tab:green")
    for j, ax in enumerate(axes):
        if len(L) and len(t) == len(L):
            for i in range(3):
                n = 3 * j + i
                ax.plot(t, L[:, n], color=colors[i], lw=1.5, label=f"tendon {n} (motor {n})")
            ax.legend(loc="best", fontsize=7)
        else:
            _no_data(ax)
        ax.set_ylabel(f"{SECTION_NAMES[j]} tendons:\npath length (mm)")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t (s)")
    axes[0].set_title(_title(plan, "Tendon path lengths, actuator to termination"), fontsize=10)
    fig.subplots_adjust(left=0.12, right=0.97, bottom=0.07, top=0.95, hspace=0.1)  # fixed: no layout pass
    return fig


def _clearance_lines(ax: Any, plan: Mapping[str, Any]) -> None:
    """The acceptance rule (plan.json ``clearance_rule``: the per-object threshold verify
    applies) and the optimiser's target (``options.solver``) as labelled lines (mm)."""
    ax.axhline(0.0, color="k", lw=1.0, label="contact (0): attachable features may be touched, not penetrated")
    rule = plan.get("clearance_rule") or {}
    if rule.get("d_safe_m") is not None:
        ax.axhline(float(rule["d_safe_m"]) * 1e3, color="tab:red", ls="--", lw=1.2,
                   label=f"acceptance: {float(rule['d_safe_m']) * 1e3:.1f} mm from every other object")
    t = plan_array(plan, "t_s", ()).ravel()
    need = plan_array(plan, "clearance_required_m", ()).ravel() * 1e3
    k, rms = float(rule.get("uncertainty_k") or 0.0), float(rule.get("prediction_rms_mm") or 0.0)
    if k > 0.0 and rms > 0.0 and len(need) == len(t) and len(t):
        # the rule at each knot's nearest pair, as acceptance applies it (planner/core/evaluation.py)
        ax.step(t, need, where="mid", color="tab:red", lw=1.2,
                label=f"acceptance at the nearest pair: also {k:g} x the prediction error there "
                      f"({rms:g} mm at the tip, by arc length from the base)")
    d_safe = safety_distance_m(plan)
    if d_safe is not None:
        solver = (plan.get("options") or {}).get("solver") or {}
        att = solver.get("d_safe_attachable_m")
        ax.axhline(float(d_safe) * 1e3, color="tab:orange", ls=":", lw=1.4,
                   label=f"optimiser's target: {float(d_safe) * 1e3:.1f} mm"
                   + (f" ({float(att) * 1e3:.1f} mm to attachable features)" if att is not None else "")
                   + (f"; k sigma + {float(d_safe) * 1e3 - float(rule['d_safe_m']) * 1e3:.1f} mm where larger"
                      if float(rule.get("uncertainty_k") or 0) > 0 and float(rule.get("prediction_rms_mm") or 0) > 0
                      and rule.get("d_safe_m") is not None else ""))


def accepted_min_clearance_mm(plan: Mapping[str, Any]) -> float | None:
    """The smallest clearance (mm) the acceptance check found, the figure ``tendril verify``
    prints (``details.acceptance.min_clearance_mm``, else ``metrics.min_clearance_m``)."""
    acc = (plan.get("details") or {}).get("acceptance") or {}
    if acc.get("min_clearance_mm") is not None:
        return float(acc["min_clearance_mm"])
    m = (plan.get("metrics") or {}).get("min_clearance_m")
    return None if m is None else float(m) * 1e3


def plot_clearance(plan: Mapping[str, Any]) -> Figure:
    """Minimum signed clearance robot-scene (mm) at the knots over time (s), knots whose nearest
    object is attachable marked, with the acceptance rule and the optimiser's target as lines
    and the minimum verify reports (it checks between the knots too)."""
    fig = new_figure(figsize=(7.6, 4.6))
    ax = fig.add_subplot()
    t = plan_array(plan, "t_s", ()).ravel()
    c = plan_array(plan, "clearance_m", ()).ravel() * 1e3
    _clearance_lines(ax, plan)
    if len(c) and len(t) == len(c):
        ax.plot(t, c, color="tab:blue", lw=1.6, label="min clearance at the knots")
        ids = plan.get("clearance_object") or []
        attachable = set((plan.get("clearance_rule") or {}).get("attachable_ids") or [])
        near_att = np.array([i in attachable for i in ids]) if len(ids) == len(c) else np.zeros(len(c), bool)
        if near_att.any():
            ax.plot(t[near_att], c[near_att], ".", color="tab:orange", ms=3,
                    label="nearest object attachable (allowed down to 0)")
        if (c < 0).any():
            ax.fill_between(t, c, 0.0, where=c < 0, color="tab:red", alpha=0.3, label="penetration")
        k = int(np.argmin(c))
        low = accepted_min_clearance_mm(plan)
        low = c[k] if low is None else low
        acc = (plan.get("details") or {}).get("acceptance") or {}
        sig = acc.get("min_clearance_sigma")
        in_sigma = f" = {sig:.1f} sigma" if sig is not None and acc.get("min_sigma_clearance_mm") == low else ""
        ax.plot(t[k], low, "v", color="tab:red", ms=8,
                label=f"min {low:.3f} mm{in_sigma} (as tendril verify), near {t[k]:.2f} s")
        if sig is not None and not in_sigma:
            ax.plot([], [], " ", label=f"least in prediction errors: {acc.get('min_sigma_clearance_mm'):.1f} mm = "
                                       f"{sig:.1f} sigma (to {acc.get('min_sigma_object')})")
        elif acc.get("margin_of") == "model only":
            ax.plot([], [], " ", label="margin of the model only (no prediction error in the robot file)")
    else:
        _no_data(ax)
    for i, ev in enumerate(plan.get("contact_events") or []):
        ax.axvline(float(ev["t_s"]), color="tab:purple", ls=":", lw=1,
                   label="contact event" if i == 0 else None)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("clearance (mm)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=7)
    ax.set_title(_title(plan, "Clearance to the scene"), fontsize=10)
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.11, top=0.93)  # fixed: no layout pass
    return fig


def write_plots(plan: dict, out_dir: Path, meshes: MeshList | None = None,
                features: FeatureList | None = None) -> list[Path]:
    """Write the five plan PNGs into ``out_dir`` and return their paths (in :data:`PLOT_FILES` order).

    ``meshes``: (id, kind, world-frame trimesh) triples of the scene, metres; ``features``:
    attachable features as dicts ``{id, p0, p1, diameter_m}`` (world frame, metres).
    """
    out_dir = Path(out_dir)
    features = feature_dicts(features)
    figs = (plot_tip_trace_top(plan, features), plot_tip_trace_3d(plan, meshes, features),
            plot_backbone_stopmotion(plan, meshes, features), plot_tendon_lengths(plan),
            plot_clearance(plan))
    return [save_figure(fig, out_dir / name) for fig, name in zip(figs, PLOT_FILES, strict=True)]


# ----------------------------------------------------------------------------- comparison
COMPARISON_METRICS: tuple[tuple[str, str, float], ...] = (
    ("solve_time_s", "solve time (s)", 1.0),
    ("min_clearance_m", "min clearance (mm)", 1e3),
    ("tip_path_length_m", "tip path (mm)", 1e3),
    ("mean_squared_jerk", "mean sq. jerk", 1.0),
    ("max_strain_rate_per_s", "max strain rate (1/s)", 1.0),
    ("explored_area_m2", "explored area (cm²)", 1e4),
    ("time_to_contact_s", "time to contact (s)", 1.0),
)


def _metric(plan: Mapping[str, Any], key: str) -> float:
    v = (plan.get("metrics") or {}).get(key)
    return float("nan") if v is None or isinstance(v, bool) else float(v)


def write_comparison_figure(plans: dict[str, dict], out_path: Path) -> Path:
    """Side-by-side figure of several plans (keys: method names) for ``tendril compare``.

    One row per method: top-view tip trace (base frame, mm) and clearance (mm) over time (s);
    a last row of bar charts with the main metrics (NaN / missing metrics left empty).
    """
    names = list(plans)
    n = max(len(names), 1)
    fig = new_figure(figsize=(11.0, 3.6 * n + 3.0))
    gs = fig.add_gridspec(n + 1, len(COMPARISON_METRICS), height_ratios=[3.6] * n + [2.6])
    half = len(COMPARISON_METRICS) // 2
    colors = {name: f"C{i}" for i, name in enumerate(names)}
    for r, name in enumerate(names):
        plan = plans[name]
        t = plan_array(plan, "t_s", ()).ravel()
        ax = fig.add_subplot(gs[r, :half])
        tip = to_base(plan, plan_array(plan, "tip_m", (3,))) * 1e3
        ref = to_base(plan, plan_array(plan, "reference_tip_m", (3,))) * 1e3
        if len(ref):
            ax.plot(ref[:, 0], ref[:, 1], "--", color="tab:gray", lw=1, label="reference")
        if len(tip):
            ax.plot(tip[:, 0], tip[:, 1], color=colors[name], lw=1.6, label="tip")
            ax.plot(*tip[0, :2], "o", color="tab:green", ms=6)
            ax.plot(*tip[-1, :2], "s", color="tab:red", ms=6)
            k = contact_knot(plan, t)
            if k is not None:
                ax.plot(*tip[k, :2], "*", color="tab:orange", ms=12, mec="k", label="contact")
            ax.legend(fontsize=7, loc="best")
        else:
            _no_data(ax)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x_base (mm)", fontsize=8)
        ax.set_ylabel("y_base (mm)", fontsize=8)
        ax.grid(True, alpha=0.3)
        ax.set_title(f"{name}: tip trace (top) — status {plan.get('status', '?')}", fontsize=9)
        ax2 = fig.add_subplot(gs[r, half:])
        c = plan_array(plan, "clearance_m", ()).ravel() * 1e3
        ax2.axhline(0, color="k", lw=1)
        d_safe = safety_distance_m(plan)
        if d_safe is not None:
            ax2.axhline(float(d_safe) * 1e3, color="tab:orange", ls="--", lw=1)
        if len(c) and len(c) == len(t):
            ax2.plot(t, c, color=colors[name], lw=1.5)
        else:
            _no_data(ax2)
        ax2.set_xlabel("t (s)", fontsize=8)
        ax2.set_ylabel("clearance (mm)", fontsize=8)
        ax2.grid(True, alpha=0.3)
        ax2.set_title(f"{name}: clearance", fontsize=9)
    for j, (key, label, scale) in enumerate(COMPARISON_METRICS):
        ax = fig.add_subplot(gs[n, j])
        vals = [_metric(plans[nm], key) * scale for nm in names]
        ax.bar(range(len(names)), np.nan_to_num(vals, nan=0.0),
               color=[colors[nm] for nm in names])
        for i, v in enumerate(vals):
            ax.text(i, 0, "n/a" if np.isnan(v) else f"{v:.3g}", ha="center", va="bottom", fontsize=7)
        ax.set_xticks(range(len(names)), names, fontsize=7, rotation=30)
        ax.set_title(label, fontsize=8)
        ax.tick_params(axis="y", labelsize=7)
    free = {nm: bool((plans[nm].get("metrics") or {}).get("collision_free")) for nm in names}
    fig.suptitle("Method comparison — " + ", ".join(
        f"{nm}: {'collision-free' if free[nm] else 'NOT collision-free'}" for nm in names), fontsize=10)
    fig.tight_layout()
    return save_figure(fig, Path(out_path))

