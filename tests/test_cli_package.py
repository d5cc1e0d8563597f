"""The CLI as a package: one module per command, each owning its parser and handler; the
package's __init__ only dispatches; optional commands (lorm robot) appear when their module
exists."""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

import lorm.cli
from lorm.cli import COMMANDS, OPTIONAL_COMMANDS, build_parser, main
from lorm.cli_reference import subcommands

CLI = Path(lorm.cli.__file__).parent


def _installed(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except ModuleNotFoundError:
        return False


def test_the_dispatcher_is_short_and_every_command_has_its_module():
    assert len((CLI / "__init__.py").read_text().splitlines()) <= 200
    for name in COMMANDS:
        assert (CLI / f"{name.rpartition('.')[2]}.py").is_file(), name


@pytest.mark.parametrize("name", COMMANDS)
def test_each_command_module_registers_one_command_with_its_own_handler(name):
    module = importlib.import_module(name)
    sub = argparse.ArgumentParser().add_subparsers()
    module.register(sub)
    (command, parser), = sub.choices.items()  # fmt: skip
    assert command == name.rpartition(".")[2].replace("_", "-")
    assert parser.get_default("func") is module.run


def test_lorm_help_lists_the_commands_in_registry_order():
    names = list(subcommands(build_parser()))
    expected = [n.rpartition(".")[2].replace("_", "-") for n in COMMANDS]
    optional = ["robot"] if _installed(OPTIONAL_COMMANDS[0]) else []
    assert names == expected + optional


def test_a_missing_optional_command_is_left_out_but_a_broken_one_fails(monkeypatch, tmp_path):
    # A module that is not there: the command is not offered (no error).
    monkeypatch.setattr(lorm.cli, "OPTIONAL_COMMANDS", ("lorm.no_such_package.cli",))
    assert "robot" not in subcommands(build_parser())
    # A module that is there but imports something missing is a bug: it must not be hidden.
    (tmp_path / "lorm_broken_cli.py").write_text("import no_such_dependency_xyz\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(lorm.cli, "OPTIONAL_COMMANDS", ("lorm_broken_cli",))
    with pytest.raises(ModuleNotFoundError, match="no_such_dependency_xyz"):
        build_parser()


@pytest.mark.skipif(not _installed("lorm.hardware"), reason="lorm.hardware is not here yet")
def test_the_hardware_package_does_not_import_torch():
    modules = ["lorm.hardware"] + (["lorm.hardware.cli"] if _installed("lorm.hardware.cli") else [])
    code = (
        "import sys\n"
        + "".join(f"import {m}\n" for m in modules)
        + "print(sorted(m for m in ('torch', 'stable_baselines3') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout


@pytest.mark.parametrize("argv", [
    ["export", "fast-plain", "--onnx", "{tmp}/fast-plain.onnx", "--out", "{tmp}/fast-plain.zip"],
    ["export", "{tmp}/p.zip", "--onnx", "{tmp}/p.onnx"],
])  # fmt: skip
def test_export_refuses_an_onnx_file_that_would_replace_the_policys_metadata(argv, tmp_path,
                                                                            capsys):  # fmt: skip
    argv = [a.format(tmp=tmp_path) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--onnx" in err[0] and "would replace" in err[0], err
    assert not list(tmp_path.iterdir())
