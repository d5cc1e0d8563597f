"""``lorm experiment report``: docs/REPRODUCTION.md, a verdict on every claim of the paper.

The page is generated from results files only (``OUT/NAME/results.json`` of ``lorm experiment
run``, or their copies in docs/experiments/): the paper's number, ours as mean ± std over training
seeds with their count n, and the verdict of :func:`lorm.experiments.claims.verdict`. A claim
whose experiment has no results file, or whose variant or metric is missing from it, says "not
run". Nothing on the page is typed in by hand except the paper's numbers and the causes of the
verdicts, which live beside the claims in :mod:`lorm.experiments.claims`; the numbers a cause
quotes (by how much ours is worse, the gap against the spread, the falls) come from the files.

Which files (:func:`results_files`): by default the user's own, ``OUT/*/results.json`` of
``lorm experiment run``; ``merge_shipped`` adds the repository's measured ones,
docs/experiments/*.json (:data:`SHIPPED_DIR`), the user's winning for the same experiment;
``shipped`` reads only those (how the maintainers regenerate docs/REPRODUCTION.md:
``lorm experiment report --shipped --page docs/REPRODUCTION.md``). A file under the repository is
named on the page by its path from the repository's root, so the page is the same from any
working directory.
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

from lorm.experiments.claims import (
    CAUSE_KINDS,
    MIN_SEEDS,
    PAPER_HEIGHT_M,
    RULE,
    UNMEASURED,
    Claim,
    capable_claims,
    cause_fits,
    paper_claims,
    verdict,
)
from lorm.experiments.registry import DEFAULT_SEEDS, EXPERIMENTS
from lorm.utils import atomic_write_text

Stats = dict[str, tuple[float | None, float | None, int]]
REPO_ROOT = Path(__file__).resolve().parents[3]  # src/lorm/experiments/report.py -> the clone
SHIPPED_DIR = REPO_ROOT / "docs" / "experiments"  # the measured results files of the repository
MISSING_CAUSE = "**no cause stated** (lorm.experiments.claims)"


def shipped_files() -> list[Path]:
    """The repository's results files, docs/experiments/*.json (not in an installed package)."""
    files = sorted(SHIPPED_DIR.glob("*.json"))
    if not files:
        raise ValueError(
            f"no shipped results files in {SHIPPED_DIR}: they are in a clone of the repository "
            "(docs/experiments/), not in an installed package"
        )
    return files


def results_files(
    out: Path | str,
    given: Sequence[Path] = (),
    shipped: bool = False,
    merge_shipped: bool = False,
) -> list[Path]:
    """The files a report reads: ``given`` if any (with ``merge_shipped``: after the shipped ones,
    so that they win), else ``OUT/*/results.json`` (with ``merge_shipped``: after the shipped
    ones), or with ``shipped`` the shipped ones alone. A later file wins for the same experiment
    (:func:`load_results`)."""
    if shipped and (merge_shipped or given):
        raise ValueError(
            "--shipped reads the shipped results alone; drop --results/--merge-shipped"
        )
    if shipped:
        return shipped_files()
    own = list(given) or sorted(Path(out).glob("*/results.json"))
    if merge_shipped:
        return shipped_files() + own
    if not own:
        raise ValueError(
            f"--out {out}: no results files in {out}/*/results.json; run `lorm experiment run "
            "NAME` first, or add the repository's with --merge-shipped (--shipped: only those)"
        )
    return own


def display_path(path: Path | str) -> str:
    """A results file as the page names it: from the repository's root when it lies in it."""
    try:
        return Path(path).resolve().relative_to(REPO_ROOT).as_posix()
    except ValueError:
        return str(path)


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


