"""The in-repo snapshot of ../shared test data equals ../shared wherever that is present."""

import hashlib
from pathlib import Path

import pytest

SNAPSHOT = Path(__file__).resolve().parent / "data" / "shared"
SHARED = Path(__file__).resolve().parents[2] / "shared"


def _digests(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file() and p.name != "README.md"}


@pytest.mark.parametrize("part", ["vectors", "external/motion_bench_maker", "external/opencr_mujoco_sysid",
                                  "data/real"])
def test_snapshot_matches_shared(part: str) -> None:
    snap = _digests(SNAPSHOT / part)
    assert snap, f"the snapshot {SNAPSHOT / part} is empty"
    if not (SHARED / part).is_dir():
        return  # a checkout without ../shared (a plain clone elsewhere): the snapshot is the reference
    assert snap == _digests(SHARED / part), f"tests/data/shared/{part} differs from ../shared/{part}; re-copy it"
