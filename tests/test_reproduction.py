"""The claims table maps every claim to a real experiment column, the verdict rule does what the
page says, and the page is built from results files only ("not run" where they are missing)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from lorm.cli import main
from lorm.experiments import EXPERIMENTS
from lorm.experiments.claims import (
    MIN_SEEDS,
    UNMEASURED,
    Claim,
    capable_claims,
    paper_claims,
    verdict,
)
from lorm.experiments.report import build_report, load_results

HEIGHT = 0.4651
DOCS = Path(__file__).resolve().parents[1] / "docs" / "experiments"


def _columns(name: str) -> set[str]:
    exp = EXPERIMENTS[name]
    cols = {f"{m}@{c.label}" for c in exp.conditions for m in exp.metrics}
    return cols | {f"{k}@{p}" for k in exp.curves for p in ("training", "final")}


@pytest.mark.parametrize("claim", paper_claims(HEIGHT) + capable_claims(), ids=lambda c: c.text)
def test_every_claim_reads_a_column_and_variants_of_its_experiment(claim):
    assert claim.experiment in EXPERIMENTS
    assert claim.column in _columns(claim.experiment)
    labels = {v.label for v in EXPERIMENTS[claim.experiment].variants}
    assert claim.all_variants and set(claim.all_variants) <= labels
    assert claim.better in ("higher", "lower")
    assert (claim.paper is not None) == (claim.kind == "value")


def test_every_quantitative_table_and_figure_has_a_claim():
    """Tables 4-10 and Figs. 7-14, 20-22 of the paper (Figs. 15-19 are pictures of the robot)."""
    found = set()
    sources = [c.source for c in paper_claims(HEIGHT) + capable_claims()]
    for source in sources + [source for source, _ in UNMEASURED]:
        for kind, first, last in re.findall(r"(Table|Figs?)\.? (\d+)(?:-(\d+))?", source):
            kind = "Table" if kind == "Table" else "Fig"
            found |= {(kind, n) for n in range(int(first), int(last or first) + 1)}
    wanted = {("Table", n) for n in range(4, 11)}
    wanted |= {("Fig", n) for n in [*range(7, 15), 20, 21, 22]}
    assert wanted <= found, sorted(wanted - found)


def test_the_verdict_rule():
    value = Claim("T", "speed", "x", "mean_speed_mps@plain", ("a",), 0.5)
    low = Claim("T", "dev", "x", "max_lateral_deviation_m@plain", ("a",), 0.3, better="lower")
    order = Claim("T", "a > b", "x", "mean_speed_mps@plain", pairs=(("a", "b"),))
    n = MIN_SEEDS
    assert verdict(value, {}) == "not run"
    assert verdict(value, {"a": (None, None, 3)}) == "not run"
    assert verdict(value, {"a": (0.9, None, 1)}) == "inconclusive (n=1)"
    assert verdict(value, {"a": (0.6, 0.05, n)}) == "reproduced"
    assert verdict(value, {"a": (0.52, 0.05, n)}) == "inconclusive"  # within the spread
    assert verdict(value, {"a": (0.40, 0.05, n)}) == "not reproduced"
    assert verdict(low, {"a": (0.2, 0.05, n)}) == "reproduced"
    assert verdict(low, {"a": (0.5, 0.05, n)}) == "not reproduced"
    assert verdict(order, {"a": (0.6, 0.02, n), "b": (0.5, 0.02, n)}) == "reproduced"
    assert verdict(order, {"a": (0.6, 0.06, n), "b": (0.5, 0.06, n)}) == "inconclusive"
    assert verdict(order, {"a": (0.4, 0.02, n), "b": (0.5, 0.02, n)}) == "not reproduced"
    assert verdict(order, {"a": (0.6, 0.02, n), "b": (0.5, 0.02, 2)}) == "inconclusive (n=2)"
    assert verdict(order, {"a": (0.6, 0.02, n)}) == "not run"
    # a walk cut short by a fall: a value claim is not reproduced, an order claim inconclusive
    assert verdict(low, {"a": (0.2, 0.05, n)}, fell=True) == "not reproduced (falls)"
    assert (
        verdict(order, {"a": (0.6, 0.02, n), "b": (0.5, 0.02, n)}, True) == "inconclusive (falls)"
    )
    assert verdict(value, {"a": (0.9, None, 1)}, fell=True) == "inconclusive (n=1)"
    falls = Claim("T", "no fall", "x", "falls@plain", ("a",), 0.0, better="lower")
    assert verdict(falls, {"a": (1.0, 0.0, n)}, fell=True) == "not reproduced"  # judged as ever


def _results(name: str, rows: list[dict], seeds=(0, 1, 2)) -> dict:
    return {"experiment": name, "seeds": list(seeds), "total_steps": 1000, "rows": rows}


def test_the_page_judges_measured_claims_and_says_not_run_for_the_rest(tmp_path):
    col = "mean_speed_mps@plain"
    rows = [
        {"variant": "RSI", "runs": 3, col: 0.60, "std": {col: 0.01}},
        {"variant": "FSI", "runs": 3, col: 0.50, "std": {col: 0.01}},
    ]
    path = tmp_path / "fig9.json"
    path.write_text(json.dumps(_results("fig9-rsi-fsi", rows)))
    page = build_report(load_results([path]), HEIGHT)
    line = next(x for x in page.splitlines() if "RSI outperforms FSI" in x)
    assert "RSI: 0.600 ± 0.010; FSI: 0.500 ± 0.010 m/s (n=3)" in line and "**reproduced**" in line
    line = next(x for x in page.splitlines() if "RSI: more reward in training" in x)
    assert "not in its results file" in line and "| not run |" in line
    line = next(x for x in page.splitlines() if "tracking 0.313 m/s with symmetrization" in x)
    assert "| not run | not run |" in line  # no results file for fig11: nothing invented
    assert "ours 0.4651 m" in page and "## Capable environments (Table 10)" in page


def test_report_from_the_shipped_results_files(tmp_path, capsys, monkeypatch):
    out = tmp_path / "REPRODUCTION.md"
    monkeypatch.chdir(DOCS.parents[1])  # the page names the files as the command was given them
    files = [f"docs/experiments/{p.name}" for p in sorted(DOCS.glob("*.json"))]
    assert files
    assert main(["experiment", "report", "--results", *files, "--page", str(out)]) == 0
    page = out.read_text()
    assert page == (DOCS.parent / "REPRODUCTION.md").read_text()  # the committed page is current
    for row in page.splitlines():  # a claim's verdict follows its experiment's number of seeds
        name = next((n for n in EXPERIMENTS if f"| {n}: `" in row), None)
        if name is None or "not run" in row:
            continue
        seeds = json.loads((DOCS / f"{name}.json").read_text())["seeds"]
        assert ("inconclusive (n=1)" in row) == (len(seeds) == 1), row
    straight = json.loads((DOCS / "straightness-heading-band.json").read_text())["rows"][0]
    mean, std = straight["relative_deviation@plain"], straight["std"]["relative_deviation@plain"]
    assert mean - std > 0.014  # worse than the paper's 1.4 % by more than the spread:
    assert "| **not reproduced** | straightness-heading-band: `relative_deviation@plain` |" in page
    table4 = json.loads((DOCS / "table4-symmetry.json").read_text())
    speed = next(r for r in table4["rows"] if r["variant"].startswith("no symm"))
    n, value = len(table4["seeds"]), f"{speed['mean_speed_mps@plain']:.3f}"
    spread = f" ± {speed['std']['mean_speed_mps@plain']:.3f}" if n > 1 else ""
    assert f"{value}{spread} m/s (n={n})" in page  # ours, from the file
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    assert main(["experiment", "report", "--results", str(bad), "--page", str(out)]) == 2
    assert "is not a results.json" in capsys.readouterr().err