def _falls(claim: Claim, results: dict[str, tuple[Path, dict]]) -> tuple[int, int | None]:
    """(episodes that fell, episodes run) of the claim's variants under its condition."""
    condition = claim.column.split("@", 1)[1]
    rows = {row["variant"]: row for row in results[claim.experiment][1]["rows"]}
    fell, episodes = 0, 0
    for variant in claim.all_variants:
        row = rows.get(variant) or {}
        fell += round((row.get(f"falls@{condition}") or 0) * row.get("runs", 0))
        count = row.get(f"episodes@{condition}")
        episodes = None if count is None or episodes is None else episodes + count
    return fell, episodes


def _share(claim: Claim, mean: float) -> str:
    """How ours compares with the paper's number, relatively: "(11 %)" or "(ours 3.4× it)"."""
    if not claim.paper:
        return ""
    ratio = mean / claim.paper
    if ratio >= 2 or 0 < ratio <= 0.5:
        return f" (ours {ratio:.1f}× the paper's)"
    return f" ({100 * abs(ratio - 1):.0f} %)"


def _gap(claim: Claim, amount: float, like: float) -> str:
    """A difference of two values as the page prints it: percentage points for a percentage."""
    text = f"{_number(claim, abs(amount), like=like)}{_unit(claim)}"
    return text.replace(" %", " points") if text.endswith(" %") else text


def _cause_text(claim: Claim, kind: str, text: str, stats: Stats, verdict_text: str, results):
    """One cause as the page prints it: its kind, the numbers from the results, its text."""
    if kind in ("protocol", "simulator"):
        return f"{kind}: {text}"
    sign = 1.0 if claim.better == "higher" else -1.0
    n = min(s[2] for s in stats.values())
    said = ""
    falls = verdict_text.endswith("(falls)") or claim.column.startswith("falls@")
    if kind == "worse" and falls:
        fell, episodes = _falls(claim, results)
        said = f"{fell} of {episodes} evaluation episodes fell" if episodes else f"{fell} falls"
        said += " (the paper's walk did not fall)"
    elif kind == "spread" and n < MIN_SEEDS:
        said = f"{n} training seed{'s' if n > 1 else ''} run, the rule needs {MIN_SEEDS}"
    elif claim.kind == "value":
        mean, std, _ = stats[claim.variants[0]]
        margin = sign * (mean - claim.paper)
        if kind == "worse":
            said = f"by {_gap(claim, margin, mean)}{_share(claim, mean)}"
        else:
            way = "better" if margin >= 0 else "worse"
            said = f"{way} by {_gap(claim, margin, mean)}, within ± {_gap(claim, std or 0, mean)}"
    else:
        pairs = []
        for a, b in claim.pairs:
            (m_a, s_a, _), (m_b, s_b, _) = stats[a], stats[b]
            gap, both = sign * (m_a - m_b), (s_a or 0.0) + (s_b or 0.0)
            if (kind == "worse" and gap < -both) or (kind == "spread" and abs(gap) <= both):
                ahead = a if gap >= 0 else b
                pairs.append(f"{ahead} ahead by {_gap(claim, gap, m_a)}, spreads ± "
                             f"{_gap(claim, both, m_a)}")  # fmt: skip
        said = "; ".join(pairs)
    label = {"worse": "ours worse", "spread": "spread"}[kind]
    return f"{label}: {said}" + (f" — {text}" if text else "")


def format_causes(claim: Claim, stats: Stats, verdict_text: str, results) -> str:
    """The cause column: every cause of the claim that fits its verdict
    (:func:`lorm.experiments.claims.cause_fits`), with its numbers; empty for a claim reproduced
    or not run, :data:`MISSING_CAUSE` where no stated cause fits."""
    if verdict_text in ("reproduced", "not run"):
        return ""
    parts = [
        _cause_text(claim, c.kind, c.text, stats, verdict_text, results)
        for c in claim.causes
        if cause_fits(c.kind, verdict_text)
    ]
    return "; ".join(parts) or MISSING_CAUSE


def _protocol(claim: Claim) -> str:
    exp = EXPERIMENTS.get(claim.experiment)
    return f" [{exp.protocol}]" if exp is not None and exp.protocol else ""


