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
    Cause,
    Claim,
    capable_claims,
    cause_fits,
    paper_claims,
    protocol,
    spread,
    verdict,
    worse,
)
from lorm.experiments.report import (
    MISSING_CAUSE,
    build_report,
    claim_fell,
    claim_stats,
    format_causes,
    load_results,
)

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
    monkeypatch.chdir(tmp_path)  # the page is the same from any working directory
    assert main(["experiment", "report", "--shipped", "--page", str(out)]) == 0
    page = out.read_text()
    assert page == (DOCS.parent / "REPRODUCTION.md").read_text()  # the committed page, exactly
    assert out.read_bytes() == (DOCS.parent / "REPRODUCTION.md").read_bytes()
    files = sorted(DOCS.glob("*.json"))
    assert files and all(f"| `docs/experiments/{p.name}` |" in page for p in files)
    for row in page.splitlines():  # a claim's verdict follows its experiment's number of seeds
        name = next((n for n in EXPERIMENTS if f"| {n}: `" in row), None)
        if name is None or "not run" in row:
            continue
        seeds = json.loads((DOCS / f"{name}.json").read_text())["seeds"]
        assert ("inconclusive (n=1)" in row) == (len(seeds) == 1), row
    straight = json.loads((DOCS / "straightness-heading-band.json").read_text())["rows"][0]
    mean, std = straight["relative_deviation@plain"], straight["std"]["relative_deviation@plain"]
    assert mean - std > 0.014  # worse than the paper's 1.4 % by more than the spread:
    line = next(x for x in page.splitlines() if "heading band 20 deg (the paper's)" in x)
    assert "| **not reproduced** |" in line and "straightness-heading-band: `relative" in line
    assert f"ours worse: by {100 * (mean - 0.014):.1f} points" in line  # by how much, computed
    table4 = json.loads((DOCS / "table4-symmetry.json").read_text())
    speed = next(r for r in table4["rows"] if r["variant"].startswith("no symm"))
    n, value = len(table4["seeds"]), f"{speed['mean_speed_mps@plain']:.3f}"
    spread = f" ± {speed['std']['mean_speed_mps@plain']:.3f}" if n > 1 else ""
    assert f"{value}{spread} m/s (n={n})" in page  # ours, from the file
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    assert main(["experiment", "report", "--results", str(bad), "--page", str(out)]) == 2
    assert "is not a results.json" in capsys.readouterr().err


def _verdicts(results) -> list[tuple[Claim, dict, str]]:
    judged = []
    for claim in paper_claims(HEIGHT) + capable_claims():
        stats = claim_stats(claim, results)
        judged.append((claim, stats, verdict(claim, stats, claim_fell(claim, results))))
    return judged


def test_every_claim_not_reproduced_or_inconclusive_has_a_cause_that_fits():
    results = load_results(sorted(DOCS.glob("*.json")))
    judged = _verdicts(results)
    open_claims = [(c, s, v) for c, s, v in judged if v not in ("reproduced", "not run")]
    assert len(open_claims) >= 30  # the shipped results leave many open: each needs its cause
    for claim, stats, text in open_claims:
        assert any(cause_fits(c.kind, text) for c in claim.causes), (claim.text, text)
        cell = format_causes(claim, stats, text, results)
        assert cell and cell != MISSING_CAUSE, claim.text
    page = (DOCS.parent / "REPRODUCTION.md").read_text()
    assert MISSING_CAUSE not in page
    header = next(x for x in page.splitlines() if x.startswith("| paper | claim |"))
    assert "| verdict | cause |" in header  # the causes have their own column


def test_a_cause_is_shown_only_beside_a_verdict_it_fits():
    col = "mean_speed_mps@plain"
    claim = Claim("T", "speed", "fig9-rsi-fsi", col, ("RSI",), 0.5, unit="m/s",
                  causes=(spread("seeds disagree"), worse(), protocol("ours differs so")))  # fmt: skip

    def cell(mean, std):
        rows = [{"variant": "RSI", "runs": 3, col: mean, "std": {col: std}, "falls@plain": 0}]
        results = {"fig9-rsi-fsi": (Path("x.json"), _results("fig9-rsi-fsi", rows))}
        stats = claim_stats(claim, results)
        text = verdict(claim, stats, claim_fell(claim, results))
        return text, format_causes(claim, stats, text, results)

    assert cell(0.40, 0.02) == (
        "not reproduced",
        "ours worse: by 0.100 m/s (20 %); protocol: ours differs so",
    )
    assert cell(0.49, 0.05) == (
        "inconclusive",
        "spread: worse by 0.010 m/s, within ± 0.050 m/s — seeds disagree; protocol: ours differs so",
    )
    assert cell(0.60, 0.01) == ("reproduced", "")
    lone = Claim("T", "speed", "fig9-rsi-fsi", col, ("RSI",), 0.5, causes=(spread(),))
    assert format_causes(lone, {"RSI": (0.4, 0.01, 3)}, "not reproduced", {}) == MISSING_CAUSE
    with pytest.raises(ValueError, match="unknown cause kind"):
        Cause("luck")
    with pytest.raises(ValueError, match="says what differs"):
        protocol("")


