"""Every module path the README and docs/ cite (a backticked ``room/module.py``) exists, and
the public contract the README cites is in the repository (issue 22: docs cited modules
that had moved, and ../shared/spec/interfaces.md, which a clone does not have)."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", ROOT / "bench" / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def test_cited_modules_exist():
    missing = []
    for doc in DOCS:
        for path in re.findall(r"`((?:planner|scenes|tendril_model|bench|tests)/[A-Za-z0-9_/]*\.py)`", doc.read_text()):
            if not (ROOT / path).exists():
                missing.append(f"{doc.relative_to(ROOT)}: {path}")
    assert not missing, missing


def test_the_contract_is_in_the_repository():
    readme = (ROOT / "README.md").read_text()
    assert "`docs/interfaces.md`" in readme and "../shared/spec" not in readme
    contract = (ROOT / "docs" / "interfaces.md").read_text()
    for heading in ("## Command line: `tendril`", "### `plan.json`", "## Additions", "### `tendril batch`"):
        assert heading in contract
