"""The user-facing pages (README.md, docs/index.md, docs/guide/*.md) name no issue, no run id and
no session history, and every `lorm ...` command in their bash blocks runs: each is parsed by
`lorm`'s own parser, the ones that only read (`lorm info`, `lorm policies`, `lorm experiment list`)
are executed, and for `lorm train` and `lorm eval` of a shipped policy every setting is checked the
way the command checks it before any work (config files read, values validated, schedules read).
Text and parsing only, no simulation."""

from __future__ import annotations

import functools
import json
import re
import shlex
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PAGES = [README, ROOT / "docs" / "index.md", *sorted((ROOT / "docs" / "guide").glob("*.md"))]

# A run id is v followed by digits (v12, v54). In README.md every such word counts, as the check of
# the front door asks; in the guide a product name that ends in one after a hyphen (the preset
# `tuned-v1`, an env id) is a name, not a run.
RUN_ID_README = re.compile(r"\bv[0-9]+\b")
RUN_ID = re.compile(r"(?<![\w-])v[0-9]+\b")
ISSUE = re.compile(r"\bissues?\b", re.IGNORECASE)
HISTORY = re.compile(r"\b(?:session|shipped before|declared)\b", re.IGNORECASE)
# Stand-ins for the shell variables of a loop (the Ray example's `for name in ...`).
SHELL_VALUES = {"$name": "table4-symmetry"}


def _bash_blocks(path: Path) -> list[str]:
    return re.findall(r"^```bash\n(.*?)^```", path.read_text(encoding="utf-8"), re.S | re.M)


def _lorm_commands(path: Path) -> list[list[str]]:
    """Every `lorm ...` (or `.venv/bin/lorm ...`) command of the page's bash blocks, as argv
    without the program: continuation lines joined, comments dropped, `&&` chains split."""
    commands = []
    for block in _bash_blocks(path):
        for line in block.replace("\\\n", " ").splitlines():
            words = shlex.split(line, comments=True)
            segments, current = [], []
            for word in words:
                if word in ("&&", "||", ";", "|"):
                    segments.append(current)
                    current = []
                else:
                    current.append(word)
            segments.append(current)
            for seg in segments:
                if seg and (seg[0] == "lorm" or seg[0].endswith("/lorm")):
                    commands.append([SHELL_VALUES.get(w, w) for w in seg[1:]])
    return commands


def _all_commands() -> list[tuple[str, list[str]]]:
    return [(p.relative_to(ROOT).as_posix(), argv) for p in PAGES for argv in _lorm_commands(p)]


def test_the_pages_exist_and_hold_commands():
    assert all(p.is_file() for p in PAGES), [str(p) for p in PAGES if not p.is_file()]
    assert len(PAGES) >= 9  # README, the site's home and the seven guide pages at least
    counts = {page: 0 for page, _ in _all_commands()}
    for page, _ in _all_commands():
        counts[page] += 1
    assert counts.get("README.md", 0) >= 15, counts
    assert sum(counts.values()) >= 60, counts


def test_readme_is_a_front_door():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 220
    assert not ISSUE.search(text), ISSUE.search(text)
    assert not RUN_ID_README.findall(text), RUN_ID_README.findall(text)
    # the two install commands CI runs (.ci/run runs the test one, word for word)
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").strip().splitlines()[-1]
    assert ci in text
    assert '.venv/bin/pip install "torch==2.13.0" -e . && .venv/bin/lorm demo' in text
    # extras are installed from the clone, not from the package index
    assert "'lorm[" not in text and '"lorm[' not in text
    # one results table, and it says what does not reproduce
    assert "what does not hold" in text and "24 do not reproduce" in text
    for page in ("getting-started", "training", "walk", "experiments", "robot"):
        assert f"(docs/guide/{page}.md)" in text, page


