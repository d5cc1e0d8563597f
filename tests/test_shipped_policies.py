"""A regression test per shipped policy: its recorded held-out episode (``regression`` in its
metadata, written by ``lorm export``) must still come out the same.

Tolerance: forward distance within 1 % + 2 cm, lateral deviation within 2 cm + 5 %, heading
deviation within 2 deg + 5 %, and the same fall/no-fall. On one machine the episode is
bit-identical; the tolerance allows other BLAS builds and CPUs, not a changed env.
"""

from __future__ import annotations

import dataclasses
import json

import pytest

from lorm.export import REGRESSION_KEYS, regression_record
from lorm.policies import load_policy, shipped_policies

SHIPPED = shipped_policies()


def test_every_shipped_policy_has_a_regression_record():
    assert SHIPPED, "no shipped policies found"
    for name, path in SHIPPED.items():
        meta = json.loads(path.with_suffix(".json").read_text())
        assert "regression" in meta, f"{name} has no regression record; run lorm export"
        assert set(meta["regression"]["metrics"]) == set(REGRESSION_KEYS)


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_policy_reproduces_its_recorded_episode(name):
    policy = load_policy(name)
    recorded = policy.meta["regression"]
    now = regression_record(policy)
    assert (now["seed"], now["steps"], now["terrain"]) == (
        recorded["seed"], recorded["steps"], recorded["terrain"],
    )  # fmt: skip
    want, got = recorded["metrics"], now["metrics"]
    assert got["fell"] == want["fell"], f"{name}: fell {got['fell']}, recorded {want['fell']}"
    d = want["forward_distance_m"]
    if recorded.get("cpu") != now["cpu"]:
        # Another kind of processor (or one not recorded: exports before the record had it): its
        # floating-point paths differ by 1e-12 and the closed loop amplifies that over the episode.
        # Measured, AMD EPYC against the processor that recorded the six shipped policies: forward
        # distance within 4 %, lateral deviation 2-40 % apart. So here: the same fall or not, and
        # the distance within 10 %.
        assert got["forward_distance_m"] == pytest.approx(d, rel=0.10, abs=0.05), name
        return
    assert got["forward_distance_m"] == pytest.approx(d, rel=0.01, abs=0.02), name
    assert got["max_lateral_deviation_m"] == pytest.approx(
        want["max_lateral_deviation_m"], rel=0.05, abs=0.02
    ), name
    assert got["max_heading_deviation_deg"] == pytest.approx(
        want["max_heading_deviation_deg"], rel=0.05, abs=2.0
    ), name


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_policy_was_trained_with_its_example_config(name):
    """examples/NAME.toml (or the config examples/rebuild-policies.sh names for it), read as
    `lorm train --config FILE` reads it, gives exactly the env and training settings recorded in
    the policy's metadata (so the documented command trains it again; training is deterministic
    per seed)."""
    from pathlib import Path

    from lorm.cli import build_parser, train_configs
    from lorm.envs.config import config_from_dict, config_to_dict
    from lorm.training.presets import TrainConfig

    root = Path(__file__).resolve().parents[1]
    config = root / _script_table("CONFIG").get(name, f"examples/{name}.toml")
    assert config.is_file(), f"{name} has no {config.relative_to(root)} to train it"
    args = build_parser().parse_args(["train", "--config", str(config), "--out", "runs/unused"])
    env_cfg, train_cfg = train_configs(args)
    meta = json.loads(SHIPPED[name].with_suffix(".json").read_text())
    as_json = lambda obj: json.loads(json.dumps(obj))  # noqa: E731  (tuples -> lists)
    # the recorded settings read back (a field added since takes its default, which by its
    # definition leaves the training as it was)
    recorded_env = as_json(config_to_dict(config_from_dict(meta["env_config"])))
    assert as_json(config_to_dict(env_cfg)) == recorded_env
    recorded = {k: v for k, v in meta["train"].items() if k != "steps"}
    recorded = as_json(dataclasses.asdict(TrainConfig(**recorded)))
    assert as_json(dataclasses.asdict(train_cfg)) == recorded


