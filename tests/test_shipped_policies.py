"""A regression test per shipped policy: its recorded held-out episode (``regression`` in its
metadata, written by ``lorm export``) must still come out the same, every metric the record holds.

The tolerance depends on whether this processor computes as the one that recorded the episode:

| metric | same arithmetic (``SAME_ARITHMETIC``) | another kind of processor (``ACROSS``) |
|---|---|---|
| ``fell`` | equal | equal |
| ``forward_distance_m`` | 1 % + 2 cm | 5 % (measured up to 3.8 %) |
| ``max_lateral_deviation_m`` | 5 % + 2 cm | 0.40 m (measured up to 0.30 m) |
| ``max_heading_deviation_deg`` | 5 % + 2 deg | 5.5 deg (measured up to 4.0 deg) |

On one kind of processor the episode is bit-identical (the tight column allows other BLAS builds,
not a changed env). Across kinds the closed loop amplifies the 1e-12 differences of the
floating-point paths over the 480 steps; the spread was measured on the same six policies, Intel
Xeon against AMD EPYC (``MEASURED_SPREAD``), and the tolerance is that spread times
``MARGIN``, rounded up (to 1 %, 0.05 m, 0.5 deg).
"""

from __future__ import annotations

import dataclasses
import json
import math

import pytest

from lorm.export import REGRESSION_KEYS, regression_record
from lorm.policies import load_policy, shipped_policies

SHIPPED = shipped_policies()

XEON = "Intel(R) Xeon(R) Processor (family 6, model 207, stepping 2)"
EPYC_23 = "AMD EPYC (family 23, model 1, stepping 2)"
EPYC_25 = "AMD EPYC (family 25, model 1, stepping 1)"

# Processors measured to run the regression episodes bit for bit alike (2026-12-23, on EPYC_25:
# the five records made on EPYC_23 came out to the last digit of every metric).
SAME_ARITHMETIC = (frozenset({EPYC_23, EPYC_25}),)

# The largest difference of one policy's regression metrics between two kinds of processor, over
# the six shipped policies, Intel Xeon (XEON) against AMD EPYC (EPYC_23 / EPYC_25): the five older
# policies' records before and after their re-recording on EPYC_23 (git show 53b18ad^ and 53b18ad,
# src/lorm/data/policies/*.json), and walk's XEON record against its episode on EPYC_25
# (2026-12-23: 4.611 m against 4.531 m). Per policy (Xeon -> EPYC):
#   forward distance [m]: fast-plain 11.677 -> 11.673, track-0.156 2.295 -> 2.359,
#     track-0.313 4.801 -> 4.759, track-push 4.796 -> 4.978 (3.8 %, the largest), track-slopes
#     4.678 -> 4.685, walk 4.531 -> 4.611 (1.8 %); relative to the smaller of the two.
#   max lateral deviation [m]: 1.285 -> 0.983 (0.302, the largest), 0.156 -> 0.278,
#     1.036 -> 0.880, 0.590 -> 0.508, 0.407 -> 0.244, 0.384 -> 0.402; absolute (a drift, not
#     proportional to anything: 0.12 m on 0.16 m for track-0.156, 0.02 m on 0.38 m for walk).
#   max heading deviation [deg]: 16.04 -> 16.04, 14.49 -> 15.26, 18.99 -> 21.47,
#     21.66 -> 21.80, 19.15 -> 15.15 (4.0, the largest), 15.08 -> 14.77; absolute.
MEASURED_SPREAD = {
    "forward_distance_m": ("rel", (4.978 - 4.796) / 4.796),  # 0.038
    "max_lateral_deviation_m": ("abs", 1.285 - 0.983),  # 0.302 m
    "max_heading_deviation_deg": ("abs", 19.150 - 15.149),  # 4.00 deg
}
MARGIN = 1.3  # one sample of processor pairs: room for a third kind, not for a regression
ACROSS = {  # the spread times MARGIN, rounded up: 0.049 -> 5 %, 0.393 -> 0.40 m, 5.2 -> 5.5 deg
    "forward_distance_m": {"rel": 0.05, "abs": 0.0},
    "max_lateral_deviation_m": {"rel": 0.0, "abs": 0.40},
    "max_heading_deviation_deg": {"rel": 0.0, "abs": 5.5},
}
SAME = {  # the processor that recorded the episode (or one of its arithmetic)
    "forward_distance_m": {"rel": 0.01, "abs": 0.02},
    "max_lateral_deviation_m": {"rel": 0.05, "abs": 0.02},
    "max_heading_deviation_deg": {"rel": 0.05, "abs": 2.0},
}


def same_arithmetic(a: str | None, b: str) -> bool:
    """Whether processors ``a`` (None: a record that does not name its own) and ``b`` run the
    regression episode bit for bit alike: the same name, or one group of SAME_ARITHMETIC."""
    return a == b or any(a in group and b in group for group in SAME_ARITHMETIC)


def regression_mismatches(want: dict, got: dict, tolerance: dict) -> list[str]:
    """Every metric of ``want`` (the record) that ``got`` misses: ``fell`` must be equal, the
    numbers within ``tolerance[key]`` (``|got - want| <= abs + rel * |want|``); a metric without
    a tolerance is a mismatch (the test must say how close it has to be)."""
    wrong = []
    for key, recorded in want.items():
        now = got.get(key)
        if isinstance(recorded, bool) or key == "fell":
            if now != recorded:
                wrong.append(f"{key} {now}, recorded {recorded}")
            continue
        if key not in tolerance:
            wrong.append(f"{key}: no tolerance for this metric")
            continue
        limit = tolerance[key]["abs"] + tolerance[key]["rel"] * abs(recorded)
        if now is None or not math.isfinite(now) or abs(now - recorded) > limit:
            wrong.append(f"{key} {now}, recorded {recorded} (allowed ± {limit:.4g})")
    return wrong


