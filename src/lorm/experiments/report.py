"""``lorm experiment report``: docs/REPRODUCTION.md, a verdict on every claim of the paper.

The page is generated from results files only (``OUT/NAME/results.json`` of ``lorm experiment
run``, or their copies in docs/experiments/): the paper's number, ours as mean ± std over training
seeds with their count n, and the verdict of :func:`lorm.experiments.claims.verdict`. A claim
whose experiment has no results file, or whose variant or metric is missing from it, says "not
run". Nothing on the page is typed in by hand except the paper's numbers, which live in
:mod:`lorm.experiments.claims`.
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

from lorm.experiments.claims import (
    CAPABLE_ENVIRONMENTS,
    PAPER_HEIGHT_M,
    RULE,
    UNMEASURED,
    Claim,
    capable_claims,
    paper_claims,
    verdict,
)
from lorm.utils import atomic_write_text

Stats = dict[str, tuple[float | None, float | None, int]]


def load_results(paths: Sequence[Path]) -> dict[str, tuple[Path, dict]]:
    """The results files by experiment name (a later file wins for the same experiment)."""
    found: dict[str, tuple[Path, dict]] = {}
    for path in paths:
        try:
            results = json.loads(Path(path).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise ValueError(f"cannot read results file {path}: {exc}") from exc
        if not isinstance(results, dict) or "experiment" not in results or "rows" not in results:
            raise ValueError(f"{path} is not a results.json of `lorm experiment run`")
        found[results["experiment"]] = (Path(path), results)
    return found


def claim_stats(claim: Claim, results: dict[str, tuple[Path, dict]]) -> Stats:
    """(mean, std, n) of the claim's column for each of its variants, times ``claim.scale``;
    variants without a finished run or without the column are left out."""
    if claim.experiment not in results:
        return {}
    rows = {row["variant"]: row for row in results[claim.experiment][1]["rows"]}
    stats: Stats = {}
    for variant in claim.all_variants:
        row = rows.get(variant)
        if row is None or not row.get("runs") or row.get(claim.column) is None:
            continue
        std = row.get("std", {}).get(claim.column)
        stats[variant] = (
            row[claim.column] * claim.scale,
            None if std is None else std * claim.scale,
            int(row["runs"]),
        )
    return stats


def _number(claim: Claim, value: float, like: float | None = None) -> str:
    """A value as the page prints it, with the decimals that suit ``like`` (default: itself)."""
    metric = claim.column.split("@")[0]
    like = value if like is None else like
    if metric in ("relative_deviation", "tracking_accuracy") and claim.scale == 1.0:
        return f"{100 * value:.1f} %"
    if metric == "falls":
        return f"{value:.2g}"
    if abs(like) >= 10:
        return f"{value:.1f}"
    return f"{value:.4f}" if abs(like) < 0.1 and like != 0 else f"{value:.3f}"


def _spread(claim: Claim, stats: tuple[float | None, float | None, int]) -> str:
    mean, std, _ = stats
    text = _number(claim, mean)
    if std is not None:
        std_text = _number(claim, std, like=mean).removesuffix(" %")
        text = text.removesuffix(" %") + f" ± {std_text}" + (" %" if text.endswith("%") else "")
    return text


def _unit(claim: Claim) -> str:
    return f" {claim.unit}" if claim.unit else ""


def format_ours(claim: Claim, stats: Stats, results: dict | None = None) -> str:
    """Our numbers for a claim: mean ± std (n) of each variant it reads."""
    if not stats:
        ran = results is not None and claim.experiment in results
        return "not in its results file" if ran else "not run"
    n = min(s[2] for s in stats.values())
    if claim.kind == "value":
        if claim.variants[0] not in stats:
            return "not run"
        return f"{_spread(claim, stats[claim.variants[0]])}{_unit(claim)} (n={n})"
    parts = [
        f"{v}: {_spread(claim, stats[v]) if v in stats else 'not run'}" for v in claim.all_variants
    ]
    return "; ".join(parts) + f"{_unit(claim)} (n={n})"


def format_paper(claim: Claim) -> str:
    if claim.paper_text:
        return claim.paper_text
    if claim.paper is None:
        return "-"
    return f"{_number(claim, claim.paper)}{_unit(claim)}"


def _verdict_cell(text: str) -> str:
    return f"**{text}**" if _kind(text) in ("reproduced", "not reproduced") else text


def claim_fell(claim: Claim, results: dict[str, tuple[Path, dict]]) -> bool:
    """Whether an evaluation episode of one of the claim's variants fell under its condition."""
    if claim.experiment not in results or "@" not in claim.column:
        return False
    falls = "falls@" + claim.column.split("@", 1)[1]
    rows = {row["variant"]: row for row in results[claim.experiment][1]["rows"]}
    return any((rows.get(v) or {}).get(falls) for v in claim.all_variants)


