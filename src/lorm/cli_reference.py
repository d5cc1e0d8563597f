"""The command-line reference, docs/CLI.md, generated from the argparse parser of :mod:`lorm.cli`.

Regenerate it after changing a flag::

    python -m lorm.cli_reference > docs/CLI.md

``tests/test_cli_reference.py`` fails when the file is out of date, and when a flag lacks help
text or, for an option that takes a value, the default it has when not given.
"""

from __future__ import annotations

import argparse

REGENERATE = "python -m lorm.cli_reference > docs/CLI.md"
USAGE_WIDTH = 100  # usage lines are wrapped at this width, whatever the terminal


def subcommands(parser: argparse.ArgumentParser) -> dict[str, tuple[argparse.ArgumentParser, str]]:
    """name -> (its parser, its one-line help), in the order of ``lorm --help``."""
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    helps = {a.dest: a.help for a in sub._choices_actions}
    return {name: (p, helps.get(name) or "") for name, p in sub.choices.items()}


def command_tree(
    parser: argparse.ArgumentParser, prefix: str = ""
) -> dict[str, tuple[argparse.ArgumentParser, str]]:
    """:func:`subcommands` and, after a command that has its own (``lorm robot run``), those,
    named with the command's words: ``"robot run"``."""
    out = {}
    for name, (sub, text) in subcommands(parser).items():
        out[prefix + name] = (sub, text)
        if any(isinstance(a, argparse._SubParsersAction) for a in sub._actions):
            out.update(command_tree(sub, f"{prefix}{name} "))
    return out


def documented_actions(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    """The arguments of a (sub)command, without -h/--help and the subcommand choice itself."""
    return [
        a
        for a in parser._actions
        if not isinstance(a, argparse._HelpAction | argparse._SubParsersAction)
    ]


def takes_value(action: argparse.Action) -> bool:
    """Whether an option is given a value (not a switch such as --json or --version)."""
    return bool(action.option_strings) and action.nargs != 0


def help_text(parser: argparse.ArgumentParser, action: argparse.Action) -> str:
    """An argument's help as ``--help`` prints it (``%(default)s`` and the like filled in)."""
    if not action.help:
        return ""
    return parser._get_formatter()._expand_help(action)


def needs_default(action: argparse.Action) -> bool:
    """Whether the help must say what an absent option means: an option that takes a value and
    is not required."""
    return takes_value(action) and not action.required


def _value(parser: argparse.ArgumentParser, action: argparse.Action) -> str:
    """What an argument is given, as the usage line writes it (FILE, {a,b}, SEEDS [SEEDS ...])."""
    if action.nargs == 0:
        return ""
    formatter = parser._get_formatter()
    if action.option_strings:
        metavar = formatter._get_default_metavar_for_optional(action)
    else:
        metavar = formatter._get_default_metavar_for_positional(action)
    return formatter._format_args(action, metavar)


def _usage(parser: argparse.ArgumentParser) -> str:
    formatter = parser.formatter_class(prog=parser.prog, width=USAGE_WIDTH)
    formatter.add_usage(parser.usage, parser._actions, parser._mutually_exclusive_groups)
    return formatter.format_help().strip()


def _cell(text: str) -> str:
    # One line; a "|" would end the cell and a "<" open an HTML tag.
    return " ".join(text.split()).replace("|", "\\|").replace("<", "&lt;")


def _table(parser: argparse.ArgumentParser) -> list[str]:
    rows = ["| argument | value | meaning |", "|---|---|---|"]
    for action in documented_actions(parser):
        name = ", ".join(action.option_strings) or action.dest
        value = _value(parser, action)
        rows.append(
            f"| `{name}` | {f'`{value}`' if value else ''} | {_cell(help_text(parser, action))} |"
        )
    return rows


def render(parser: argparse.ArgumentParser | None = None) -> str:
    """docs/CLI.md for ``parser`` (default: ``lorm``'s)."""
    from lorm.robot.constants import CONTROL_DT

    if parser is None:
        from lorm.cli import build_parser

        parser = build_parser()
    lines = [
        "# `lorm` command-line reference",
        "",
        f"<!-- Generated from the argparse parser (lorm.cli.build_parser) by `{REGENERATE}`;",
        "     do not edit by hand: tests/test_cli_reference.py fails when it is out of date. -->",
        "",
        "Every subcommand with every flag, its value, units and default, as `lorm COMMAND --help`",
        "prints them. A bad value is refused before any work starts, in one line naming the flag,",
        "with exit code 2. Units are in brackets: [m], [rad], [m/s], [N], [s]; a control step is",
        f"{CONTROL_DT * 1000:g} ms.",
        "",
        "```text",
        _usage(parser),
        "```",
        "",
        *_table(parser),
        "",
        *_links(parser),
    ]
    for name, (sub, text) in command_tree(parser).items():
        lines += [
            "",
            f"## lorm {name}",
            "",
            _cell(text[:1].upper() + text[1:]) + ".",
            "",
            "```text",
            _usage(sub),
            "```",
            "",
            *(_table(sub) if documented_actions(sub) else _links(sub, f"{name} ")),
        ]
    return "\n".join(lines) + "\n"


def _links(parser: argparse.ArgumentParser, prefix: str = "") -> list[str]:
    """The table of a parser's subcommands, each linked to its section."""
    return [
        "| command | what it does |",
        "|---|---|",
        *(
            f"| [`lorm {prefix}{name}`](#lorm-{(prefix + name).replace(' ', '-')}) | {_cell(text)} |"
            for name, (_, text) in subcommands(parser).items()
        ),
    ]


if __name__ == "__main__":
    print(render(), end="")
