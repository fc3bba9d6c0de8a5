"""``tendril verify DIR``: re-check a plan folder from its schedule.csv alone (interfaces.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

from planner.options import BY_NAME, parse_value, scene_source

EXIT_OK, EXIT_REJECTED = 0, 1


def cmd_verify(args: argparse.Namespace) -> int:
    from planner.core.verify import verify_folder  # lazy: the model and the collision world
    from scenes.loaders import parse_base_pose

    text = parse_value(BY_NAME["base_pose"], args.base_pose)
    pose = parse_base_pose(text) if text is not None else None
    independent_ok = _independent(Path(args.dir)) if args.independent else True
    verdict = verify_folder(Path(args.dir), scene_spec=scene_source(args.scene) if args.scene else None,
                            base_pose=pose)
    print(verdict.text())
    return EXIT_OK if verdict.ok and independent_ok else EXIT_REJECTED


def _independent(folder: Path) -> bool:
    """Run and print the independent second check (planner/independent/; always against the
    plan's recorded scene and base pose); whether it passed."""
    from planner.core.errors import PlanInputError
    from planner.independent.check import check_folder  # lazy: scipy's integrator and fcl
    from planner.independent.errors import IndependentInputError

    try:
        verdict = check_folder(folder)
    except IndependentInputError as exc:
        raise PlanInputError(str(exc)) from None
    print(verdict.text())
    return verdict.ok


def register(sub) -> None:
    """Add ``tendril verify``."""
    v = sub.add_parser("verify", help="re-check a plan folder from its schedule.csv alone",
                       description="Re-check a plan folder from its schedule.csv alone: counts -> tendon lengths "
                       "-> shape -> collision at a finer resolution than the plan, limits, rates. Exit 0 pass, "
                       "1 fail.")
    v.add_argument("dir", metavar="DIR", help="plan folder")
    v.add_argument("--scene", default=None, help="scene to check against (default: the plan's)")
    v.add_argument("--base-pose", default=None, metavar="X,Y,Z[,QX,QY,QZ,QW]",
                   help="robot base in m, quaternion x y z w (default: the plan's)")
    v.add_argument("--independent", action="store_true",
                   help="also run the independent second check (its own kinematics, python-fcl distances and "
                   "limits; slower); pass only if both pass")
    v.set_defaults(func=cmd_verify)
