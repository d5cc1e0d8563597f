"""One recorded episode (a rollout) and its ``.npz`` file format.

A :class:`Rollout` holds everything the metrics (:mod:`lorm.evaluation.metrics`), the paper-figure
plots (:mod:`lorm.viz.plots`) and the video writer (:mod:`lorm.viz.video`) need, so those are pure
functions of recorded data and never need the env.

Indexing: every array has ``steps + 1`` rows indexed by the control step ``k = 0..steps``; row 0 is
the start state (after reset), row ``k`` the state after ``k`` control steps, i.e. at time
``k * control_dt`` seconds.

File format (``save`` / ``load``): one uncompressed ``.npz`` (a zip of ``.npy`` arrays, no pickles)
with the arrays under their field names, the scalars as 0-d arrays, ``None`` written as a missing
key plus a ``<name>__is_none`` flag, and ``format_version`` (currently 1). ``command`` (task
"command" only) is optional: files without it load with ``command = None``.
"""

from __future__ import annotations

import dataclasses
import os
import zipfile
from pathlib import Path

import numpy as np

from lorm.robot.constants import NUM_JOINTS
from lorm.utils import atomic_output

FORMAT_VERSION = 1

# Array fields and their per-row width (None: any width, e.g. qpos whose width is the model's nq).
ARRAY_FIELDS: dict[str, int | None] = {
    "base_pos": 3,
    "euler": 3,
    "base_lin_vel": 3,
    "base_ang_vel": 3,
    "joint_pos": NUM_JOINTS,
    "qpos": None,
    "push_force": 3,
}
_OPTIONAL_SCALARS = ("seed", "target_speed_mps", "fall_step")