def test_falls_are_counted_in_the_cause():
    col, falls = "mean_speed_mps@uneven 2 cm", "falls@uneven 2 cm"
    rows = [{"variant": "fast", "runs": 3, col: 0.41, falls: 5 / 3,
             "std": {col: 0.03, falls: 1.5}, "episodes@uneven 2 cm": 9}]  # fmt: skip
    results = {"tables7-9-robustness": (Path("x.json"), _results("tables7-9-robustness", rows))}
    claim = next(c for c in paper_claims(HEIGHT) if c.text == "uneven, task fast: speed")
    stats = claim_stats(claim, results)
    text = verdict(claim, stats, claim_fell(claim, results))
    assert text == "not reproduced (falls)"
    cell = format_causes(claim, stats, text, results)
    assert "ours worse: 5 of 9 evaluation episodes fell" in cell and "protocol: our policy" in cell


def test_both_protocols_of_tables_8_to_10_are_on_the_page_each_labelled(tmp_path):
    own, slopes = EXPERIMENTS["tables8-9-own-condition"], EXPERIMENTS["tables7-9-robustness"]
    claims = [c for c in paper_claims(HEIGHT) + capable_claims() if c.source.startswith(
        ("Table 8", "Table 9", "Table 10"))]  # fmt: skip
    texts = {e: [c.text for c in claims if c.experiment == e] for e in (own.name, slopes.name)}
    assert texts[own.name] and set(texts[own.name]) <= set(texts[slopes.name])
    cols = [f"{m}@{c.label}" for c in own.conditions for m in own.metrics]
    rows = []
    for i, variant in enumerate(own.variants):
        rows.append({"variant": variant.label, "runs": 3, **{k: 0.5 + i for k in cols},
                     "std": {k: 0.01 for k in cols}, **{k: 0 for k in cols if k.startswith("falls")}})  # fmt: skip
    results = _results(own.name, rows)
    results["compute"] = {"backend": "local", "samples": 9 * 2_500_000, "train_wall_s": 4500.0,
                          "eval_wall_s": 120.0, "runs": [{}] * 9}  # fmt: skip
    path = tmp_path / "own.json"
    path.write_text(json.dumps(results))
    page = build_report(load_results([path]), HEIGHT)
    lines = page.splitlines()
    speed = [x for x in lines if x.startswith("| Table 8 | uneven, task fast: speed")]
    assert len(speed) == 2
    assert f"[{slopes.protocol}]" in speed[0] and "| not run |" in speed[0]
    assert f"[{own.protocol}]" in speed[1] and "| **reproduced** |" in speed[1]  # 0.5 > 0.453
    compute = next(x for x in lines if x.startswith(f"| {own.name} | 9 |"))
    assert "| 22,500,000 | 75.0 | 2.0 | 5,000 | local |" in compute  # its own timing
    assert f"| {slopes.name} | not run (6 planned) | 15,000,000 planned |" in page
    table10 = [x for x in lines if x.startswith("| Uneven terrains |")]
    assert len(table10) == 2 and own.protocol in table10[1] and "fast, uneven 2 cm" in table10[1]


def test_report_reads_your_results_and_writes_where_you_ask(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    col = "mean_speed_mps@plain"
    rows = [{"variant": "RSI", "runs": 3, col: 0.9, "std": {col: 0.01}},
            {"variant": "FSI", "runs": 3, col: 0.1, "std": {col: 0.01}}]  # fmt: skip
    mine = tmp_path / "runs" / "fig9-rsi-fsi" / "results.json"
    mine.parent.mkdir(parents=True)
    mine.write_text(json.dumps(_results("fig9-rsi-fsi", rows)))
    assert main(["experiment", "report", "--out", "runs"]) == 0
    page = (tmp_path / "runs" / "REPRODUCTION.md").read_text()  # beside the results, by default
    assert not (tmp_path / "docs").exists()
    listed = [x for x in page.splitlines() if x.startswith("| ") and "results.json" in x]
    assert len(listed) == 1 and "`runs/fig9-rsi-fsi/results.json`" in listed[0]  # only yours
    assert "RSI: 0.900 ± 0.010; FSI: 0.100 ± 0.010 m/s (n=3)" in page
    out = tmp_path / "merged.md"
    assert (
        main(["experiment", "report", "--out", "runs", "--merge-shipped", "--page", str(out)]) == 0
    )
    merged = out.read_text()
    assert "`docs/experiments/table4-symmetry.json`" in merged  # the shipped ones added
    assert "`docs/experiments/fig9-rsi-fsi.json`" not in merged  # yours win for fig9
    assert "RSI: 0.900 ± 0.010" in merged
    capsys.readouterr()
    assert main(["experiment", "report", "--out", "empty"]) == 2
    err = capsys.readouterr().err
    assert "--out empty: no results files" in err and "--merge-shipped" in err
    assert main(["experiment", "report", "--shipped", "--merge-shipped"]) == 2
    assert main(["experiment", "run", "fig9-rsi-fsi", "--shipped"]) == 2
