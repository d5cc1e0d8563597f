"""``lorm robot run POLICY --keyboard`` against the simulated Darwin-OP (lorm.hardware.sim): keys
on a pseudo-terminal steer the command the run logs (w/s v_x ±0.05, a/d v_y ±0.025, q/e ω_z ±0.1,
space: stand), each axis held within the command ranges the policy was trained with
(env_config.command); a stdin that is not a terminal is refused before anything is sent.

The policy is a walk on robot observations trained for one PPO update (the plumbing only: it
need not walk); the run is ``python -m lorm.hardware.cli robot run``, the code ``lorm robot run``
runs, in a subprocess whose stdin is the slave of a pseudo-terminal."""

from __future__ import annotations

import os
import pty
import subprocess
import time

import numpy as np
import pytest

pytest.importorskip("dynamixel_sdk")

from robot_helpers import PYTHON, REPLY_TIMEOUT_MS, ROOT, Sim  # noqa: E402

from lorm.hardware.runlog import read_log  # noqa: E402

RUN_SECONDS = 5.0  # of walking: time for three batches of keys on a loaded machine
WAIT_S = 60.0  # the longest wait for the run to reach a stage


@pytest.fixture(scope="module")
def keyboard_policy(tmp_path_factory) -> str:
    """A walk on robot observations after one PPO update (about 5 s): its .zip."""
    from lorm.envs.config import LormConfig
    from lorm.training import get_preset, train

    run = tmp_path_factory.mktemp("keyboard-policy")
    cfg = get_preset(
        "fast", total_steps=256, num_envs=2, n_steps=128, batch_size=256, checkpoint_every=256
    )
    env = LormConfig(task="command", observation="robot", max_episode_steps=200)
    return str(train(env, cfg, run, quiet=True))


def _trained_ranges(policy: str) -> np.ndarray:
    from lorm.export_onnx import controller_for

    command = controller_for(policy).meta["env_config"]["command"]
    return np.array([command[k] for k in ("vx_range", "vy_range", "wz_range")])


def _run_argv(policy: str, port: str, log) -> list[str]:
    """The run, widened for a loaded test machine (reply timeout, overruns) and for a policy
    that may sway (tilt limit 90°): only the keys count here."""
    return [PYTHON, "-m", "lorm.hardware.cli", "robot", "run", policy, "--port", port,
            "--keyboard", "--seconds", str(RUN_SECONDS), "--log", str(log),
            "--reply-timeout-ms", str(REPLY_TIMEOUT_MS), "--overrun-steps", "1000000",
            "--tilt-limit", "90"]  # fmt: skip


def _run_commands(log_path) -> np.ndarray:
    """(N, 3) the command of every run step logged so far."""
    if not log_path.exists():
        return np.zeros((0, 3))
    steps = read_log(log_path)["steps"]
    return np.array([s["command"] for s in steps if s["mode"] == "run"]).reshape(-1, 3)


def _wait_for(log_path, proc, what: str, done) -> None:
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline and proc.poll() is None:
        if done(_run_commands(log_path)):
            return
        time.sleep(0.05)
    proc.kill()
    _, err = proc.communicate(timeout=30)
    raise AssertionError(f"the run never logged {what}: {_run_commands(log_path)[-5:]} {err}")


def test_keys_on_a_terminal_steer_the_logged_command_within_the_trained_ranges(
    tmp_path, keyboard_policy
):
    ranges = _trained_ranges(keyboard_policy)
    assert ranges.tolist() == [[0.0, 0.6], [-0.1, 0.1], [-0.5, 0.5]]  # LormConfig's defaults
    log_path = tmp_path / "keyboard.jsonl"
    master, slave = pty.openpty()
    with Sim(tmp_path, "--lockstep") as sim:
        proc = subprocess.Popen(_run_argv(keyboard_policy, sim.port, log_path), stdin=slave,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                cwd=ROOT)  # fmt: skip
        os.close(slave)
        n = 0

        def keys(data: bytes, what: str, command) -> None:
            """Send ``data`` once the run has logged 10 more steps, then wait for ``command``."""
            nonlocal n
            _wait_for(log_path, proc, f"{n + 10} run steps", lambda c: len(c) >= n + 10)
            os.write(master, data)
            _wait_for(log_path, proc, what, lambda c: np.allclose(c[-1], command, atol=1e-9))
            n = len(_run_commands(log_path))

        keys(b"w" * 6 + b"q", "0.3 m/s and 0.1 rad/s", [0.3, 0.0, 0.1])
        # Past every end: v_x 0.3 + 8 × 0.05 = 0.7, v_y -6 × 0.025 = -0.15, ω_z 0.1 - 8 × 0.1 = -0.7.
        keys(b"w" * 8 + b"d" * 6 + b"e" * 8, "the clamped command", [0.6, -0.1, -0.5])
        keys(b" ", "a stand (space)", [0.0, 0.0, 0.0])
        _, err = proc.communicate(timeout=WAIT_S)
        sim.stop()
    os.close(master)
    assert proc.returncode == 0, err
    assert "stop:" in err.strip().splitlines()[-1]
    log = read_log(log_path)
    assert log["stop"]["code"] == "seconds", log["stop"]
    commands = _run_commands(log_path)
    # 0 until the keys, then 0.3 m/s v_x and 0.1 rad/s ω_z, held for ten steps and more.
    assert np.array_equal(commands[0], [0.0, 0.0, 0.0])
    first = np.flatnonzero(np.all(np.isclose(commands, [0.3, 0.0, 0.1]), axis=1))
    assert len(first) >= 10 and np.all(commands[: first[0], 1] == 0.0)
    assert np.all(np.diff(commands[: first[0] + 1, 0]) >= 0)  # v_x only rose to it
    # No key took an axis past its trained range; each got to its end and stayed there.
    assert np.all(commands >= ranges[:, 0]) and np.all(commands <= ranges[:, 1])
    assert np.any(np.all(np.isclose(commands, [0.6, -0.1, -0.5]), axis=1))
    assert np.array_equal(commands[-1], [0.0, 0.0, 0.0])
    # Each key printed the command, clamped, on stderr.
    printed = [line.strip() for line in err.splitlines()]
    assert "command +0.30 +0.000 +0.10" in printed
    assert "command +0.60 +0.000 +0.10 (v_x at its trained limit)" in printed
    assert "command +0.60 -0.100 -0.50 (ω_z at its trained limit)" in printed
    # The run's stop line is a line of its own, not appended to the last command.
    assert any(line.startswith("lorm robot run: stop:") for line in err.split("\n")), err[-300:]


def test_keyboard_without_a_terminal_is_one_line_exit_2_and_nothing_sent(tmp_path, keyboard_policy):
    with Sim(tmp_path) as sim:
        r = subprocess.run(_run_argv(keyboard_policy, sim.port, tmp_path / "no.jsonl"),
                           stdin=subprocess.DEVNULL, capture_output=True, text=True, cwd=ROOT,
                           timeout=WAIT_S)  # fmt: skip
        state = sim.stop()
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lorm: error:") and "--keyboard" in lines[0]
    assert "terminal" in lines[0] and r.stdout == ""
    assert state["bytes_received"] == 0 and state["packets"] == {}
    assert not (tmp_path / "no.jsonl").exists()
