"""The recorded reference motion: one gait cycle of 18 phases (paper "General framework", Table 2).

At each phase k = 0..17 the file holds

=========  =========  =====================================================================
array      shape      meaning
=========  =========  =====================================================================
states     (18, 35)   the 35-D state of paper Table 2 (see lorm.robot.state) at phase k
actions    (18, 20)   the joint targets sent at phase k (the reference action, rad)
qpos       (18, nq)   full MuJoCo position; torso x, y = 0 and yaw relative to the cycle start
qvel       (18, nv)   full MuJoCo velocity, in the same frame (for random state initialisation)
=========  =========  =====================================================================

plus metadata (format version, gait-engine parameters, the robot checksum, timesteps, servo model).
A reference whose robot checksum differs from the current model is refused with a clear error.
"""

from __future__ import annotations

import dataclasses
import json
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lorm.robot.constants import HALF_PHASES, NUM_PHASES
from lorm.robot.state import STATE_DIM
from lorm.symmetry import mirror_free_joint, mirror_joints, mirror_state
from lorm.utils import atomic_output

FORMAT_VERSION = 1
PACKAGE_REFERENCE = Path(__file__).resolve().parent.parent / "data" / "reference_webots.npz"


def reference_path(servo: str) -> Path:
    """Where the package keeps the reference recorded with ``servo``."""
    return PACKAGE_REFERENCE.with_name(f"reference_{servo}.npz")


@dataclass(frozen=True)
class ReferenceMotion:
    states: np.ndarray
    actions: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    metadata: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.states.shape != (NUM_PHASES, STATE_DIM):
            raise ValueError(
                f"reference states must be {(NUM_PHASES, STATE_DIM)}, got {self.states.shape}"
            )
        if self.actions.shape != (NUM_PHASES, 20):
            raise ValueError(
                f"reference actions must be {(NUM_PHASES, 20)}, got {self.actions.shape}"
            )
        for name in ("states", "actions", "qpos", "qvel"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ValueError(f"reference {name} contain NaN or inf")

    def symmetrized(self) -> ReferenceMotion:
        """Phases 9-17 replaced by the exact mirror of phases 0-8 (paper "Symmetrization of
        reference"), so that phase k + 9 == mirror(phase k) for k = 0..8."""
        h = HALF_PHASES
        states, actions = self.states.copy(), self.actions.copy()
        qpos, qvel = self.qpos.copy(), self.qvel.copy()
        states[h:] = mirror_state(states[:h], "exact")
        actions[h:] = mirror_joints(actions[:h])
        # MuJoCo orders joints by the body tree; the recorder stores their addresses.
        jq, jv = np.array(self.metadata["joint_qpos"]), np.array(self.metadata["joint_qvel"])
        qpos[h:, :7], qvel[h:, :6] = mirror_free_joint(qpos[:h, :7], qvel[:h, :6])
        qpos[h:, jq] = mirror_joints(qpos[:h, jq])
        qvel[h:, jv] = mirror_joints(qvel[:h, jv])
        meta = dict(self.metadata, symmetrized=True)
        return dataclasses.replace(
            self, states=states, actions=actions, qpos=qpos, qvel=qvel, metadata=meta
        )

    def save(self, path: Path | str) -> Path:
        """Write atomically (temporary file in the same folder, then rename)."""
        arrays = {
            "states": self.states,
            "actions": self.actions,
            "qpos": self.qpos,
            "qvel": self.qvel,
        }
        return write_reference_file(path, arrays, self.metadata, FORMAT_VERSION)


def write_reference_file(path: Path | str, arrays: dict, metadata: dict, version: int) -> Path:
    """Write a reference ``.npz`` atomically (the file :func:`read_reference_file` reads):
    ``arrays`` and the JSON ``metadata`` stamped with its format ``version`` and ``written_with``,
    the versions and processor of the writer (:func:`lorm.utils.environment_versions`; a
    recording repeats bit for bit on one kind of processor only). The files shipped before
    2026-12-17 lack ``written_with``."""
    from lorm.utils import environment_versions

    path = Path(path)
    meta = dict(metadata, format_version=version, written_with=environment_versions())
    with atomic_output(path, suffix=".npz") as tmp:
        np.savez_compressed(tmp, **arrays, metadata=np.array(json.dumps(meta, sort_keys=True)))
    return path


def load_reference(
    path: Path | str | None = None, servo: str = "webots", expected_checksum: str | None = None
) -> ReferenceMotion:
    """Load a reference file (default: the one shipped for ``servo``).

    Raises ``FileNotFoundError`` for a missing file and ``ValueError`` for a corrupt file, another
    format version, or a robot checksum that differs from ``expected_checksum``.
    """
    path = Path(path) if path is not None else reference_path(servo)

    def make(z, meta):
        return ReferenceMotion(z["states"], z["actions"], z["qpos"], z["qvel"], meta)

    return read_reference_file(
        path, "reference motion file", "lorm reference build", FORMAT_VERSION, expected_checksum,
        make,
    )  # fmt: skip


def read_reference_file(path: Path, what: str, build: str, version: int, expected_checksum, make):
    """Open a reference ``.npz`` written by lorm and ``make(npz, metadata)`` from it, refusing a
    missing file (``FileNotFoundError``), a corrupt one, another format ``version`` or another
    robot checksum (``ValueError``, each saying to rebuild it with ``build``)."""
    if not path.exists():
        raise FileNotFoundError(f"{what} {path} not found; build it with `{build}`")
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["metadata"]))
            obj = make(z, meta)
    except (OSError, EOFError, KeyError, ValueError, zipfile.BadZipFile, zlib.error) as exc:
        raise ValueError(f"{what} {path} is corrupt or incomplete: {exc}") from exc
    if meta.get("format_version") != version:
        raise ValueError(
            f"{what} {path} has format version {meta.get('format_version')}, "
            f"this lorm reads version {version}; rebuild it with `{build}`"
        )
    if expected_checksum is not None and meta.get("robot_checksum") != expected_checksum:
        raise ValueError(
            f"{what} {path} was recorded on robot model {meta.get('robot_checksum')}, "
            f"but the current model is {expected_checksum}; rebuild it with `{build}`"
        )
    return obj
