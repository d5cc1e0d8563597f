"""The environment-throughput benchmark measures what it says: its raw-physics case replays the
batched env's simulations exactly, and its last line is the JSON the issue asks for."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import env_throughput  # noqa: E402


def test_replay_reproduces_the_batched_env_bit_for_bit():
    groups, final_qpos, config = env_throughput.record_env(num_envs=4, steps=120)
    assert len(groups) == 120
    resets = sum(call[0] == "reset" for group in groups for call in group)
    assert resets >= 2  # the initial reset of all, and at least one fall (RSI, zero actions)
    for nthread in (1, 2):
        replay = env_throughput.Replay(groups, config, nthread)
        np.testing.assert_array_equal(replay.run_once(), final_qpos)
        # a second pass starts again from the recorded initial reset
        np.testing.assert_array_equal(replay.run_once(), final_qpos)


def test_batched_env_case_repeats_the_recorded_cycle():
    groups, final_qpos, _ = env_throughput.record_env(num_envs=4, steps=30)
    case = env_throughput.BatchedEnv(4, 1, cycle=30)
    for _ in range(2):
        for _ in range(30):
            case.step()
        np.testing.assert_array_equal(case.env.sim.qpos, final_qpos)


def test_last_line_is_the_json_summary(capsys):
    env_throughput.main(["--num-envs", "4", "--seconds", "0.4", "--rounds", "1", "--record", "20"])
    lines = capsys.readouterr().out.strip().splitlines()
    summary = json.loads(lines[-1])
    assert {"raw_physics_sps", "batched_env_sps", "single_env_sps", "ratio"} <= set(summary)
    assert all(summary[k] > 0 for k in summary)
    assert summary["ratio"] == round(summary["ratio"], 4)
    assert any("bit-identical: True" in line for line in lines)


def test_push_resistance_runs_pushed_episodes(tiny_policy):
    import push_resistance

    from lorm.policies import load_policy

    policy = load_policy(tiny_policy)
    result = push_resistance.withstands(policy, (2.0, 0.0), seeds=[0, 1], steps=120, duration=4)
    assert set(result) == {"falls", "mean_speed_mps"}
    assert 0 <= result["falls"] <= 2 and np.isfinite(result["mean_speed_mps"])
