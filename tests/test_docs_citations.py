"""Every citation in the code resolves inside the repository.

Code and tests may cite ``docs/<page>.md`` and ``docs/<page>.md#<anchor>``; the page must exist and, when an
anchor is given, have a heading with that GitHub-style anchor (see docs/README.md#conventions). They must not
cite issue numbers or the team's reference folder outside the repository: a successor can open neither.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
SCANNED_DIRS = ("amosctl", "tests", "benchmarks")
SCANNED_SUFFIXES = (".py", ".toml")
EXTRA_FILES = ("pyproject.toml",)
SELF = Path(__file__).resolve()

# Built from pieces so that this file's own source does not match them.
_FORBIDDEN = {
    "issue number": re.compile(r"\bissues?\s*#?\s*\d+", re.IGNORECASE),
    "path outside the repository": re.compile(r"\.\./" + "shared|" + "shared/" + "reference", re.IGNORECASE),
    "reference file outside the repository": re.compile(
        "|".join(
            re.escape(name + ".md")
            for name in (
                "amos2-original-" + "implementation",
                "sim-" + "mujoco",
                "logging-" + "mcap",
                "terrain-" + "classification",
                "runtime-" + "anchors",
            )
        ),
        re.IGNORECASE,
    ),
    "notes outside the repository": re.compile(
        r"measured " + r"notes|reference " + r"(?:notes|section)|notes,? " + r"section|\u00a7", re.IGNORECASE
    ),
}
_DOCS_CITATION = re.compile(r"(?<![\w/.-])docs/([\w./-]*?\.md)(?:#([\w-]+))?")
_FENCE = re.compile(r"^\s*(```|~~~)")
_HEADING = re.compile(r"^\s{0,3}#{1,6}\s+(.*?)\s*#*\s*$")


def github_anchor(heading: str) -> str:
    """GitHub's anchor of a heading: markup and punctuation dropped, lower case, spaces -> '-'."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link keeps its text
    text = re.sub(r"<[^>]+>", "", text).strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors_of(page: Path) -> set[str]:
    """All heading anchors of a markdown page (duplicates get GitHub's -1, -2, ... suffixes)."""
    seen: dict[str, int] = {}
    anchors: set[str] = set()
    in_fence = False
    for line in page.read_text(encoding="utf-8").splitlines():
        if _FENCE.match(line):
            in_fence = not in_fence
            continue
        match = None if in_fence else _HEADING.match(line)
        if match:
            slug = github_anchor(match.group(1))
            count = seen.get(slug, 0)
            seen[slug] = count + 1
            anchors.add(slug if count == 0 else f"{slug}-{count}")
    return anchors


def problems_in(text: str, docs: Path = DOCS, forbidden: bool = True) -> list[tuple[int, str]]:
    """(line number, what is wrong) for every bad citation in ``text`` (``forbidden=False``: links only)."""
    found: list[tuple[int, str]] = []
    anchor_cache: dict[Path, set[str]] = {}
    for number, line in enumerate(text.splitlines(), start=1):
        for what, pattern in _FORBIDDEN.items() if forbidden else ():
            for match in pattern.finditer(line):
                found.append((number, f"{what}: {match.group(0)!r}"))
        for match in _DOCS_CITATION.finditer(line):
            page_name, anchor = match.group(1), match.group(2)
            page = docs / page_name
            if not page.is_file():
                found.append((number, f"no such page: docs/{page_name}"))
                continue
            if anchor:
                if page not in anchor_cache:
                    anchor_cache[page] = anchors_of(page)
                if anchor not in anchor_cache[page]:
                    found.append((number, f"no heading #{anchor} in docs/{page_name}"))
    return found


def scanned_files() -> list[Path]:
    files = [ROOT / name for name in EXTRA_FILES if (ROOT / name).is_file()]
    for directory in SCANNED_DIRS:
        for path in sorted((ROOT / directory).rglob("*")):
            if path.suffix in SCANNED_SUFFIXES and path.is_file() and path.resolve() != SELF:
                files.append(path)
    return files


def test_the_scanner_flags_planted_bad_citations(tmp_path: Path) -> None:
    (tmp_path / "page.md").write_text(
        "# Servo model\n\n## Foot contact (lpz, 2013)\n\n```\n# not a heading\n```\n", encoding="utf-8"
    )
    planted = "\n".join(
        [
            "# fine: docs/page.md and docs/page.md#servo-model and docs/page.md#foot-contact-lpz-2013",
            "# the embedded default body (" + "issue 3)",
            "# see ../" + "shared/notes and " + "shared/" + "reference/notes",
            "# see the " + "sim-mujoco" + ".md notes",
            "# see docs/missing.md",
            "# see docs/page.md#no-such-section",
            "# see docs/page.md#not-a-heading",
            "# (measured " + "notes, section 0.3) and (reference " + "section 4)",
        ]
    )
    flagged = problems_in(planted, docs=tmp_path)
    assert [line for line, _ in flagged] == [2, 3, 3, 4, 5, 6, 7, 8, 8], flagged
    assert problems_in("docs/page.md#servo-model (Figure A2; KOH)", docs=tmp_path) == []


def test_github_anchor() -> None:
    assert github_anchor("Forward-model calibration") == "forward-model-calibration"
    assert github_anchor("Simulated body (lpz)") == "simulated-body-lpz"
    assert github_anchor("`amosctl recover`, step 2.5") == "amosctl-recover-step-25"


@pytest.mark.parametrize("page", sorted(p.name for p in DOCS.glob("*.md")))
def test_docs_pages_cite_only_existing_pages(page: str) -> None:
    text = (DOCS / page).read_text(encoding="utf-8").replace("](", "](docs/")
    problems = problems_in(text, forbidden=False)
    assert not problems, problems


def test_code_citations_resolve() -> None:
    problems = [
        f"{path.relative_to(ROOT)}:{line}: {what}"
        for path in scanned_files()
        for line, what in problems_in(path.read_text(encoding="utf-8", errors="replace"))
    ]
    assert not problems, "unresolvable citations:\n" + "\n".join(problems)
