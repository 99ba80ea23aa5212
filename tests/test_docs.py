"""The repository carries its own design: no tracked file cites a document outside it (the
design notes the project started from), and the docs that code comments cite exist."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUTSIDE = re.compile(rb"(?:DESIGN|FACTS)\.md|\.\./shared")
"""Citations of documents that live outside the repository."""

SECTION = re.compile(r'docs/architecture\.md,? "([^"]+)"')


def _tracked() -> list[str]:
    out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    return [p for p in out.decode().split("\0") if p and (ROOT / p).is_file()]


def _citing(paths: list[str]) -> list[str]:
    return sorted(p for p in paths if OUTSIDE.search((ROOT / p).read_bytes()))


def test_no_tracked_file_cites_an_outside_document() -> None:
    tracked = _tracked()
    assert "docs/architecture.md" in tracked
    assert _citing(tracked) == []


def test_every_cited_architecture_section_exists() -> None:
    """``docs/architecture.md, "Section"`` in code and docs names a real heading."""
    doc = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    headings = {m.group(1).strip() for m in re.finditer(r"^#{2,4} (.+)$", doc, re.MULTILINE)}
    cited: dict[str, str] = {}
    for p in _tracked():
        if p.endswith((".py", ".md", ".toml")) and p != "tests/test_docs.py":
            text = re.sub(r"\s*\n\s*(?:#\s*)?", " ", (ROOT / p).read_text(encoding="utf-8"))
            for m in SECTION.finditer(text):
                cited.setdefault(m.group(1), p)
    assert cited, "no file cites a section"
    missing = {s: p for s, p in cited.items() if not any(h.startswith(s) for h in headings)}
    assert missing == {}
