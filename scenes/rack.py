"""Procedural ISS payload-rack stand-in (``builtin:iss-rack``).

Rack frame = world frame: x width (centred, x in [-W/2, W/2]), y depth (y = 0 the open
front, +y into the rack), z up (z = 0 the floor), metres.  Everything is a primitive.  The
robot base is placed outside the rack, ``base_standoff`` in front of an empty double-height
cavity, pointing along +y.  See docs/scenes.md for the layout and the reachability rules.
"""

from __future__ import annotations

import hashlib
from typing import Any

import numpy as np

from .geometry import Pose, matrix_to_quat, rotation_between
from .model import Scene, SceneObject

#: Default generator parameters (metres).  All are written to the scene file.
DEFAULT_PARAMS: dict[str, Any] = {
    "width": 1.05,
    "depth": 0.86,
    "height": 2.0,
    "panel": 0.010,
    "post": 0.030,
    "track_depth": 0.008,
    "locker_size": [0.44, 0.52, 0.26],  # x (width), y (depth), z (height)
    "drawer_size": [0.44, 0.60, 0.178],
    "slot_bottom": 0.25,
    "slot_pitch": 0.28,
    "p_filled": 0.75,
    "p_double": 0.3,
    "base_standoff": [0.50, 0.55],
    "entry_bar_diameter": [0.008, 0.020],
    "entry_bar_offset": [0.035, 0.065],
    "entry_bar_depth": [1.07, 1.23],
    "cavity_clutter_offset": [0.11, 0.18],
    "n_extra_bars": [1, 3],
    "bar_diameter": [0.008, 0.020],
    "n_back_cables": [3, 6],
    "cable_diameter": [0.006, 0.025],
    "n_side_hoses": [1, 2],
    "hose_diameter": [0.006, 0.019],
    "handrail_diameter": 0.025,
    "handrail_length": [0.22, 1.05],
    "handrail_standoff": 0.05,
}

#: Envelope: the rack box plus a front strip for handrails on stand-offs (metres).
FRONT_ALLOWANCE = 0.08

_Q_Y = np.array([-np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)])  # base z-axis -> world +y


def _box(oid: str, kind: str, lo, hi) -> SceneObject:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return SceneObject(id=oid, kind=kind, shape="box", pose=Pose(0.5 * (lo + hi)), size=hi - lo)


def _capsule(oid: str, kind: str, a, b, r: float, attachable: bool = False, chain: str | None = None) -> SceneObject:
    a, b = np.asarray(a, float), np.asarray(b, float)
    L = float(np.linalg.norm(b - a))
    q = matrix_to_quat(rotation_between(np.array([0, 0, 1.0]), (b - a) / L))
    o = SceneObject(
        id=oid,
        kind=kind,
        shape="capsule",
        pose=Pose(0.5 * (a + b), q),
        radius=float(r),
        length=L,
        metadata={"chain": chain} if chain else {},
    )
    if attachable:
        o.diameter_m = 2 * float(r)
        o.set_feature_from_primitive()
    return o


def _chain(oid: str, kind: str, pts: np.ndarray, r: float) -> list[SceneObject]:
    return [_capsule(f"{oid}.{k}", kind, pts[k], pts[k + 1], r, chain=oid) for k in range(len(pts) - 1)]


def _u(rng: np.random.Generator, lohi) -> float:
    return float(rng.uniform(lohi[0], lohi[1]))


