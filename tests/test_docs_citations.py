"""Every source the code cites is in the repository: each "FACTS §N" has its section in
docs/FACTS.md, and each "Eq. N", "Table N", "Fig. N" of the LORM paper has its entry in
docs/PAPER.md. Text only, no simulation."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FACTS = ROOT / "docs" / "FACTS.md"
PAPER = ROOT / "docs" / "PAPER.md"
TEXT_SUFFIXES = {".py", ".md", ".toml", ".json", ".txt", ".rst", ".yaml", ".yml"}


def _text_files(*parts: str):
    for part in parts:
        path = ROOT / part
        files = [path] if path.is_file() else sorted(path.rglob("*"))
        for f in files:
            if f.is_file() and f.suffix in TEXT_SUFFIXES and f not in (FACTS, PAPER):
                yield f


def _citations(pattern: re.Pattern, parts: tuple[str, ...]):
    """(file:line, match) for every match of ``pattern`` in the text files under ``parts``."""
    for f in _text_files(*parts):
        for n, line in enumerate(f.read_text(encoding="utf-8").splitlines(), 1):
            for m in pattern.finditer(line):
                yield f"{f.relative_to(ROOT)}:{n}", m


# --- FACTS -----------------------------------------------------------------------------------------
# "§N" appears in this repository only as a FACTS section ("FACTS §0, §1a", "FACTS §1-§3",
# "§4b"); "§6.6" is item 6 of §6.
SECTION = re.compile(r"§(\d+[a-z]?)(?:\.(\d+))?")
FACTS_HEADING = re.compile(r"^#+ §(\d+[a-z]?)\.", re.MULTILINE)
FACTS_PARTS = ("src", "bench", "tests", "docs", "README.md")


def _facts_sections() -> dict[str, str]:
    """Section id -> its text (up to the next heading of any level)."""
    text = FACTS.read_text(encoding="utf-8")
    heads = list(FACTS_HEADING.finditer(text))
    return {
        h.group(1): text[h.end() : heads[i + 1].start() if i + 1 < len(heads) else len(text)]
        for i, h in enumerate(heads)
    }


def test_facts_has_every_source_section():
    # The numbering of the source sheet: §0 .. §7 with these sub-sections.
    expected = {"0", "1", "1a", "1b", "1c", "1d", "2", "3", "4", "4a", "4b", "4c", "5", "6", "7"}
    assert set(_facts_sections()) == expected


def test_every_facts_citation_has_its_section():
    sections = _facts_sections()
    missing = []
    found = 0
    for where, m in _citations(SECTION, FACTS_PARTS):
        found += 1
        section, item = m.group(1), m.group(2)
        if section not in sections:
            missing.append(f"{where}: §{section}")
        elif item is not None and not re.search(rf"^{item}\. ", sections[section], re.MULTILINE):
            missing.append(f"{where}: §{section}.{item} (no item {item} in §{section})")
    assert found > 50  # the scan sees the citations at all
    assert not missing, "FACTS sections cited but not in docs/FACTS.md:\n" + "\n".join(missing)


# --- paper -----------------------------------------------------------------------------------------
# Singular forms take one number or a range ("Eq. 19-27", "Fig. 12(a)", "Eq. 19a"); plural forms a
# list ("Figs. 5, 13, 14, 20-22", "Figs. 10 and 12"). "Eq. 25, 12 controlled joints" is Eq. 25 only.
_NUM = r"\d+[a-z]?(?:\([a-z]\))?"
_RANGE = rf"{_NUM}(?:\s*[-–]\s*{_NUM})?"
PAPER_CITATION = re.compile(
    rf"\b(?:(?P<one>Eq|Table|Fig)\.?\s*\(?(?P<single>{_RANGE})"
    rf"|(?P<many>Eqs|Tables|Figs)\.?\s*(?P<list>{_RANGE}(?:\s*(?:,|and)\s*{_RANGE})*))"
)
PAPER_HEADING = re.compile(r"^### (Eq|Table|Fig)\.? (\d+)(?:–(\d+))?", re.MULTILINE)
PAPER_PARTS = ("src", "bench", "tests")
KIND = {"Eq": "Eq", "Eqs": "Eq", "Table": "Table", "Tables": "Table", "Fig": "Fig", "Figs": "Fig"}


def _numbers(text: str) -> list[int]:
    out = []
    for part in re.split(r"\s*(?:,|and)\s*", text.strip()):
        ends = [int(re.match(r"\d+", e).group()) for e in re.split(r"\s*[-–]\s*", part) if e]
        out.extend(range(ends[0], ends[-1] + 1))
    return out


def _paper_entries() -> set[tuple[str, int]]:
    entries = set()
    for h in PAPER_HEADING.finditer(PAPER.read_text(encoding="utf-8")):
        first = int(h.group(2))
        last = int(h.group(3)) if h.group(3) else first
        entries.update((h.group(1), n) for n in range(first, last + 1))
    return entries


@pytest.mark.parametrize(
    "text, expected",
    [
        ("paper Eq. 19-27", [("Eq", n) for n in range(19, 28)]),
        ("Eq. 25, 12 controlled joints", [("Eq", 25)]),
        ("Eq. 19b)", [("Eq", 19)]),
        ("Figs. 5, 13, 14, 20-22", [("Fig", n) for n in (5, 13, 14, 20, 21, 22)]),
        ("Figs. 10 and 12", [("Fig", 10), ("Fig", 12)]),
        ("Fig. 12(a)", [("Fig", 12)]),
        ("Tables 6-9", [("Table", n) for n in (6, 7, 8, 9)]),
    ],
)
def test_paper_citation_parser(text, expected):
    got = []
    for m in PAPER_CITATION.finditer(text):
        kind = KIND[m.group("one") or m.group("many")]
        got.extend((kind, n) for n in _numbers(m.group("single") or m.group("list")))
    assert got == expected


def test_every_paper_citation_has_its_entry():
    entries = _paper_entries()
    missing = []
    found = 0
    for where, m in _citations(PAPER_CITATION, PAPER_PARTS):
        kind = KIND[m.group("one") or m.group("many")]
        for n in _numbers(m.group("single") or m.group("list")):
            found += 1
            if (kind, n) not in entries:
                missing.append(f"{where}: {kind}. {n}")
    assert found > 100  # the scan sees the citations at all
    assert not missing, "paper items cited but not in docs/PAPER.md:\n" + "\n".join(missing)


def test_repository_names_no_outside_sources():
    """The code and docs point at docs/FACTS.md and docs/PAPER.md, not at files outside the repo."""
    outside = [
        f"{where}: {m.group()}"
        for where, m in _citations(
            re.compile(r"shared/(?:darwin-op|paper)/"),
            ("src", "bench", "tests", "docs", "README.md"),
        )
        if not where.startswith("tests/test_docs_citations.py")
    ]
    assert not outside, "\n".join(outside)