def test_readme_links_resolve():
    """Every relative link and picture of README.md names a file of the repository (the site's
    build checks the docs/ pages' links; README.md is outside it)."""
    text = README.read_text(encoding="utf-8")
    targets = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)
    local = [t for t in targets if not re.match(r"[a-z]+://", t)]
    assert len(local) >= 10
    missing = [t for t in local if not (ROOT / t).exists()]
    assert not missing, missing


@pytest.mark.parametrize("path", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_user_facing_page_names_no_issue_run_or_history(path):
    text = path.read_text(encoding="utf-8")
    for pattern in (ISSUE, RUN_ID, HISTORY):
        found = [m.group() for m in pattern.finditer(text)]
        assert not found, f"{path.name}: {found}"


def test_the_checks_catch_what_they_name():
    """The patterns above find what they are for (so a page that names a run fails)."""
    assert RUN_ID.search("the walk of run v19") and RUN_ID_README.search("see v54")
    assert not RUN_ID.search("the preset tuned-v1") and RUN_ID_README.search("tuned-v1")
    assert ISSUE.search("as issue 10 asks") and HISTORY.search("the walk shipped before it")
    page = "text\n\n```bash\nlorm eval walk \\\n    --json   # note\ncd x && .venv/bin/lorm info\n```\n"
    tmp = ROOT / "tests" / "__pycache__"
    tmp.mkdir(exist_ok=True)
    sample = tmp / "docs-commands-sample.md"
    sample.write_text(page)
    try:
        assert _lorm_commands(sample) == [["eval", "walk", "--json"], ["info"]]
    finally:
        sample.unlink()


@pytest.mark.parametrize(
    "page,argv", _all_commands(), ids=lambda v: v if isinstance(v, str) else " ".join(v)
)
def test_every_documented_command_parses_and_checks(page, argv, monkeypatch):
    """`lorm`'s parser accepts it; `lorm train` and `lorm eval` of a shipped policy also pass every
    check their handler makes before any work (a bad value, a missing config or schedule file, an
    option the policy refuses: CliError); `lorm experiment run` names an experiment."""
    from lorm.cli import build_parser
    from lorm.cli.common import CliError

    monkeypatch.chdir(ROOT)  # the pages' paths are relative to the repository root
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:
        pytest.fail(f"{page}: lorm {' '.join(argv)}: the parser refused it (exit {exc.code})")
    try:
        if argv[0] == "train" and not args.resume:
            from lorm.cli.train import train_configs

            train_configs(args)
        elif argv[0] == "eval" and _shipped(args.policy):
            from lorm.cli.options import policy_eval_config, speed_loop_arg

            policy = _policy(args.policy)
            policy_eval_config(args, policy)
            speed_loop_arg(args, policy)
        elif argv[0] == "experiment" and args.action in ("run", "table"):
            from lorm.experiments import EXPERIMENTS

            known = args.name in EXPERIMENTS or (args.action == "run" and args.name == "all")
            assert known, f"{page}: unknown experiment {args.name}"
    except CliError as exc:
        pytest.fail(f"{page}: lorm {' '.join(argv)}: {exc}")


@functools.cache
def _policy(name: str):
    from lorm.policies import load_policy

    return load_policy(name)


def _shipped(name: str) -> bool:
    from lorm.policies import SHIPPED_DIR

    return (Path(SHIPPED_DIR) / f"{name}.zip").is_file()


READING = [["info", "--json"], ["policies", "--json"], ["experiment", "list"]]


@pytest.mark.parametrize("argv", READING)
def test_the_reading_commands_run(argv, capsys):
    """The documented commands that only read are run for real."""
    from lorm.cli import main

    documented = [a for _, a in _all_commands()]
    assert argv in documented, f"lorm {' '.join(argv)} is no longer documented"
    assert main(argv) in (0, None)
    out = capsys.readouterr().out
    if "--json" in argv:
        parsed = json.loads(out)
        assert parsed
    else:
        assert "table4-symmetry" in out
