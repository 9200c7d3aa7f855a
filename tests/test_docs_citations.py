"""The repo explains itself: every document a file cites is in the repository, and every cited section exists.

Code, tests and the README cite docs/paper.md by section (``§1.3``, ``§9 #16``), docs/clients.md by item
(``§3C-11``) and the other docs by heading (``docs/architecture.md "Hover score"``).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCANNED = ["README.md", "pyproject.toml", "Makefile", "controllers", "sim_vehicle", "link", "gcs", "tests",
           "bench"]
SUFFIXES = {".py", ".md", ".toml", ""}
# design documents that used to live outside the repository
OUTSIDE = re.compile(r"(?<![\w/.-])(PAPER_SPEC|DESIGN\.md|MAVLINK_CLIENTS|HIL\.md|STYLE\.md|PX4_SITL)"
                     r"|\.\./shared")
DOC_REF = re.compile(r"\bdocs/([\w-]+\.md)")
SECTION = re.compile(r"docs/(paper|architecture|hil|style|px4-sitl|mavlink-profile)\.md "
                     r"§(\d+(?:\.\d+)?)(?:-(\d+))?(?: #(\d+))?")
CLIENT_ITEM = re.compile(r"docs/clients\.md §3([A-F])(?:[-.](\d+))?")
HEADING = re.compile(r"docs/([\w-]+\.md)(?:'s)?,? \(?\"([^\"]+)\"")


def _files() -> list[Path]:
    out: list[Path] = []
    for name in SCANNED:
        p = ROOT / name
        if p.is_file():
            out.append(p)
        elif p.is_dir():
            out += [f for f in p.rglob("*") if f.is_file() and f.suffix in SUFFIXES
                    and "__pycache__" not in f.parts and "schemas" not in f.parts]
    me = Path(__file__).resolve()  # this file spells out the patterns it looks for
    return [f for f in out if f.resolve() != me]


def _headings(text: str) -> list[str]:
    return [re.sub(r"^#+\s*", "", ln).strip() for ln in text.splitlines() if ln.startswith("#")]


def _lines() -> list[tuple[str, int, str]]:
    rows = []
    for f in _files():
        for n, line in enumerate(f.read_text(errors="replace").splitlines(), 1):
            rows.append((str(f.relative_to(ROOT)), n, line))
    return rows


LINES = _lines()
DOCS = {p.name: p.read_text() for p in (ROOT / "docs").glob("*.md")}


def test_the_scan_sees_the_tree() -> None:
    # guards the test itself: an empty scan would pass everything below
    assert len({path for path, _, _ in LINES}) > 100
    assert {"architecture.md", "paper.md", "clients.md", "hil.md", "mavlink-profile.md"} <= set(DOCS)


def test_nothing_cites_a_document_outside_the_repo() -> None:
    bad = [f"{p}:{n}: {line.strip()[:80]}" for p, n, line in LINES if OUTSIDE.search(line)]
    assert bad == []


def test_every_cited_doc_exists() -> None:
    bad = [f"{p}:{n}: docs/{m.group(1)}" for p, n, line in LINES for m in DOC_REF.finditer(line)
           if m.group(1) not in DOCS]
    assert bad == []


@pytest.mark.parametrize("doc", sorted(DOCS))
def test_docs_cite_only_docs_that_exist(doc: str) -> None:
    assert [m.group(1) for m in DOC_REF.finditer(DOCS[doc]) if m.group(1) not in DOCS] == []
    assert OUTSIDE.search(DOCS[doc]) is None


def test_every_cited_section_exists() -> None:
    bad = []
    for p, n, line in LINES:
        for m in SECTION.finditer(line):
            heads = _headings(DOCS[f"{m.group(1)}.md"])
            for sec in filter(None, (m.group(2), m.group(3))):
                if not any(h.startswith((f"{sec} ", f"{sec}.")) for h in heads):
                    bad.append(f"{p}:{n}: docs/{m.group(1)}.md §{sec}")
            if m.group(4) and not re.search(rf"^\| {m.group(4)} \|", DOCS[f"{m.group(1)}.md"], re.M):
                bad.append(f"{p}:{n}: docs/{m.group(1)}.md §9 #{m.group(4)}")
        for m in CLIENT_ITEM.finditer(line):
            text = DOCS["clients.md"]
            if not re.search(rf"^### 3{m.group(1)}\. ", text, re.M):
                bad.append(f"{p}:{n}: docs/clients.md §3{m.group(1)}")
            if m.group(2) and not re.search(rf"^{m.group(2)}\. ", text, re.M):
                bad.append(f"{p}:{n}: docs/clients.md item {m.group(2)}")
    assert bad == []


def test_every_cited_heading_exists() -> None:
    bad = [f"{p}:{n}: docs/{m.group(1)} \"{m.group(2)}\""
           for p, n, line in LINES for m in HEADING.finditer(line)
           if m.group(1) in DOCS and m.group(2) not in _headings(DOCS[m.group(1)])
           and f"**{m.group(2)}" not in DOCS[m.group(1)]]
    assert bad == []


def test_the_checks_can_fail() -> None:
    # known-bad citations are caught by the same patterns
    assert OUTSIDE.search("see PAPER_SPEC §1.3") and OUTSIDE.search("(DESIGN.md)")
    assert OUTSIDE.search("docs/paper.md §1.3") is None
    m = SECTION.search("docs/paper.md §12.4")
    assert m is not None and not any(h.startswith(("12.4 ", "12.4.")) for h in _headings(DOCS["paper.md"]))
