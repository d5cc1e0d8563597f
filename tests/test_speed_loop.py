"""The forward-speed loop (lorm.speed_loop): its integral, its limits, standing still, what the
policy sees in an episode, and its command-line option."""

from __future__ import annotations

import dataclasses
import json
import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lorm.cli import main
from lorm.envs.config import CommandConfig, LormConfig
from lorm.evaluation.runner import run_episode
from lorm.policies import shipped_policies
from lorm.robot.constants import CONTROL_DT
from lorm.speed_loop import (
    FORWARD_VELOCITY_INDEX,
    SIDEWAYS_VELOCITY_INDEX,
    SpeedLoop,
    SpeedLoopConfig,
    chosen_loop,
    loop_from_metadata,
    parse_setting,
)

CMD = 71  # the command's v_x in a 74-D observation


def _obs(vx_cmd, vx_measured, n=1):
    obs = np.zeros((n, 74), dtype=np.float32)
    obs[:, CMD] = vx_cmd
    obs[:, FORWARD_VELOCITY_INDEX] = vx_measured
    return obs


def test_the_integral_starts_after_one_window_and_grows_with_the_error():
    loop = SpeedLoop(SpeedLoopConfig(ki=0.5, limit=0.1, window=4), 1, CMD, (0.0, 0.65))
    seen = [float(loop(_obs(0.3, 0.34))[0, CMD]) for _ in range(6)]
    assert seen[:3] == pytest.approx([0.3] * 3)  # the window is not full yet
    step = 0.5 * (0.3 - 0.34) * CONTROL_DT
    assert seen[3:] == pytest.approx([0.3 + step, 0.3 + 2 * step, 0.3 + 3 * step], abs=1e-6)


def test_the_correction_stops_at_its_limit_and_at_the_trained_range():
    loop = SpeedLoop(SpeedLoopConfig(ki=100.0, limit=0.05, window=1), 1, CMD, (0.0, 0.65))
    for _ in range(50):
        slow = loop(_obs(0.3, 0.0))
    assert float(slow[0, CMD]) == pytest.approx(0.35)
    loop.reset()
    for _ in range(50):
        fast = loop(_obs(0.63, 0.0))
    assert float(fast[0, CMD]) == pytest.approx(0.65)  # the top of the trained range


def test_standing_stays_standing_and_resets_the_integral():
    loop = SpeedLoop(SpeedLoopConfig(ki=10.0, window=1), 1, CMD, (0.0, 0.65))
    for _ in range(20):
        loop(_obs(0.2, 0.1))
    assert loop.integral[0] > 0
    stand = loop(_obs(0.0, 0.05))
    assert float(stand[0, CMD]) == 0.0 and loop.integral[0] == 0.0


def test_episodes_are_independent_and_only_the_forward_command_changes():
    loop = SpeedLoop(SpeedLoopConfig(ki=10.0, window=1), 2, CMD, (0.0, 0.65))
    obs = _obs(0.3, 0.3, n=2)
    obs[1, FORWARD_VELOCITY_INDEX] = 0.2
    obs[:, 72:] = (0.05, -0.2)
    for _ in range(3):
        out = loop(obs)
    assert float(out[0, CMD]) == pytest.approx(0.3) and float(out[1, CMD]) > 0.3
    np.testing.assert_array_equal(np.delete(out, CMD, axis=1), np.delete(obs, CMD, axis=1))
    assert float(obs[1, CMD]) == pytest.approx(0.3)  # the caller's array is not changed
    with pytest.raises(ValueError, match="holds 2 episodes"):
        loop(obs[:1])


def test_the_sideways_integral_shapes_v_y_within_its_limit_and_range():
    """Off by default; with k_i,y it integrates the sideways error over the same window, bounded by
    limit_y and the trained v_y range, only while the user's v_x > 0; v_x's own loop unchanged."""
    obs = _obs(0.1, 0.1)
    obs[:, CMD + 1] = 0.05
    obs[:, SIDEWAYS_VELOCITY_INDEX] = 0.09  # overshooting to the left
    off = SpeedLoop(SpeedLoopConfig(window=2), 1, CMD, (0.0, 0.65), (-0.1, 0.1))
    assert [float(off(obs)[0, CMD + 1]) for _ in range(5)] == pytest.approx([0.05] * 5)
    on = SpeedLoop(SpeedLoopConfig(ki=0.0, window=2, ki_y=2.0, limit_y=0.03), 1, CMD, (0.0, 0.65),
                   (-0.1, 0.1))  # fmt: skip
    seen = [float(on(obs)[0, CMD + 1]) for _ in range(4)]
    step = 2.0 * (0.05 - 0.09) * CONTROL_DT
    assert seen == pytest.approx([0.05, 0.05 + step, 0.05 + 2 * step, 0.05 + 3 * step], abs=1e-6)
    assert float(on(obs)[0, CMD]) == pytest.approx(0.1)  # k_i 0: v_x passes
    for _ in range(200):
        last = float(on(obs)[0, CMD + 1])
    assert last == pytest.approx(0.02)  # the limit
    obs[:, CMD + 1], obs[:, SIDEWAYS_VELOCITY_INDEX] = 0.09, -0.5
    wide = SpeedLoop(SpeedLoopConfig(window=1, ki_y=50.0, limit_y=0.5), 1, CMD, (0.0, 0.65),
                     (-0.1, 0.1))  # fmt: skip
    for _ in range(50):
        last = float(wide(obs)[0, CMD + 1])
    assert last == pytest.approx(0.1)  # the trained range
    obs[:, CMD] = 0.0
    assert float(wide(obs)[0, CMD + 1]) == pytest.approx(0.09) and wide.integral_y[0] == 0.0


