"""The rebuild script and the shipped policies agree: each policy's file says it was trained by
the config ``examples/rebuild-policies.sh`` trains it with, and the walk — trained from scratch in
one run on one machine — by exactly the config in examples/ today (nothing edited after it
trained), with the versions and the processor it names."""

from __future__ import annotations

import dataclasses
import json
import re
import shlex
from pathlib import Path

import pytest

from lorm.cli.config_file import read_config_file
from lorm.envs.config import config_from_dict, config_to_dict
from lorm.policies import SHIPPED_DIR
from lorm.training import TrainConfig

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "examples" / "rebuild-policies.sh"


def _bash_table(name: str) -> dict[str, str]:
    """The entries of ``declare -A NAME=( [key]=value ... )`` in the rebuild script."""
    text = SCRIPT.read_text()
    body = re.search(rf"declare -A {name}=\((.*?)\n\)", text, re.S).group(1)
    body = "\n".join(line.split("#")[0] for line in body.splitlines())
    return dict(re.findall(r"\[([\w.-]+)\]=(\"[^\"]*\"|\S+)", body))


def _meta(name: str) -> dict:
    return json.loads((SHIPPED_DIR / f"{name}.json").read_text())


SHIPPED = sorted(p.stem for p in SHIPPED_DIR.glob("*.json"))
RULES = _bash_table("RULE")


def test_the_script_rebuilds_every_shipped_policy():
    assert sorted(RULES) == SHIPPED


@pytest.mark.parametrize("name", SHIPPED)
def test_each_policy_was_trained_by_the_scripts_config_and_exported_by_its_rule(name):
    config = _bash_table("CONFIG").get(name, f"examples/{name}.toml")
    prov = _meta(name)["provenance"]
    words = shlex.split(prov["run_command"])
    assert words[words.index("--config") + 1] == config, prov["run_command"]
    assert _meta(name)["selection"]["rule"] == RULES[name]


def _flat_train(cfg: dict) -> dict:
    keep = {f.name for f in dataclasses.fields(TrainConfig)} - {"nthread"}  # nthread: no effect
    return {k: v for k, v in cfg.items() if k in keep}


def test_the_walk_is_one_run_from_scratch_of_the_config_in_examples():
    meta = _meta("walk")
    if meta["env_config"].get("observation") != "robot":
        pytest.skip("the shipped walk observes the paper's state (a chain of fine-tunings)")
    config = _bash_table("CONFIG")["walk"]
    prov = meta["provenance"]
    assert not prov["lineage"] and prov["init_from"] is None  # from scratch, one stage
    tables = read_config_file(ROOT / config)
    # The config file today is the config it trained with (nothing edited after training).
    env_now = config_to_dict(config_from_dict(tables["env"]))
    assert env_now == config_to_dict(config_from_dict(meta["env_config"]))
    train_now = _flat_train(dataclasses.asdict(TrainConfig(**tables["train"])))
    recorded = _flat_train(meta["train"])
    assert {k: recorded[k] for k in train_now} == train_now
    # One machine, one set of versions: the run's own record.
    versions = prov["versions"]
    for key in ("cpu", "torch", "mujoco", "stable-baselines3", "numpy", "python"):
        assert versions.get(key), key
