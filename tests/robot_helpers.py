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