@pytest.mark.parametrize(("mirror", "measured_flips"), [("exact", True), ("joints", False)])
def test_the_sideways_integral_reads_and_writes_mirrored_rows_unmirrored(mirror, measured_flips):
    """At phases 9-17 under state-action symmetry the observation holds the command's v_y with
    its sign flipped, and with the exact mirror the measured v_y too (the paper's joint mirror
    leaves the state's v_y): the loop measures the true sideways speed (the gait's sway, mirrored
    every half cycle, is no steady speed) and writes the shaped v_y back mirrored."""
    cfg = SpeedLoopConfig(ki=0.0, window=2, ki_y=2.0)
    plain = SpeedLoop(cfg, 1, CMD, (0.0, 0.65), (-0.1, 0.1), mirror)
    flipping = SpeedLoop(cfg, 1, CMD, (0.0, 0.65), (-0.1, 0.1), mirror)
    for k in range(6):
        obs = _obs(0.1, 0.1)
        obs[:, CMD + 1], obs[:, SIDEWAYS_VELOCITY_INDEX] = 0.05, 0.08
        true = float(plain(obs)[0, CMD + 1])
        mirrored = np.array([k % 2 == 1])
        if mirrored[0]:
            obs[:, CMD + 1] *= -1.0
            obs[:, SIDEWAYS_VELOCITY_INDEX] *= -1.0 if measured_flips else 1.0
        seen = float(flipping(obs, mirrored)[0, CMD + 1])
        assert seen == pytest.approx(-true if mirrored[0] else true, abs=1e-9)
    assert true < 0.05 and flipping.integral_y[0] == pytest.approx(plain.integral_y[0])
    with pytest.raises(ValueError, match="unknown mirror mode 'x'; valid choices: joints, exact"):
        SpeedLoop(cfg, 1, CMD, (0.0, 0.65), mirror="x")


def test_the_proportional_term_passes_on_a_speed_change_beyond_the_deadband():
    cfg = SpeedLoopConfig(ki=0.0, kp=2.0, deadband=0.1, kp_window=2)
    loop = SpeedLoop(cfg, 1, CMD, (0.0, 0.65))
    first = float(loop(_obs(0.3, 0.0))[0, CMD])  # one observation of two: not ready
    assert first == pytest.approx(0.3)
    inside = float(loop(_obs(0.3, 0.35))[0, CMD])  # mean 0.175: 0.125 slow, 0.025 beyond
    assert inside == pytest.approx(0.3 - 2.0 * 0.025)
    near = [float(loop(_obs(0.3, v))[0, CMD]) for v in (0.25, 0.36)]  # within the deadband
    assert near == pytest.approx([0.3, 0.3])
    pushed = float(loop(_obs(0.3, 0.66))[0, CMD])  # mean 0.51: 0.21 fast, 0.11 beyond
    assert pushed == pytest.approx(0.3 + 2.0 * 0.11)
    assert float(loop(_obs(0.3, 1.5))[0, CMD]) == pytest.approx(0.65)  # the trained range
    assert float(loop(_obs(0.0, 1.5))[0, CMD]) == 0.0  # standing stays standing


def test_both_terms_add_up():
    both = SpeedLoop(SpeedLoopConfig(ki=5.0, window=1, kp=1.0, deadband=0.0, kp_window=1), 1,
                     CMD, (0.0, 0.65))  # fmt: skip
    seen = [float(both(_obs(0.3, 0.2))[0, CMD]) for _ in range(3)]
    integral = [5.0 * 0.1 * CONTROL_DT * k for k in (1, 2, 3)]
    assert seen == pytest.approx([0.3 + i - 0.1 for i in integral], abs=1e-6)