def test_the_tolerance_across_processors_is_the_measured_spread_with_its_margin():
    for key, (kind, spread) in MEASURED_SPREAD.items():
        other = "abs" if kind == "rel" else "rel"
        assert ACROSS[key][other] == 0.0, key
        assert MARGIN * spread <= ACROSS[key][kind] <= 1.1 * MARGIN * spread, (key, spread)
    assert set(ACROSS) == set(SAME) == set(REGRESSION_KEYS) - {"fell"}


def test_the_regression_check_catches_a_change_beyond_the_tolerance():
    """The comparison itself, on walk's XEON record: the measured EPYC episode passes across
    processors, the same episode 6 % shorter, 0.45 m more sideways or fallen does not."""
    want = {"forward_distance_m": 4.531, "max_lateral_deviation_m": 0.384,
            "max_heading_deviation_deg": 15.08, "fell": False}  # fmt: skip
    epyc = {"forward_distance_m": 4.611, "max_lateral_deviation_m": 0.402,
            "max_heading_deviation_deg": 14.77, "fell": False}  # fmt: skip
    assert regression_mismatches(want, epyc, ACROSS) == []
    assert regression_mismatches(want, epyc, SAME) != []  # 1.8 % is beyond the tight 1 % + 2 cm
    for change in ({"forward_distance_m": 4.531 * 0.94}, {"max_lateral_deviation_m": 0.834},
                   {"max_heading_deviation_deg": 21.0}, {"fell": True}, {"fell": None},
                   {"forward_distance_m": math.nan}):  # fmt: skip
        (wrong,) = regression_mismatches(want, {**epyc, **change}, ACROSS)
        assert wrong.startswith(next(iter(change))), wrong
    assert regression_mismatches({**want, "speed": 1.0}, {**epyc, "speed": 1.0}, ACROSS) == [
        "speed: no tolerance for this metric"
    ]
    assert same_arithmetic(EPYC_23, EPYC_25) and same_arithmetic(XEON, XEON)
    assert not same_arithmetic(XEON, EPYC_25) and not same_arithmetic(None, EPYC_23)


def test_every_shipped_policy_has_a_regression_record():
    assert SHIPPED, "no shipped policies found"
    for name, path in SHIPPED.items():
        meta = json.loads(path.with_suffix(".json").read_text())
        assert "regression" in meta, f"{name} has no regression record; run lorm export"
        assert set(meta["regression"]["metrics"]) == set(REGRESSION_KEYS)


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_policy_reproduces_its_recorded_episode(name):
    """The episode of the record (seed, steps, terrain, command, speed loop) run again now: every
    metric it records within the tolerance of this processor (the module's table)."""
    policy = load_policy(name)
    recorded = policy.meta["regression"]
    now = regression_record(policy)
    for key in ("seed", "steps", "terrain", "command"):
        assert now[key] == recorded[key], (name, key, now[key], recorded[key])
    # records before the loop existed ran none
    assert now["in_speed_loop"] == recorded.get("in_speed_loop", False), name
    tolerance = SAME if same_arithmetic(recorded.get("cpu"), now["cpu"]) else ACROSS
    wrong = regression_mismatches(recorded["metrics"], now["metrics"], tolerance)
    which = "same arithmetic" if tolerance is SAME else "another processor"
    assert not wrong, (
        f"{name} on {now['cpu']} ({which}; recorded on {recorded.get('cpu')}): {wrong}"
    )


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
    """Each training config under examples/ (the shipped chain and the user examples) reads into
    valid env and training settings, as `lorm train --config` reads it. The seven push steps of
    `walk`'s third stage (examples/push-walk/) draw the walk's commands, pay the task reward in full
    in a 40-step window after each push, and chain each step from the one before (their run.sh),
    starting from stage 2's export; the last stage starts from the push steps' export. (The recipes
    tried and not shipped are in git, named in docs/notebook/index.md, with their checks.)"""
    from pathlib import Path

    from lorm.cli import build_parser, train_configs

    examples = Path(__file__).resolve().parents[1] / "examples"
    configs = sorted(examples.rglob("*.toml"))
    read = {}
    for config in configs:
        args = build_parser().parse_args(["train", "--config", str(config), "--out", "runs/x"])
        read[config] = train_configs(args)
    walk_commands = read[examples / "walk.toml"][0].command
    assert read[examples / "walk.toml"][1].init_from == "runs/walk-base/selected-wc.zip"
    steps = sorted((examples / "push-walk").glob("*.toml"))
    assert len(steps) == 7
    before = "runs/walk/selected-wc.zip"  # stage 2's export (examples/rebuild-policies.sh)
    for config in steps:
        env_cfg, train_cfg = read[config]
        assert env_cfg.command.fixed is None and env_cfg.command == walk_commands, config
        assert env_cfg.pushes.recovery == "all" and env_cfg.pushes.recovery_steps == 40, config
        assert train_cfg.init_from == before, config
        before = f"runs/push-walk/{config.stem}/policy.zip"
    last_env, last_train = read[examples / "push-walk-side-steps.toml"]
    assert last_train.init_from == "runs/push-walk/selected-wc.zip"
    step7_env = read[examples / "push-walk" / "7-fore-aft.toml"][0]
    assert last_env.pushes == dataclasses.replace(step7_env.pushes, recovery="imitation")
