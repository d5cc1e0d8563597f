"""Helpers of the robot-bus tests: a simulated Darwin-OP in a subprocess, and simple controllers
of the runtime's contract (lorm.hardware.loop.RobotController) that need no trained policy."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np

from lorm.sensors import ticks_to_angle

ROOT = Path(__file__).resolve().parents[1]
PYTHON = sys.executable


class HoldController:
    """Stands in a fixed pose (the reference's phase-0 targets); counts its steps."""

    observation = "robot"

    def __init__(self, pose=None):
        if pose is None:
            from lorm.reference.motion import load_reference

            pose = load_reference().actions[0]
        self.pose = np.asarray(pose, dtype=np.float64)
        self.steps = 0
        self.resets = []
        self.last_observation = None
        self.last_action = None

    def start_pose(self, command):
        return self.pose.copy()

    def reset(self):
        self.resets.append(self.steps)

    def step_raw(self, joint_ticks, gyro_raw, accel_raw, command):
        self.steps += 1
        q = ticks_to_angle(joint_ticks)
        self.last_observation = np.concatenate([q, gyro_raw, accel_raw, command])
        self.last_action = np.zeros(12)
        return self.pose.copy()


class Sim:
    """``lorm robot sim ARGS`` in a subprocess: ``.port`` its device path; ``stop()`` ends it
    (SIGTERM) and returns the ``--state-out`` JSON."""

    def __init__(self, tmp_path: Path, *args: str):
        self.state_path = tmp_path / f"sim-state-{os.getpid()}-{id(self)}.json"
        self.proc = subprocess.Popen(
            [PYTHON, "-m", "lorm.hardware.cli", "robot", "sim", "--state-out",
             str(self.state_path), *args],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
        )  # fmt: skip
        line = self.proc.stdout.readline().strip()
        if not line.startswith("/dev/"):
            self.proc.kill()
            raise RuntimeError(f"lorm robot sim did not print its port: {line!r} "
                               f"{self.proc.stderr.read()}")  # fmt: skip
        self.port = line

    def stop(self) -> dict:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        self.proc.wait(timeout=30)
        return json.loads(self.state_path.read_text())

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


class ReferenceController(HoldController):
    """Plays the reference gait's 18 joint-target phases open loop, one per step: the robot
    walks for about 3 s and then falls (after 99 steps through the simulated bus, 103 in the env
    with a zero residual: the engine itself walks on its 8 ms ticks, not on these 32 ms holds);
    enough for a run stopped mid-walk."""

    def __init__(self):
        from lorm.reference.motion import load_reference

        self.cycle = load_reference().actions
        super().__init__(self.cycle[0])
        self.phase = 0

    def reset(self):
        super().reset()
        self.phase = 0

    def step_raw(self, joint_ticks, gyro_raw, accel_raw, command):
        super().step_raw(joint_ticks, gyro_raw, accel_raw, command)
        targets = self.cycle[self.phase]
        self.phase = (self.phase + 1) % len(self.cycle)
        return targets.copy()


TEST_OPTIONS = dict(start_move_s=0.5, stop_move_s=0.5, power_on_wait_s=0.05,
                    overrun_steps=10**6, p_gain=251)  # fmt: skip
REPLY_TIMEOUT_MS = (
    500  # the test machine may be loaded: a late reply must not look like a silent one
)


def run_script(argv=None) -> None:
    """``python tests/robot_helpers.py PORT LOG hold|reference SECONDS``: the CLI's run path
    (open_bus, run_robot, finish: exit 1 on a fault stop) with a test controller."""
    from lorm.hardware.cli import finish, open_bus, run_robot
    from lorm.hardware.loop import RunOptions, constant_command

    port, log, kind, seconds = argv if argv is not None else sys.argv[1:]
    controller = HoldController() if kind == "hold" else ReferenceController()
    options = RunOptions(seconds=float(seconds) if float(seconds) > 0 else None, **TEST_OPTIONS)
    bus = open_bus(port, 1_000_000, REPLY_TIMEOUT_MS)
    try:
        stop = run_robot(controller, bus, constant_command([0.0, 0.0, 0.0]), options, log,
                         {"policy": kind, "port": port})  # fmt: skip
    finally:
        bus.close()
    finish(stop, log)


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT / "src"))
    run_script()