@settings(max_examples=60, deadline=None)
@given(
    command=st.lists(st.floats(-0.1, 0.7), min_size=1, max_size=40),
    measured=st.lists(st.floats(-1.0, 1.0), min_size=40, max_size=40),
    ki=st.floats(0.0, 50.0),
    limit=st.floats(0.0, 0.3),
    window=st.integers(1, 20),
)
def test_the_shaped_command_stays_within_its_limit_and_range(command, measured, ki, limit, window):
    cfg = SpeedLoopConfig(ki=ki, limit=limit, window=window, kp=0.0)  # the integral alone
    loop = SpeedLoop(cfg, 1, CMD, (0.0, 0.65))
    for k, v in enumerate(measured):
        c = np.float32(command[k % len(command)])
        shaped = float(loop(_obs(c, v))[0, CMD])
        if c <= 0:
            assert shaped == float(c)
        else:
            assert 0.0 <= shaped <= 0.65 + 1e-7
            assert abs(shaped - min(float(c), 0.65)) <= limit + 1e-6


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"ki": -0.1}, "speed_loop.ki must be a finite number in [0, inf] 1/s; got -0.1"),
        ({"ki": math.nan}, "speed_loop.ki must be a finite number in [0, inf] 1/s; got nan"),
        ({"limit": True}, "speed_loop.limit must be a number in [0, inf] m/s; got True"),
        ({"window": 0}, "speed_loop.window must be an integer >= 1; got 0"),
        ({"kp": -1.0}, "speed_loop.kp must be a finite number in [0, inf]; got -1.0"),
        (
            {"deadband": -0.1},
            "speed_loop.deadband must be a finite number in [0, inf] m/s; got -0.1",
        ),
        ({"kp_window": 0}, "speed_loop.kp_window must be an integer >= 1; got 0"),
        ({"ki_y": -1.0}, "speed_loop.ki_y must be a finite number in [0, inf] 1/s; got -1.0"),
        ({"limit_y": -0.1}, "speed_loop.limit_y must be a finite number in [0, inf] m/s; got -0.1"),
    ],
)
def test_bad_settings_are_refused(changes, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        SpeedLoopConfig(**changes)


def test_the_policy_sees_the_shaped_command_and_the_env_keeps_the_given_one():
    """An episode with the loop: the policy's observations carry the shaped v_x once a window is
    in, the recorded command (and so the reference and the metrics) the command as given."""
    cfg = LormConfig(task="command", command=CommandConfig(fixed=(0.3, 0.0, 0.0)),
                     init="fsi", action_noise_std=0.0)  # fmt: skip
    seen = []

    def policy(obs):
        seen.append(float(obs[0, CMD]))
        return np.zeros((1, 12))

    rollout, _ = run_episode(policy, cfg, steps=60, speed_loop=SpeedLoopConfig(window=5))
    assert np.all(rollout.command[:, 0] == 0.3)
    assert seen[:4] == pytest.approx([0.3] * 4)
    assert any(abs(v - 0.3) > 1e-4 for v in seen[5:])
    with pytest.raises(ValueError, match="needs a commanded policy"):
        run_episode(policy, LormConfig(), steps=2, speed_loop=SpeedLoopConfig())


def test_eval_cli_runs_the_loop_and_refuses_it_without_a_command(capsys):
    assert main(["eval", "walk", "--command", "0.1", "0", "0", "--steps", "60", "--json",
                 "--speed-loop"]) == 0  # fmt: skip
    metrics = json.loads(capsys.readouterr().out)
    assert metrics["speed_loop"] == _file_loop(shipped_policies()["walk"])  # walk's own loop
    assert metrics["command"] == [0.1, 0.0, 0.0]
    assert main(["eval", "fast-plain", "--steps", "5", "--speed-loop"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("lorm: error: --speed-loop needs a commanded policy")


def test_a_policy_files_loop_and_the_choice_of_loop():
    own = SpeedLoopConfig(ki=0.1)
    assert loop_from_metadata({}) is None and loop_from_metadata({"speed_loop": None}) is None
    assert loop_from_metadata({"speed_loop": dataclasses.asdict(own)}) == own
    with pytest.raises(ValueError, match="speed_loop must be null or a table of ki, limit"):
        loop_from_metadata({"speed_loop": {"gain": 1}})
    with pytest.raises(ValueError, match="speed_loop.kp must be a finite number"):
        loop_from_metadata({"speed_loop": {"kp": -1}})
    assert chosen_loop(None, own) is own and chosen_loop(None, None) is None
    assert chosen_loop(True, own) is own and chosen_loop(True, None) == SpeedLoopConfig()
    assert chosen_loop(False, own) is None


def test_export_writes_a_policy_again_with_its_loop_and_eval_runs_it(tmp_path, capsys):
    """`lorm export POLICY --out NEW.zip --speed-loop` keeps the network and metadata, sets the
    loop and records the regression episode again in it; eval and the bench then run it unless
    --no-speed-loop; refused without a command."""
    source = tmp_path / "alone.zip"  # the shipped walk without its loop, then with the default
    assert main(["export", "walk", "--no-speed-loop", "--out", str(source)]) == 0
    out = tmp_path / "w.zip"
    assert main(["export", str(source), "--speed-loop", "--out", str(out)]) == 0
    assert out.read_bytes() == source.read_bytes()
    old, new = (json.loads(p.with_suffix(".json").read_text()) for p in (source, out))
    assert new["speed_loop"] == dataclasses.asdict(SpeedLoopConfig())
    assert new["provenance"]["rewrite_command"].split()[0] == "lorm"  # (pytest's argv here)
    assert new["regression"]["in_speed_loop"] and not old["regression"]["in_speed_loop"]
    for meta in (old, new):  # the episode recorded again, in the loop
        meta.pop("speed_loop", None), meta["provenance"].pop("rewrite_command", None)
        meta.pop("regression")
    assert new == old
    capsys.readouterr()
    args = ["eval", str(out), "--command", "0.1", "0", "0", "--steps", "30", "--json"]
    assert main(args) == 0
    assert json.loads(capsys.readouterr().out)["speed_loop"] == _file_loop(out)
    assert main([*args, "--no-speed-loop"]) == 0
    assert "speed_loop" not in json.loads(capsys.readouterr().out)
    off = tmp_path / "off.zip"
    assert main(["export", str(out), "--no-speed-loop", "--out", str(off)]) == 0
    assert json.loads(off.with_suffix(".json").read_text())["speed_loop"] is None
    capsys.readouterr()
    assert main(["export", "fast-plain", "--speed-loop", "--out", str(tmp_path / "f.zip")]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "the speed loop needs a commanded policy" in err and not (tmp_path / "f.zip").exists()
    assert main(["export", "walk", "--speed-loop"]) == 2
    assert "give --out NAME.zip" in capsys.readouterr().err


def test_settings_name_a_field_and_change_the_loop_in_use():
    assert parse_setting("kp=1") == ("kp", 1.0) and parse_setting("kp_window=6") == ("kp_window", 6)
    for item, message in (("kpp=1", "NAME one of ki, limit, window, kp, deadband, kp_window, ki_y"),
                          ("kp", "give NAME=VALUE"), ("kp=x", "kp must be a number"),
                          ("window=2.5", "window must be an integer"),
                          ("kp=-1", "speed_loop.kp must be")):  # fmt: skip
        with pytest.raises(ValueError, match=re.escape(f"--speed-loop-set {item!r}: ") + ".*"
                           + re.escape(message)):  # fmt: skip
            parse_setting(item)
    own = SpeedLoopConfig(ki=0.1)
    assert chosen_loop(None, own, {"kp": 1.0}) == SpeedLoopConfig(ki=0.1, kp=1.0)
    assert chosen_loop(True, None, {"kp": 1.0}) == SpeedLoopConfig(kp=1.0)
    assert chosen_loop(None, own, {}) is own
    with pytest.raises(ValueError, match="cannot go with --no-speed-loop"):
        chosen_loop(False, own, {"kp": 1.0})


def test_speed_loop_set_on_eval_and_export(tmp_path, capsys):
    """--speed-loop-set runs (eval) or writes (export) the loop with those settings changed: a
    file's own loop keeps its other settings; eval's JSON says which loop ran."""
    own = SpeedLoopConfig(**_file_loop(shipped_policies()["walk"]))  # walk's file names its loop
    args = ["eval", "walk", "--command", "0.3", "0", "0", "--steps", "30", "--json"]
    assert main([*args, "--speed-loop-set", "kp=1", "deadband=0.2"]) == 0
    ran = json.loads(capsys.readouterr().out)["speed_loop"]
    assert ran == dataclasses.asdict(dataclasses.replace(own, kp=1.0, deadband=0.2))
    first, second = tmp_path / "a.zip", tmp_path / "b.zip"
    assert main(["export", "walk", "--speed-loop-set", "kp=1", "--out", str(first)]) == 0
    assert _file_loop(first) == dataclasses.asdict(dataclasses.replace(own, kp=1.0))
    assert main(["export", str(first), "--speed-loop-set", "ki=0.1", "--out", str(second)]) == 0
    assert _file_loop(second) == dataclasses.asdict(dataclasses.replace(own, ki=0.1, kp=1.0))
    capsys.readouterr()
    assert main(["export", str(first), "--no-speed-loop", "--speed-loop-set", "kp=2",
                 "--out", str(tmp_path / "c.zip")]) == 2  # fmt: skip
    assert "cannot go with --no-speed-loop" in capsys.readouterr().err
    assert not (tmp_path / "c.zip").exists()


def _file_loop(path):
    return json.loads(path.with_suffix(".json").read_text())["speed_loop"]