def build_iss_rack(seed: int = 0, **params: Any) -> Scene:
    """Seeded, deterministic ISPR-like rack of primitives (world = rack frame, metres).

    ``params`` override :data:`DEFAULT_PARAMS`.  The same seed and parameters give the same
    scene (and the same TOML bytes); the seed and all parameters are stored in
    ``scene.metadata``.  The robot base pose (z-axis = world +y) sits ``base_standoff`` in front
    of the entry cavity; ``metadata["entry"]`` records the cavity and the entry bar.
    """
    p = dict(DEFAULT_PARAMS)
    unknown = set(params) - set(p)
    if unknown:
        raise TypeError(f"unknown rack parameters: {sorted(unknown)}")
    p.update(params)
    rng = np.random.default_rng(int(seed))
    W, D, H, t, post, td = (float(p[k]) for k in ("width", "depth", "height", "panel", "post", "track_depth"))
    hw = W / 2
    lx, ly, lz = (float(v) for v in p["locker_size"])
    objs: list[SceneObject] = []

    # ---- shell
    objs += [
        _box("back_panel", "panel", [-hw, D - t, 0], [hw, D, H]),
        _box("left_panel", "panel", [-hw, 0, 0], [-hw + t, D - t, H]),
        _box("right_panel", "panel", [hw - t, 0, 0], [hw, D - t, H]),
        _box("floor_panel", "panel", [-hw + t, 0, 0], [hw - t, D - t, t]),
        _box("ceiling_panel", "panel", [-hw + t, 0, H - t], [hw - t, D - t, H]),
    ]
    y_post0, y_post1 = td, td + post
    xp = hw - t - post / 2  # front post centre |x|
    for name, x in (("left", -xp), ("centre", 0.0), ("right", xp)):
        objs.append(_box(f"{name}_post", "post", [x - post / 2, y_post0, t], [x + post / 2, y_post1, H - t]))
        objs.append(_box(f"{name}_seat_track", "post", [x - 0.01, 0, t], [x + 0.01, td, H - t]))
    slot_y0 = y_post1 + 0.002
    slot_y1 = slot_y0 + ly
    n_rows = 4
    zb = [float(p["slot_bottom"]) + k * float(p["slot_pitch"]) for k in range(n_rows + 1)]
    top_shelf = zb[n_rows]
    # column divider (full depth, up to the top shelf)
    objs.append(_box("column_divider", "panel", [-t / 2, slot_y0, t], [t / 2, D - t, top_shelf]))
    col_x = {0: (-hw + t + post, -t / 2), 1: (t / 2, hw - t - post)}  # free x-range per column
    col_c = {c: 0.5 * (a + b) for c, (a, b) in col_x.items()}

    # ---- entry cavity: a double-height empty slot
    entry_col = int(rng.integers(0, 2))
    entry_row = int(rng.integers(0, n_rows - 1))  # rows entry_row, entry_row + 1
    x_c = col_c[entry_col]
    z_c = 0.5 * (zb[entry_row] + zb[entry_row + 1] + lz)
    standoff = _u(rng, p["base_standoff"])
    base = Pose(np.array([x_c, -standoff, z_c]), _Q_Y)

    # ---- payloads, then the shelves (slot dividers) they leave in place
    no_shelf = {(entry_col, entry_row + 1)}  # removed: the double-height entry cavity
    for c in (0, 1):
        k = 0
        while k < n_rows:
            if c == entry_col and k in (entry_row, entry_row + 1):
                k += 1
                continue
            if rng.random() > float(p["p_filled"]):
                k += 1
                continue  # empty slot: a cavity to explore
            recess = float(rng.uniform(0.0, 0.02))
            xm = col_c[c]
            double = (
                k + 1 < n_rows and not (c == entry_col and k + 1 == entry_row) and rng.random() < float(p["p_double"])
            )
            ztop = zb[k] + lz if not double else zb[k + 1] + lz
            if double:
                no_shelf.add((c, k + 1))
            objs.append(
                _box(
                    f"locker_c{c}_r{k}" + ("x2" if double else ""),
                    "locker",
                    [xm - lx / 2, slot_y0 + recess, zb[k]],
                    [xm + lx / 2, slot_y1, ztop],
                )
            )
            k += 2 if double else 1
    for c in (0, 1):
        xa, xb = col_x[c]
        for k in range(n_rows + 1):
            if (c, k) in no_shelf:
                continue
            objs.append(_box(f"shelf_c{c}_{k}", "panel", [xa, slot_y0, zb[k] - 0.015], [xb, slot_y1, zb[k] - 0.005]))
    # drawers below the locker rows
    dx, dy, dz = (float(v) for v in p["drawer_size"])
    for c in (0, 1):
        pull = float(rng.uniform(0.0, 0.02))
        xm = col_c[c]
        objs.append(
            _box(
                f"drawer_c{c}",
                "drawer",
                [xm - dx / 2, slot_y0 - pull + 0.02, t + 0.02],
                [xm + dx / 2, slot_y0 - pull + 0.02 + dy, t + 0.02 + dz],
            )
        )
    # avionics box above the top shelf
    objs.append(
        _box(
            "avionics",
            "locker",
            [-hw + t + post, slot_y0, top_shelf + 0.03],
            [
                hw - t - post,
                slot_y0 + float(rng.uniform(0.35, 0.50)),
                top_shelf + float(rng.uniform(0.3, 0.45)),
            ],
        )
    )

    # ---- entry bar (attachable) behind the cavity
    xa, xb = col_x[entry_col]
    bar_d = _u(rng, p["entry_bar_diameter"])
    depth_along = _u(rng, p["entry_bar_depth"])
    y_bar = max(base.position_m[1] + depth_along, slot_y1 + bar_d / 2 + 0.012)
    depth_along = y_bar - base.position_m[1]
    z_off = _u(rng, p["entry_bar_offset"]) * (1 if rng.random() < 0.5 else -1)
    entry_bar = _capsule("entry_bar", "bar", [xa, y_bar, z_c + z_off], [xb, y_bar, z_c + z_off], bar_d / 2, True)
    objs.append(entry_bar)
    rear_y = (slot_y1 + 0.012, 0.72)  # rear bay free for bars (hoses and cables are behind 0.72)
    used_z = [(entry_col, z_c + z_off)]
    n_extra = int(rng.integers(p["n_extra_bars"][0], p["n_extra_bars"][1] + 1))
    tries = 0
    while n_extra > 0 and tries < 50:
        tries += 1
        c = int(rng.integers(0, 2))
        z = float(rng.uniform(0.1, top_shelf - 0.05))
        if any(cc == c and abs(z - zz) < 0.08 for cc, zz in used_z):
            continue
        d = _u(rng, p["bar_diameter"])
        y = float(rng.uniform(rear_y[0] + d / 2, rear_y[1] - d / 2))
        if c == entry_col and abs(z - z_c) < 0.12 and abs((y - base.position_m[1]) - depth_along) < 0.06:
            continue
        kind = "pipe" if rng.random() < 0.5 else "bar"
        a, b = col_x[c]
        objs.append(_capsule(f"{kind}_{len(used_z)}", kind, [a, y, z], [b, y, z], d / 2, True))
        used_z.append((c, z))
        n_extra -= 1

    # ---- clutter in the entry cavity: cables crossing above and below the axis and hoses
    # left and right of it, each 110-180 mm off the axis
    cavity_lo, cavity_hi = zb[entry_row] - 0.005, zb[entry_row + 1] + lz
    for j, sgn in enumerate((1.0, -1.0)):
        off = _u(rng, p["cavity_clutter_offset"]) * sgn
        r_cc = float(rng.uniform(0.003, 0.007))
        ycc = float(rng.uniform(0.20, 0.45))
        xs = np.linspace(xa + r_cc, xb - r_cc, 7)
        sag = 0.015 * np.sin(np.linspace(0, np.pi, 7)) * (-sgn)  # sags towards the axis, <= 15 mm
        pts = np.stack([xs, np.full(7, ycc) + rng.uniform(-0.02, 0.02, 7), z_c + off + sag], axis=1)
        objs += _chain(f"cavity_cable_{j}", "cable", pts, r_cc)
    for j, sgn in enumerate((1.0, -1.0)):
        offx = _u(rng, p["cavity_clutter_offset"]) * sgn
        r_h = float(rng.uniform(0.004, 0.008))
        yh = float(rng.uniform(0.25, 0.50))
        zs = np.linspace(cavity_lo + r_h, cavity_hi - r_h, 6)
        pts = np.stack([x_c + offx + rng.uniform(-0.01, 0.01, 6), np.full(6, yh), zs], axis=1)
        objs += _chain(f"cavity_hose_{j}", "hose", pts, r_h)

    # ---- back-wall cable runs and side-port hoses
    n_c = int(rng.integers(p["n_back_cables"][0], p["n_back_cables"][1] + 1))
    xs_c = np.sort(rng.choice(np.linspace(-hw + 0.06, hw - 0.06, 16), size=n_c, replace=False))
    for i, x0 in enumerate(xs_c):
        r = _u(rng, p["cable_diameter"]) / 2
        zs = np.linspace(t + 0.05, H - t - 0.05, 11)
        x = x0 + np.cumsum(rng.uniform(-0.006, 0.006, 11))
        y = np.full(11, D - t - r - 0.004) - rng.uniform(0.0, 0.02, 11)
        objs += _chain(f"cable_{i}", "cable", np.stack([x, y, zs], axis=1), r)
    n_h = int(rng.integers(p["n_side_hoses"][0], p["n_side_hoses"][1] + 1))
    for i in range(n_h):
        side = -1 if i % 2 == 0 else 1
        r = _u(rng, p["hose_diameter"]) / 2
        zs = np.linspace(t + 0.1, H - t - 0.1, 9)
        x = np.full(9, side * (hw - t - r - 0.003))
        y = 0.745 + rng.uniform(-0.005, 0.005, 9)
        objs += _chain(f"hose_{i}", "hose", np.stack([x, y, zs], axis=1), r)

    # ---- front handrails on stand-offs from the seat tracks (attachable)
    hr = float(p["handrail_diameter"]) / 2
    ys = -float(p["handrail_standoff"])
    for name, x in (("left", -xp), ("centre", 0.0), ("right", xp)):
        L = _u(rng, p["handrail_length"])
        z0 = float(rng.uniform(t + 0.1, H - t - 0.1 - L))
        objs.append(_capsule(f"handrail_{name}", "handrail", [x, ys, z0], [x, ys, z0 + L], hr, True))
        for j, z in enumerate((z0 + 0.03, z0 + L - 0.03)):
            objs.append(
                _box(
                    f"handrail_{name}_standoff{j}",
                    "post",
                    [x - 0.01, ys, z - 0.01],
                    [x + 0.01, 0.0, z + 0.01],
                )
            )

    meta = {
        "frame": "rack",
        "seed": int(seed),
        "generator": {"preset": "iss-rack", **{k: p[k] for k in sorted(p)}},
        "entry": {
            "column": entry_col,
            "rows": [entry_row, entry_row + 1],
            "axis_point": [float(x_c), 0.0, float(z_c)],
            "cavity_z": [float(cavity_lo), float(cavity_hi)],
            "bar_id": "entry_bar",
            "bar_depth_along_axis": float(depth_along),
            "bar_offset": float(z_off),
        },
    }
    scene = Scene(objects=objs, base_pose=base, source=f"builtin:iss-rack?seed={int(seed)}", metadata=meta)
    from .toml_io import scene_to_toml_bytes

    scene.sha256 = hashlib.sha256(scene_to_toml_bytes(scene)).hexdigest()
    return scene
