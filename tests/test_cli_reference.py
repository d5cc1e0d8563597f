"""docs/CLI.md is generated from the parser, and every flag says what it is and its default."""

from __future__ import annotations

from pathlib import Path

import pytest

from lorm.cli import build_parser
from lorm.cli_reference import (
    REGENERATE,
    command_tree,
    documented_actions,
    help_text,
    needs_default,
    render,
)

ROOT = Path(__file__).resolve().parent.parent
PARSER = build_parser()
COMMANDS = command_tree(PARSER)  # lorm robot run too


def test_docs_cli_md_is_up_to_date():
    page = ROOT / "docs" / "CLI.md"
    assert page.read_text() == render(PARSER), f"docs/CLI.md is out of date; run: {REGENERATE}"


def test_readme_links_the_reference():
    assert "docs/CLI.md" in (ROOT / "README.md").read_text()


@pytest.mark.parametrize("name", list(COMMANDS))
def test_every_flag_has_help_and_its_default(name):
    parser, summary = COMMANDS[name]
    assert summary, f"lorm {name} has no one-line help"
    for action in documented_actions(parser):
        flag = "/".join(action.option_strings) or action.dest
        text = help_text(parser, action)
        assert text.strip(), f"lorm {name} {flag}: no help text"
        assert "%(" not in text, f"lorm {name} {flag}: unexpanded help {text!r}"
        if needs_default(action):
            assert "default" in text or "refused by lorm eval" in text, (
                f"lorm {name} {flag}: the help does not say its default: {text!r}"
            )


def test_the_reference_covers_every_flag():
    page = render(PARSER)
    for name, (parser, _) in COMMANDS.items():
        assert f"## lorm {name}\n" in page
        section = page.split(f"## lorm {name}\n", 1)[1].split("\n## ", 1)[0]
        for action in documented_actions(parser):
            label = ", ".join(action.option_strings) or action.dest
            assert f"| `{label}` |" in section, f"lorm {name} {label} missing from docs/CLI.md"
