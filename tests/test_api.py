"""The public Python API (lorm.api, named in lorm/__init__.py): cheap to import, every name
resolves, each call documented, and a dozen-line script trains, evaluates and exports."""

from __future__ import annotations

import inspect
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import lorm
from lorm import api

HEAVY = ("torch", "mujoco", "stable_baselines3", "gymnasium", "onnxruntime")
# One PPO update: seconds on 2 cores.
TINY = {"total_steps": 1024, "num_envs": 8, "n_steps": 128, "batch_size": 512,
        "checkpoint_every": 1024}  # fmt: skip


def test_import_lorm_loads_neither_the_simulator_nor_torch():
    code = "import sys, lorm; print(sorted({m.split('.')[0] for m in sys.modules}))"
    loaded = json.loads(
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
        .stdout.replace("'", '"')
    )  # fmt: skip
    assert not set(HEAVY) & set(loaded), f"import lorm loaded {set(HEAVY) & set(loaded)}"


def test_no_public_name_is_a_submodule_of_lorm():
    # An imported submodule becomes an attribute of its package and would hide the function
    # (lorm.export, the module, against an API call of that name).
    package = Path(lorm.__file__).parent
    for name in lorm._API:
        assert not (package / f"{name}.py").exists() and not (package / name).is_dir(), name


def test_every_public_name_resolves_and_is_listed():
    assert sorted(lorm.__all__) == sorted(["__version__", *lorm._API])
    for name in lorm.__all__:
        assert getattr(lorm, name) is not None
        assert name in dir(lorm)
    assert lorm.train is api.train and lorm.LormConfig.__module__ == "lorm.envs.config"
    with pytest.raises(AttributeError, match="no attribute 'trian'"):
        lorm.trian  # noqa: B018


@pytest.mark.parametrize("name", api.__all__)
def test_every_call_documents_each_argument(name):
    obj = getattr(api, name)
    assert inspect.getdoc(obj), f"lorm.{name} has no docstring"
    if inspect.isfunction(obj):
        doc = inspect.getdoc(obj)
        for param in inspect.signature(obj).parameters.values():
            label = ("**" if param.kind is param.VAR_KEYWORD else "") + param.name
            assert f"{label}:" in doc or param.name == "policy" and name == "load_policy", (
                f"lorm.{name}: argument {label} is not described in its docstring"
            )


SCRIPT = """
import lorm

policy_file = lorm.train(RUN, **TINY)
result = lorm.evaluate(policy_file, steps=64, seed=3)
print("metrics", result.metrics["steps"], result.metrics["policy"], result.config.task)
zip_file = lorm.export_policy(RUN, OUT + "/mine.zip")
again = lorm.evaluate(lorm.load_policy(zip_file), steps=64, seed=3)
print("same", again.metrics["forward_distance_m"] == result.metrics["forward_distance_m"])
env = lorm.make_env(task="track", target_speed=0.2)
print("env", env.unwrapped.config.target_speed)
"""


def test_a_dozen_line_script_trains_evaluates_and_exports(tmp_path):
    script = tmp_path / "script.py"
    header = f"RUN, OUT, TINY = {str(tmp_path / 'run')!r}, {str(tmp_path)!r}, {TINY!r}\n"
    script.write_text(header + textwrap.dedent(SCRIPT))
    assert len(SCRIPT.strip().splitlines()) <= 12
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = dict(line.split(" ", 1) for line in proc.stdout.splitlines() if " " in line)
    assert lines["metrics"] == "64 policy fast"  # a run's policy.zip is named policy
    assert lines["same"] == "True"  # the exported file is the run's network and normalisation
    assert lines["env"] == "0.2"
    for name in ("mine.zip", "mine.json"):
        assert (tmp_path / name).is_file(), name


@pytest.mark.slow  # the export checks the graph on 10,000 observations: about a minute
def test_export_policy_writes_an_onnx_graph_the_controller_runs(tiny_policy, tmp_path):
    pytest.importorskip("onnxruntime", reason="lorm.export_policy(onnx=...) needs lorm[export]")
    onnx = lorm.export_policy(tiny_policy, onnx=tmp_path / "robot.onnx")
    assert onnx == tmp_path / "robot.onnx"
    assert {p.name for p in tmp_path.iterdir()} == {"robot.onnx", "robot.npz", "robot.json"}
    result = lorm.evaluate(onnx, steps=32)
    assert result.metrics["policy"] == "robot" and result.rollout.steps in range(1, 33)


def test_api_refuses_bad_values_before_any_work(tmp_path):
    with pytest.raises(ValueError, match="total_steps"):
        lorm.train(tmp_path / "run", total_steps=-5)
    with pytest.raises(ValueError, match="steps"):
        lorm.evaluate("fast-plain", steps=0)
    with pytest.raises(ValueError, match="needs an output"):
        lorm.export_policy("fast-plain")
    with pytest.raises(ValueError, match="not a run"):
        lorm.export_policy("fast-plain", tmp_path / "x.zip")
    with pytest.raises(ValueError, match="would replace .*x.json of the policy file"):
        lorm.export_policy(tmp_path / "x.zip", onnx=tmp_path / "x.onnx")
    with pytest.raises(ValueError, match="env must be a LormConfig"):
        lorm.train(tmp_path / "run", env="walk")
    assert not (tmp_path / "run").exists()