def _kind(verdict_text: str) -> str:
    """The verdict without its qualifier (n=..., falls), as the summary counts it."""
    return verdict_text.split(" (", 1)[0]


def build_report(results: dict[str, tuple[Path, dict]], height_m: float) -> str:
    """The page's Markdown."""
    claims = paper_claims(height_m) + capable_claims()
    judged = [(c, claim_stats(c, results)) for c in claims]
    verdicts = [verdict(c, s, claim_fell(c, results)) for c, s in judged]
    counts = Counter(_kind(v) for v in verdicts)
    lines = [
        "# Reproduction of the paper's claims",
        "",
        "Generated by `lorm experiment report --page docs/REPRODUCTION.md` from the results files "
        "below; do not edit by hand. The paper's numbers and the mapping of each claim to an "
        "experiment and a metric are in `src/lorm/experiments/claims.py`; every number of ours "
        "comes from a results file (`lorm experiment run NAME --seeds ...`). To update it: "
        "`lorm experiment run NAME --seeds 0 1 2` (or `--backend ray` on a cluster, see README) "
        "for each experiment, then `lorm experiment report`. Discussion of every experiment, its "
        "findings and its compute: "
        "docs/RESULTS.md. Training is deterministic per seed on one kind of processor, not across "
        "kinds: a rerun elsewhere agrees within the seed spread, not digit for digit.",
        "",
        "| experiment | results file | training seeds | env steps per run | written | processor |",
        "|---|---|---|---:|---|---|",
    ]
    for name, (path, res) in sorted(results.items()):
        seeds = " ".join(map(str, res.get("seeds", []))) or "-"
        lines.append(
            f"| {name} | `{path}` | {seeds} | {res.get('total_steps', 0):,} | "
            f"{res.get('written', '-')} | {res.get('versions', {}).get('cpu', 'not recorded')} |"
        )
    lines += [
        "",
        "## Verdict rule",
        "",
        RULE,
        "",
        f"Summary over {len(claims)} claims: "
        + ", ".join(
            f"{counts[k]} {k}"
            for k in ("reproduced", "not reproduced", "inconclusive", "not run")
            if counts[k]
        )
        + ".",
        "",
        "## Claims",
        "",
        "| paper | claim | paper's number | ours: mean ± std over training seeds (n) | verdict | "
        "experiment: column |",
        "|---|---|---|---|---|---|",
    ]
    for (claim, stats), text in zip(judged, verdicts, strict=True):
        note = f" ({claim.note})" if claim.note else ""
        where = f"{claim.experiment}: `{claim.column}`"
        if claim.scale != 1.0:
            where += f" × {claim.scale:.4g}"
        lines.append(
            f"| {claim.source} | {claim.text}{note} | {format_paper(claim)} | "
            f"{format_ours(claim, stats, results)} | {_verdict_cell(text)} | {where} |"
        )
    lines += _table6(results, height_m) + _table10(results) + _compute(results)
    lines += ["", "## Not measured by any experiment", ""]
    lines += [f"- {source}: {text}. **not run**" for source, text in UNMEASURED]
    return "\n".join(lines) + "\n"