@dataclasses.dataclass
class Rollout:
    """One recorded episode; arrays have ``steps + 1`` rows, row ``k`` at time ``k * control_dt``.

    Attributes:
        base_pos: (n, 3) torso position in the world frame, m.
        euler: (n, 3) torso roll, pitch, yaw, rad (z-up world frame; yaw about +z).
        base_lin_vel: (n, 3) torso linear velocity in the world frame, m/s.
        base_ang_vel: (n, 3) torso angular velocity, rad/s.
        joint_pos: (n, 20) servo angles, rad, in ``constants.JOINT_NAMES`` order.
        qpos: (n, nq) full MuJoCo ``qpos`` (for video replay).
        push_force: (n, 3) external force on the torso at that step, N, world frame (zeros = none).
        control_dt: seconds per control step (paper: 0.032 s, ``constants.CONTROL_DT``).
        terrain: terrain name, e.g. ``"plain"``.
        seed: reset seed, or None.
        target_speed_mps: commanded forward speed for speed tracking (paper Fig. 14), m/s, or None
            for "as fast as possible".
        fall_step: control step at which the episode terminated by a fall, or None if it did not.
        steps: number of control steps actually run (``n - 1``).
        policy: name/label of the policy that produced the episode (e.g. ``"reference"``).
        command: (n, 3) velocity command (v_x m/s, v_y m/s, ω_z rad/s) in force during the step
            that ends at row k (row 0: the first command), or None for tasks without a command.
    """

    base_pos: np.ndarray
    euler: np.ndarray
    base_lin_vel: np.ndarray
    base_ang_vel: np.ndarray
    joint_pos: np.ndarray
    qpos: np.ndarray
    push_force: np.ndarray
    control_dt: float
    terrain: str
    seed: int | None
    target_speed_mps: float | None
    fall_step: int | None
    steps: int
    policy: str = ""
    command: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.command is not None:
            self.command = np.asarray(self.command, dtype=np.float64)
        for name in ARRAY_FIELDS:
            setattr(self, name, np.asarray(getattr(self, name), dtype=np.float64))
        self.control_dt = float(self.control_dt)
        self.steps = int(self.steps)
        self.terrain = str(self.terrain)
        self.policy = str(self.policy)
        self.seed = None if self.seed is None else int(self.seed)
        self.fall_step = None if self.fall_step is None else int(self.fall_step)
        if self.target_speed_mps is not None:
            self.target_speed_mps = float(self.target_speed_mps)
        self.validate()

    # ------------------------------------------------------------------ checks and helpers
    def validate(self) -> None:
        """Raise ``ValueError`` naming the field if shapes or scalars are inconsistent."""
        if self.steps < 0:
            raise ValueError(f"Rollout.steps must be >= 0, got {self.steps}")
        if not (np.isfinite(self.control_dt) and self.control_dt > 0):
            raise ValueError(
                f"Rollout.control_dt must be a positive number of s, got {self.control_dt}"
            )
        n = self.steps + 1
        for name, width in ARRAY_FIELDS.items():
            arr = getattr(self, name)
            if arr.ndim != 2 or arr.shape[0] != n or (width is not None and arr.shape[1] != width):
                want = f"({n}, {width if width is not None else 'nq'})"
                raise ValueError(
                    f"Rollout.{name} must have shape {want} (steps + 1 = {n} rows), got {arr.shape}"
                )
        if self.command is not None and self.command.shape != (n, 3):
            raise ValueError(
                f"Rollout.command must have shape ({n}, 3) or be None, got {self.command.shape}"
            )
        if self.fall_step is not None and not 0 <= self.fall_step <= self.steps:
            raise ValueError(
                f"Rollout.fall_step must be in [0, steps={self.steps}] or None, got {self.fall_step}"
            )
        if self.target_speed_mps is not None and not np.isfinite(self.target_speed_mps):
            raise ValueError(
                f"Rollout.target_speed_mps must be finite, got {self.target_speed_mps}"
            )

    @property
    def num_rows(self) -> int:
        """Number of recorded rows, ``steps + 1``."""
        return self.steps + 1

    @property
    def time(self) -> np.ndarray:
        """(n,) time of each row, s: ``k * control_dt``."""
        return np.arange(self.num_rows) * self.control_dt

    @property
    def duration_s(self) -> float:
        """Episode duration, s: ``steps * control_dt``."""
        return self.steps * self.control_dt

    # ------------------------------------------------------------------ file format
    def save(self, path: str | os.PathLike) -> Path:
        """Write the rollout to ``path`` (``.npz``) atomically (temp file + ``os.replace``).

        Returns the path written. The parent directory is created if needed.
        """
        path = Path(path)
        payload: dict[str, np.ndarray] = {"format_version": np.asarray(FORMAT_VERSION)}
        for name in ARRAY_FIELDS:
            payload[name] = getattr(self, name)
        payload["control_dt"] = np.asarray(self.control_dt)
        payload["steps"] = np.asarray(self.steps)
        payload["terrain"] = np.asarray(self.terrain)
        payload["policy"] = np.asarray(self.policy)
        for name in _OPTIONAL_SCALARS:
            value = getattr(self, name)
            payload[f"{name}__is_none"] = np.asarray(value is None)
            if value is not None:
                payload[name] = np.asarray(value)
        if self.command is not None:
            payload["command"] = self.command
        with atomic_output(path, suffix=".npz") as tmp:
            np.savez(tmp, **payload)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> Rollout:
        """Read a rollout written by :meth:`save`.

        Raises:
            FileNotFoundError: if ``path`` does not exist.
            ValueError: if the file is not a valid rollout ``.npz`` (corrupt, truncated, wrong
                format version, missing keys or inconsistent shapes); the message names the file.
        """
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"no rollout file at {path}")
        try:
            with np.load(path, allow_pickle=False) as data:
                files = set(data.files)
                if "format_version" not in files:
                    raise ValueError("missing 'format_version' (not a lorm rollout file?)")
                version = int(data["format_version"])
                if version != FORMAT_VERSION:
                    raise ValueError(
                        f"format_version {version} is not supported (expected {FORMAT_VERSION})"
                    )
                kwargs: dict[str, object] = {name: data[name] for name in ARRAY_FIELDS}
                kwargs["control_dt"] = float(data["control_dt"])
                kwargs["steps"] = int(data["steps"])
                kwargs["terrain"] = str(data["terrain"])
                kwargs["policy"] = str(data["policy"])
                for name in _OPTIONAL_SCALARS:
                    is_none = bool(data[f"{name}__is_none"])
                    kwargs[name] = None if is_none else data[name].item()
                kwargs["command"] = data["command"] if "command" in files else None
        except ValueError as exc:
            raise ValueError(f"invalid rollout file {path}: {exc}") from exc
        except (KeyError, OSError, EOFError, zipfile.BadZipFile, TypeError) as exc:
            raise ValueError(
                f"corrupt or mismatched rollout file {path}: {type(exc).__name__}: {exc}. "
                "Re-record the rollout (files are written by Rollout.save)."
            ) from exc
        try:
            return cls(**kwargs)  # type: ignore[arg-type]
        except ValueError as exc:
            raise ValueError(f"invalid rollout file {path}: {exc}") from exc