def test_rebuild_script_selects_each_policy_by_its_recorded_rule():
    """examples/rebuild-policies.sh exports each policy with the selection rule and the speed loop
    its metadata records (so the script rebuilds what was shipped)."""
    from lorm.speed_loop import SpeedLoopConfig, parse_setting

    rules = _script_table("RULE")
    assert set(rules) == set(SHIPPED)
    loops = _script_table("LOOP")
    for name, path in SHIPPED.items():
        meta = json.loads(path.with_suffix(".json").read_text())
        recorded = meta["selection"]["rule"]
        assert rules[name] == recorded, f"{name}: script {rules[name]}, shipped {recorded}"
        settings = dict(parse_setting(item) for item in loops.get(name, "").split())
        loop = dataclasses.asdict(SpeedLoopConfig(**settings)) if name in loops else None
        assert meta.get("speed_loop") == loop, f"{name}: script's loop {loop}"
        if loop is not None:  # its checkpoint was chosen, and its regression runs, in that loop
            assert meta["selection"]["in_speed_loop"] and meta["regression"]["in_speed_loop"]


def _script_table(table: str) -> dict[str, str]:
    """examples/rebuild-policies.sh's ``declare -A TABLE=(...)``: {policy name: value}."""
    import re
    from pathlib import Path

    script = (Path(__file__).resolve().parents[1] / "examples" / "rebuild-policies.sh").read_text()
    body = re.search(rf"declare -A {table}=\((.*?)\n\)", script, re.S)
    assert body, f"rebuild-policies.sh declares no {table}"
    return {k: v.strip('"') for k, v in re.findall(r"\[([\w.-]+)\]=(\"[^\"]*\"|[\w./-]+)",
                                                   body.group(1))}  # fmt: skip