def build_report(results: dict[str, tuple[Path, dict]], height_m: float) -> str:
    """The page's Markdown."""
    claims = paper_claims(height_m) + capable_claims()
    judged = [(c, claim_stats(c, results)) for c in claims]
    verdicts = [verdict(c, s, claim_fell(c, results)) for c, s in judged]
    counts = Counter(_kind(v) for v in verdicts)
    seeds = " ".join(map(str, DEFAULT_SEEDS))
    lines = [
        "# Reproduction of the paper's claims",
        "",
        "Generated by `lorm experiment report --shipped --page docs/REPRODUCTION.md` from the "
        "results files below; do not edit by hand. The paper's numbers, the mapping of each claim "
        "to an experiment and a metric, and the causes of the verdicts not reproduced or "
        "inconclusive are in `src/lorm/experiments/claims.py`; every number of ours comes from a "
        "results file. To reproduce it all: `lorm experiment run all` (every experiment with "
        f"training seeds {seeds}; it states the runs and their time on your machine before it "
        "starts, `--dry-run` only that, and resumes when run again), then `lorm experiment "
        "report` (your results; `--merge-shipped` adds these). Discussion of every experiment, "
        "its findings and its compute: docs/RESULTS.md. Training is deterministic per seed on one "
        "kind of processor, not across kinds: a rerun elsewhere agrees within the seed spread, "
        "not digit for digit.",
        "",
        "| experiment | results file | training seeds | env steps per run | written | processor |",
        "|---|---|---|---:|---|---|",
    ]
    for name, (path, res) in sorted(results.items()):
        run_seeds = " ".join(map(str, res.get("seeds", []))) or "-"
        lines.append(
            f"| {name} | `{display_path(path)}` | {run_seeds} | {res.get('total_steps', 0):,} | "
            f"{res.get('written', '-')} | {res.get('versions', {}).get('cpu', 'not recorded')} |"
        )
    lines += ["", "## Verdict rule", "", RULE, ""]
    lines += [
        "Every claim not reproduced or inconclusive names its cause (the column *cause*): "
        + "; ".join(f"*{k}*: {v}" for k, v in CAUSE_KINDS.items())
        + ". Tables 8-10 are measured under two protocols, each claim labelled with its own: "
        + "; ".join(f"`{e.name}`: *{e.protocol}*" for e in EXPERIMENTS.values() if e.protocol)
        + ".",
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
        "cause | experiment: column |",
        "|---|---|---|---|---|---|---|",
    ]
    for (claim, stats), text in zip(judged, verdicts, strict=True):
        note = f" ({claim.note})" if claim.note else ""
        where = f"{claim.experiment}: `{claim.column}`"
        if claim.scale != 1.0:
            where += f" × {claim.scale:.4g}"
        lines.append(
            f"| {claim.source} | {claim.text}{note}{_protocol(claim)} | {format_paper(claim)} | "
            f"{format_ours(claim, stats, results)} | {_verdict_cell(text)} | "
            f"{format_causes(claim, stats, text, results)} | {where} |"
        )
    lines += _table6(results, height_m) + _table10(results) + _compute(results)
    lines += ["", "## Not measured by any experiment", ""]
    lines += [f"- {source}: {text}. **not run**" for source, text in UNMEASURED]
    return "\n".join(lines) + "\n"


