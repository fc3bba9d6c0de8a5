"""``tendril scene`` subcommands: ``build`` and ``info``.

``register(subparsers)`` adds the ``scene`` command; each handler has the signature
``handler(args) -> int`` and raises ``scenes.SceneInputError`` for bad input (the main CLI
prints it as one line and exits 2).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from planner.options import BY_NAME, parse_value
from planner.output.atomic import check_output_path, make_parents


def cmd_build(args: argparse.Namespace) -> int:
    """Write a procedural scene to ``args.out`` (.toml/.glb/.stl/.obj), atomically; the location
    is checked before the scene is built, missing folders are created."""
    from scenes import SceneInputError, build_iss_rack, export_scene  # lazy: meshes and collision
    from scenes.export import EXPORT_EXTENSIONS

    if args.preset != "iss-rack":
        raise SceneInputError("--preset", "preset", f"expected iss-rack, got {args.preset!r}")
    out = Path(args.out)
    if out.suffix.lower() not in EXPORT_EXTENSIONS:
        raise SceneInputError(str(out), "--out", f"expected a file ending in {', '.join(EXPORT_EXTENSIONS)}")
    check_output_path(out, "--out")
    scene = build_iss_rack(int(args.seed))
    make_parents(out, "--out")
    export_scene(scene, out)
    print(f"wrote {out} ({len(scene.objects)} objects, seed {args.seed}, sha256 {scene.sha256[:12]})")
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    """Print the scene summary (objects, bounds, triangle count, attachable features)."""
    from scenes import format_scene_info, load_scene, parse_base_pose  # lazy: meshes and collision

    text = parse_value(BY_NAME["base_pose"], getattr(args, "base_pose", None))
    bp = parse_base_pose(text) if text is not None else None
    scene = load_scene(args.scene, units=args.units, base_pose=bp)
    print(format_scene_info(scene))
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``scene build`` and ``scene info`` to the main CLI's subparsers."""
    p = subparsers.add_parser("scene", help="build or inspect scenes", description="Build or inspect scenes.")
    sub = p.add_subparsers(dest="scene_command", required=True)
    b = sub.add_parser("build", help="write a procedural scene (.toml, .glb, .stl, .obj)",
                       description="Write a procedural scene to a file: the ISS rack of the given seed (the same "
                       "rack as builtin:iss-rack?seed=N) as a tendril-scene TOML, or as a mesh (.glb keeps object "
                       "names, kinds, attachable features and the robot base pose in its glTF extras; .stl/.obj "
                       "get a NAME.EXT.tendril.toml sidecar with the same). Metres.")
    b.add_argument("--preset", default="iss-rack", choices=["iss-rack"], help="procedural scene (default: iss-rack)")
    b.add_argument("--seed", type=int, default=0, help="seed of the procedural scene (default: 0)")
    b.add_argument("--out", required=True, metavar="FILE", help="scene file to write: .toml, .glb, .stl or .obj; "
                   "missing folders are created")
    b.set_defaults(func=cmd_build)
    i = sub.add_parser("info", help="print objects, bounds, triangle count, attachable features",
                       description="Print a scene's objects, bounds (m), triangle count, base pose and attachable "
                       "features.")
    i.add_argument("scene", help="scene: .toml, mesh, MoveIt .yaml, .urdf or builtin:iss-rack[?seed=N]")
    i.add_argument("--units", default="m", choices=["m", "mm"], help="units of a bare mesh file (default: m)")
    i.add_argument("--base-pose", default=None, metavar="X,Y,Z[,QX,QY,QZ,QW]",
                   help="robot base in m, quaternion x y z w (default: the scene's own, else the world origin)")
    i.set_defaults(func=cmd_info)