def test_every_example_config_reads():
    """Each training config under examples/ (the shipped recipes, the push experiments) reads into
    valid env and training settings, as `lorm train --config` reads it. The push probe's steps hold
    the command at 0.3 m/s, run v50's (examples/push-walk/) draw the walk's commands, run v53's
    (examples/push-walk-earned/) are v50's with recovery windows that pay only imitation, and all
    three chain each step from the one before (their run.sh) with the same pushes step for step."""
    from pathlib import Path

    from lorm.cli import build_parser, train_configs

    examples = Path(__file__).resolve().parents[1] / "examples"
    configs = sorted(examples.rglob("*.toml"))
    read = {}
    for config in configs:
        args = build_parser().parse_args(["train", "--config", str(config), "--out", "runs/x"])
        read[config] = train_configs(args)
    walk_commands = read[examples / "walk.toml"][0].command
    pushes = {}
    folders = (("push-probe", (0.3, 0.0, 0.0), "all"), ("push-walk", None, "all"))
    folders += (("push-walk-earned", None, "imitation"),)
    for folder, fixed, recovery in folders:
        steps = sorted((examples / folder).glob("*.toml"))
        assert len(steps) == 7
        before = "runs/walk/selected-wc.zip"  # stage 2's export (examples/rebuild-policies.sh)
        for config in steps:
            env_cfg, train_cfg = read[config]
            assert env_cfg.command.fixed == fixed, config
            if fixed is None:
                assert env_cfg.command == walk_commands, config
            assert env_cfg.pushes.recovery == recovery and env_cfg.pushes.recovery_steps == 40
            assert train_cfg.init_from == before, config
            before = f"runs/{folder}/{config.stem}/policy.zip"
            same = dataclasses.replace(env_cfg.pushes, recovery="all")
            pushes.setdefault(config.name, []).append((same, train_cfg.total_steps))
    assert all(len(set(map(repr, same))) == 1 for same in pushes.values())
    # runs v55-v58 (examples/walk-30/, run.sh): each stage 2 starts from stage 1's run, which is
    # walk-base.toml stopped at 4.25M samples with every push large, and keeps its commands
    base_env, base_train = read[examples / "walk-base.toml"]
    stage1_env, stage1_train = read[examples / "walk-30" / "1-base.toml"]
    assert stage1_train.total_steps == 4_250_000 < base_train.total_steps
    assert stage1_env.pushes == dataclasses.replace(base_env.pushes, min_scale=0.6)
    stage2 = sorted((examples / "walk-30").glob("2-*.toml"))
    assert len(stage2) == 5
    for config in stage2:
        env_cfg, train_cfg = read[config]
        assert train_cfg.init_from == "runs/walk-30/1-base/policy.zip", config
        samples = 2_000_000 if config.stem == "2-pushes-2m" else 1_000_000  # run v60: twice v58
        assert train_cfg.total_steps == samples and env_cfg.randomization.ramp_steps == 0
        side = {"vy_sigma": walk_commands.vy_sigma, "vy_weight": walk_commands.vy_weight}
        assert dataclasses.replace(env_cfg.command, **side) == walk_commands, config

    # run v59 (examples/walk-30-updates/): v55's stage 1 and v58's stage 2, both with v58's update
    def two_stages(folder: str):  # a folder whose run.sh links to walk-30's: its two configs
        return (read[examples / folder / f] for f in ("1-base.toml", "2-pushes.toml"))

    (env1, train1), (env2, train2) = two_stages("walk-30-updates")
    more = read[examples / "walk-30" / "2-pushes-more-updates.toml"]
    assert env1 == stage1_env and env2 == more[0]
    assert dataclasses.replace(train1, batch_size=1024, n_epochs=5) == stage1_train
    assert (train1.batch_size, train1.n_epochs) == (more[1].batch_size, more[1].n_epochs)
    assert train2 == dataclasses.replace(
        more[1], init_from="runs/walk-30-updates/1-base/policy.zip"
    )

    def pushes_changed(folder: str, stage1, stage2, train=None, **pushes):
        """folder's two stages: stage 1 is ``stage1`` (env, train) with ``pushes`` changed, and
        stage 2 is ``stage2`` started from folder's own stage 1; ``train`` (a dict) changes
        both stages' training settings the same way."""
        (env_a, train_a), (env_b, train_b) = two_stages(folder)
        env, train1 = stage1
        train = train or {}
        assert train_a == dataclasses.replace(train1, **train) and env_b == stage2[0], folder
        assert env_a == dataclasses.replace(env, pushes=dataclasses.replace(env.pushes, **pushes))
        init = f"runs/{folder}/1-base/policy.zip"
        assert train_b == dataclasses.replace(stage2[1], init_from=init, **train), folder
        return (env_a, train_a), (env_b, train_b)

    # run v61 (examples/walk-30-push-ramp/): v55's stage 1 with the pushes' own ramp, v58's stage 2
    v61 = pushes_changed(
        "walk-30-push-ramp", (stage1_env, stage1_train), more, ramp_steps=2_500_000
    )
    (env1, _), (env2, train2) = v61
    assert env1.pushes.ramp_steps < env1.randomization.ramp_steps
    # run v62: v61's stage 2 with three times the zero commands, nothing else
    env3, train3 = read[examples / "walk-30-push-ramp" / "2-pushes-stops.toml"]
    assert train3 == train2 and env3 == dataclasses.replace(
        env2, command=dataclasses.replace(env2.command, zero_prob=0.15)
    )
    # run v63 (examples/walk-30-push-ramp-early/): v61's two stages, the pushes full from 1.5M
    v63 = pushes_changed("walk-30-push-ramp-early", *v61, ramp_steps=1_500_000)
    (env4, _), (env5, train5) = v63
    # runs v64 and v65: v63's stage 2 with fore-aft pushes up to 12 N, or one every 100 steps
    for name, change in (
        ("2-pushes-12n", {"force_x": 12.0}),
        ("2-pushes-often", {"interval": 100}),
        ("2-pushes-sideways", {"force_y": 6.0, "fore_aft_prob": 0.75}),  # run v70
    ):
        env6, train6 = read[examples / "walk-30-push-ramp-early" / f"{name}.toml"]
        assert train6 == train5 and env6 == dataclasses.replace(
            env5, pushes=dataclasses.replace(env5.pushes, **change)
        ), name
    # run v69: v63's stage 2 with training seeds 1-3, nothing else
    for seed in (1, 2, 3):
        env6, train6 = read[examples / "walk-30-push-ramp-early" / f"2-pushes-seed{seed}.toml"]
        assert env6 == env5 and train6 == dataclasses.replace(train5, seed=seed), seed
    # run v66 (examples/walk-30-recovery/): v63's stage 1 with stage 2's recovery windows
    window = {"recovery_steps": env5.pushes.recovery_steps, "recovery": env5.pushes.recovery}
    (env7, _), _ = pushes_changed("walk-30-recovery", *v63, **window)
    assert env4.pushes.recovery_steps == 0 < env7.pushes.recovery_steps == 40
    # run v67 (examples/walk-30-push-ramp-earlier/): v63 with the pushes full from 0.5M samples
    v67 = pushes_changed("walk-30-push-ramp-earlier", *v63, ramp_steps=500_000)
    # run v71 (examples/walk-30-push-ramp-earlier-seed1/): v67's two stages with training seed 1
    pushes_changed("walk-30-push-ramp-earlier-seed1", *v67, train={"seed": 1})
    # run v73 (examples/walk-30-push-ramp-early-seed1/): v63's two stages with training seed 1
    pushes_changed("walk-30-push-ramp-early-seed1", *v63, train={"seed": 1})
    # run v68 (examples/walk-30-push-often/): v63 with a push every 100 steps in stage 1
    pushes_changed("walk-30-push-often", *v63, interval=100)