_OWN = "tables8-9-own-condition"
# Table 6 and the normalized speeds of Tables 7-9: (label, experiment, variant, column, paper).
NORMALIZED_ROWS = (
    ("plain (Table 6)", "table4-symmetry", "reference + state & action (exact mirror)",
     "mean_speed_mps@plain", 0.488),
    ("uphill 0.1 rad (Table 7)", "tables7-9-robustness", "track 0.313 m/s",
     "mean_speed_mps@slope-up 0.1", 0.295),
    ("downhill 0.1 rad (Table 7)", "tables7-9-robustness", "track 0.313 m/s",
     "mean_speed_mps@slope-down 0.1", 0.278),
    ("uneven 2 cm (Table 8)", "tables7-9-robustness", "fast", "mean_speed_mps@uneven 2 cm",
     0.453),
    ("uneven 2 cm (Table 8), trained on it", _OWN, "fast, uneven 2 cm",
     "mean_speed_mps@uneven 2 cm", 0.453),
    ("pushes 10/6 N (Table 9)", "tables7-9-robustness", "fast",
     "mean_speed_mps@pushes 10/6 N", 0.363),
    ("pushes 10/6 N (Table 9), trained under them", _OWN, "fast, pushes 10/6 N",
     "mean_speed_mps@pushes 10/6 N", 0.363),
)  # fmt: skip


def _table6(results, height_m: float) -> list[str]:
    """Table 6 (and the normalized speeds of Tables 7-9) from our measured speeds."""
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
    for label, experiment, variant, column, paper in NORMALIZED_ROWS:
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
        "An environment counts as ours when the policy named here walks it without a fall in "
        "every evaluation episode of every run (falls per run, mean ± std), under each protocol.",
        "",
        "| environment | protocol | policy | condition | falls per run (n) | verdict | paper |",
        "|---|---|---|---|---|---|---|",
    ]
    for claim in capable_claims():
        stats = claim_stats(claim, results)
        name = claim.text.removeprefix("capable: ")
        condition = claim.column.split("@", 1)[1]
        lines.append(
            f"| {name} | {EXPERIMENTS[claim.experiment].protocol} | {claim.variants[0]} | "
            f"{condition} | {format_ours(claim, stats)} | "
            f"{_verdict_cell(verdict(claim, stats, claim_fell(claim, results)))} | ✓ |"
        )
    return lines


def _compute(results) -> list[str]:
    """The compute behind each results file (wall-clock and samples), and what an experiment
    without one would train."""
    lines = [
        "",
        "## Compute",
        "",
        "Per results file: its runs, their env samples, training and evaluation wall-clock summed "
        "over the runs, and the training's samples per second. An experiment without results "
        f"shows what `lorm experiment run NAME` would train (seeds {' '.join(map(str, DEFAULT_SEEDS))}); "
        "`lorm experiment run all --dry-run` estimates the time on your machine.",
        "",
        "| experiment | runs | env samples | training wall-clock (min) | evaluation (min) | "
        "samples/s | backend |",
        "|---|---:|---:|---:|---:|---:|---|",
    ]

    def minutes(s):
        return "-" if s is None else f"{s / 60:.1f}"

    for name in sorted(set(results) | set(EXPERIMENTS)):
        if name not in results:
            exp = EXPERIMENTS[name]
            runs = len(exp.variants) * len(DEFAULT_SEEDS)
            lines.append(
                f"| {name} | not run ({runs} planned) | {runs * exp.total_steps:,} planned | - | "
                "- | - | - |"
            )
            continue
        res = results[name][1]
        compute = res.get("compute")
        if compute is None:  # results written before the compute record: from the rows
            runs = sum(r.get("runs", 0) for r in res["rows"])
            walls = [r["train_wall_s"] * r["runs"] for r in res["rows"] if r.get("train_wall_s")]
            compute = {"runs": [None] * runs, "samples": runs * res.get("total_steps", 0),
                       "train_wall_s": sum(walls) if walls else None, "eval_wall_s": None,
                       "backend": "local"}  # fmt: skip
        train_s = compute["train_wall_s"]
        rate = f"{compute['samples'] / train_s:,.0f}" if train_s else "-"
        lines.append(
            f"| {name} | {len(compute['runs'])} | {compute['samples']:,} | "
            f"{minutes(train_s)} | {minutes(compute['eval_wall_s'])} | {rate} | "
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