def _table6(results, height_m: float) -> list[str]:
    """Table 6 (and the normalized speeds of Tables 7-9) from our measured speeds."""
    rows = [
        ("plain (Table 6)", "table4-symmetry", "reference + state & action (exact mirror)",
         "mean_speed_mps@plain", 0.488),
        ("uphill 0.1 rad (Table 7)", "tables7-9-robustness", "track 0.313 m/s",
         "mean_speed_mps@slope-up 0.1", 0.295),
        ("downhill 0.1 rad (Table 7)", "tables7-9-robustness", "track 0.313 m/s",
         "mean_speed_mps@slope-down 0.1", 0.278),
        ("uneven 2 cm (Table 8)", "tables7-9-robustness", "fast", "mean_speed_mps@uneven 2 cm",
         0.453),
        ("pushes 10/6 N (Table 9)", "tables7-9-robustness", "fast",
         "mean_speed_mps@pushes 10/6 N", 0.363),
    ]  # fmt: skip
    lines = [
        "",
        "## Speed normalized by the robot's height (Tables 6-9)",
        "",
        f"Normalized speed = speed / height of the robot: ours {height_m:.4f} m (`lorm info`, "
        f"sole to top of head), the paper's {PAPER_HEIGHT_M} m.",
        "",
        "| condition | ours: speed (m/s) | ours: normalized (1/s) | paper: speed (m/s) | "
        f"paper: speed / {PAPER_HEIGHT_M} m (1/s) |",
        "|---|---:|---:|---:|---:|",
    ]
    for label, experiment, variant, column, paper in rows:
        claim = Claim("", "", experiment, column, (variant,), paper, unit="")
        stats = claim_stats(claim, results).get(variant)
        scaled = Claim("", "", experiment, column, (variant,), scale=1.0 / height_m)
        speed = "not run" if stats is None else f"{_spread(claim, stats)} (n={stats[2]})"
        norm = "not run"
        if stats is not None:
            norm = _spread(scaled, claim_stats(scaled, results)[variant])
        lines.append(f"| {label} | {speed} | {norm} | {paper:.3f} | {paper / PAPER_HEIGHT_M:.3f} |")
    return lines


def _table10(results) -> list[str]:
    lines = [
        "",
        "## Capable environments (Table 10)",
        "",
        "An environment counts as ours when the policy of `tables7-9-robustness` named here walks "
        "it without a fall in every evaluation episode of every run (falls per run, mean ± std).",
        "",
        "| environment | policy | condition | falls per run (n) | verdict | paper |",
        "|---|---|---|---|---|---|",
    ]
    for (name, condition, variant), claim in zip(
        CAPABLE_ENVIRONMENTS, capable_claims(), strict=True
    ):
        stats = claim_stats(claim, results)
        lines.append(
            f"| {name} | {variant} | {condition} | {format_ours(claim, stats)} | "
            f"{_verdict_cell(verdict(claim, stats, claim_fell(claim, results)))} | ✓ |"
        )
    return lines


def _compute(results) -> list[str]:
    """The compute behind each results file (wall-clock and samples)."""
    lines = [
        "",
        "## Compute",
        "",
        "| experiment | runs | env samples | training wall-clock (min) | evaluation (min) | backend |",
        "|---|---:|---:|---:|---:|---|",
    ]
    for name, (_, res) in sorted(results.items()):
        compute = res.get("compute")
        if compute is None:  # results written before the compute record: from the rows
            runs = sum(r.get("runs", 0) for r in res["rows"])
            walls = [r["train_wall_s"] * r["runs"] for r in res["rows"] if r.get("train_wall_s")]
            compute = {"runs": [None] * runs, "samples": runs * res.get("total_steps", 0),
                       "train_wall_s": sum(walls) if walls else None, "eval_wall_s": None,
                       "backend": "local"}  # fmt: skip

        def minutes(s):
            return "-" if s is None else f"{s / 60:.1f}"

        lines.append(
            f"| {name} | {len(compute['runs'])} | {compute['samples']:,} | "
            f"{minutes(compute['train_wall_s'])} | {minutes(compute['eval_wall_s'])} | "
            f"{compute['backend']} |"
        )
    return lines


def write_report(paths: Sequence[Path], out: Path | str, height_m: float | None = None) -> Path:
    """Read the results files, write the page to ``out``; ``height_m`` defaults to the model's
    standing height (``lorm info``)."""
    if height_m is None:
        from lorm.robot.info import robot_info

        height_m = robot_info()["height_m"]
    page = build_report(load_results(paths), height_m)
    atomic_write_text(out, page)
    return Path(out)
