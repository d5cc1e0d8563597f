"""A reference that follows a velocity command: the walking engine's cycle over a grid of its own
step commands, interpolated (the LORM idea, a *feasible* reference from the traditional controller,
extended to a commanded walk).

The engine's inputs are exactly a step length ``x_move_m``, a sideways step ``y_move_m`` and a turn
``a_move_rad`` (FACTS §4a "Commands"). :func:`record_reference_grid` records one steady 18-phase
cycle (as :func:`lorm.reference.record.record_reference` does) at every point of
:data:`ENGINE_GRID`; :class:`CommandedReference` maps a body-velocity command (v_x [m/s], v_y [m/s],
ω_z [rad/s]) to engine commands with :func:`engine_command` and interpolates the grid's cycles
multilinearly, per phase.

The grid's engine walks open loop only up to about 0.09 m/s forward, 0.05-0.1 m/s backward, ±0.02 m/s
sideways and ±0.5 rad/s of turn (docs/RESULTS.md "Commanded reference"); a command beyond that gets
the engine's largest step in its direction, and the policy has to outperform the reference, as in
the paper's fast task. The backward steps (x_move < 0, for v_x < 0) were added on 2026-12-20 (run
v42); the shipped ``walk`` is trained on v_x >= 0 only, and the grid's cycles at x_move >= 0 are the
ones it was trained on, bit for bit.

Grid file (``lorm/data/reference_grid_webots.npz``): arrays ``states`` (nx, ny, na, 18, 35),
``actions`` (..., 18, 20), ``qpos`` (..., 18, nq), ``qvel`` (..., 18, nv), the grid axes
``x_move_m``, ``y_move_m``, ``a_move_rad`` and JSON ``metadata`` (format version, robot checksum,
engine parameters, the measured open-loop velocity of every grid cycle).

Symmetry: the grid is symmetric in y and a, and the engine's cycle for command c, half a cycle later,
is the mirror image of its cycle for the mirrored command (y, a -> -y, -a). :meth:`lookup` with
``symmetrized=True`` builds phases 9-17 for c from the mirror of phases 0-8 for mirror(c), the
commanded form of the paper's "Symmetrization of reference".
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import numpy as np

from lorm.gait import GaitParams
from lorm.robot.constants import CONTROL_DT, DEG, HALF_PHASES, NUM_PHASES
from lorm.robot.state import STATE_LAYOUT
from lorm.symmetry import (
    mirror_command,
    mirror_free_joint,
    mirror_joints,
    mirror_state,
)

FORMAT_VERSION = 1
PACKAGE_GRID = Path(__file__).resolve().parent.parent / "data" / "reference_grid_webots.npz"

# Engine step commands recorded (FACTS §4a). Every combination of this grid walks open loop; a
# 25 mm step combined with a side step or turn falls in some combinations (docs/RESULTS.md). The
# backward steps walk at 0.01-0.06 m/s (-10 mm) and 0.05-0.10 m/s (-20 mm) backward.
ENGINE_GRID: dict[str, tuple[float, ...]] = {
    "x_move_m": (-0.02, -0.01, 0.0, 0.01, 0.02),
    "y_move_m": (-0.02, 0.0, 0.02),
    "a_move_rad": (-10 * DEG, -5 * DEG, 0.0, 5 * DEG, 10 * DEG),
}
# Engine command per unit of body-velocity command, from the open-loop speeds on the grid
# (0.088 m/s at x = 20 mm, about 0.27 rad/s at a = 5°, about 0.02 m/s at y = 20 mm).
X_MOVE_PER_MPS = 0.020 / 0.088  # [m of step per m/s]
Y_MOVE_PER_MPS = 0.020 / 0.020  # [m of side step per m/s]
A_MOVE_PER_RADPS = 5 * DEG / 0.27  # [rad of turn per rad/s]
_YAW = STATE_LAYOUT["euler"].start + 2


def grid_path(servo: str) -> Path:
    return PACKAGE_GRID.with_name(f"reference_grid_{servo}.npz")


def engine_command(command: np.ndarray) -> np.ndarray:
    """(..., 3) body commands (v_x, v_y, ω_z) -> (..., 3) engine commands (x, y, a), clipped to
    the recorded grid (the engine's feasible range)."""
    c = np.asarray(command, dtype=np.float64)
    gains = np.array([X_MOVE_PER_MPS, Y_MOVE_PER_MPS, A_MOVE_PER_RADPS])
    lo = np.array([axis[0] for axis in ENGINE_GRID.values()])
    hi = np.array([axis[-1] for axis in ENGINE_GRID.values()])
    return np.clip(c * gains, lo, hi)


def _weights(axis: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lower grid index and upper weight of each value on a sorted axis (values inside it)."""
    i = np.clip(np.searchsorted(axis, values, side="right") - 1, 0, len(axis) - 2)
    w = (values - axis[i]) / (axis[i + 1] - axis[i])
    return i, np.clip(w, 0.0, 1.0)


@dataclasses.dataclass(frozen=True)
class CommandedReference:
    """The recorded grid and its interpolation; arrays are indexed [ix, iy, ia, phase, ...]."""

    states: np.ndarray
    actions: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    axes: tuple[np.ndarray, np.ndarray, np.ndarray]
    metadata: dict

    @functools.cached_property
    def _packed(self) -> tuple[np.ndarray, dict[str, slice]]:
        """``states``, ``actions``, ``qpos`` and ``qvel`` side by side along their last axis, so
        that one interpolation serves all four (each column is interpolated on its own, so the
        values are those of four separate interpolations), and each one's columns."""
        arrays = {k: getattr(self, k) for k in ("states", "actions", "qpos", "qvel")}
        columns, start = {}, 0
        for k, a in arrays.items():
            columns[k] = slice(start, start + a.shape[-1])
            start += a.shape[-1]
        return np.concatenate(list(arrays.values()), axis=-1), columns

    def _interp(
        self, arr: np.ndarray, engine: np.ndarray, phases: slice = slice(None)
    ) -> np.ndarray:
        """Trilinear interpolation of ``arr`` (nx, ny, na, 18, ...) at (N, 3) engine commands, at
        the given phases."""
        idx, wts = zip(*(_weights(a, engine[:, k]) for k, a in enumerate(self.axes)), strict=True)
        out = 0.0
        for dx in (0, 1):
            for dy in (0, 1):
                for da in (0, 1):
                    w = (
                        (wts[0] if dx else 1 - wts[0])
                        * (wts[1] if dy else 1 - wts[1])
                        * (wts[2] if da else 1 - wts[2])
                    )
                    sel = arr[idx[0] + dx, idx[1] + dy, idx[2] + da, phases]
                    out = out + w.reshape((-1,) + (1,) * (sel.ndim - 1)) * sel
        return out

    def lookup(self, command: np.ndarray, symmetrized: bool = True) -> dict[str, np.ndarray]:
        """The 18-phase reference for (N, 3) body commands: ``states`` (N, 18, 35), ``actions``
        (N, 18, 20), ``qpos`` (N, 18, nq), ``qvel`` (N, 18, nv). The reference yaw is 0 at every
        phase: the commanded task measures yaw from the commanded heading, whose ideal is 0."""
        engine = engine_command(np.atleast_2d(command))
        packed, columns = self._packed
        h = HALF_PHASES
        # Symmetrized, phases 9-17 come from the mirrored command: only 0-8 are interpolated twice.
        direct = self._interp(packed, engine, slice(None, h) if symmetrized else slice(None))
        out = {}
        for k, cols in columns.items():
            out[k] = np.empty((len(engine), NUM_PHASES) + getattr(self, k).shape[4:])
            out[k][:, : direct.shape[1]] = direct[..., cols]
        if symmetrized:
            mirrored = self._interp(packed, mirror_command(engine), slice(None, h))  # x, y, a
            m = {k: mirrored[..., cols] for k, cols in columns.items()}  # mirror like v_x, v_y, ω_z
            jq = np.array(self.metadata["joint_qpos"])
            jv = np.array(self.metadata["joint_qvel"])
            out["states"][:, h:] = mirror_state(m["states"], "exact")
            out["actions"][:, h:] = mirror_joints(m["actions"])
            qpos, qvel = m["qpos"].copy(), m["qvel"].copy()
            qpos[..., :7], qvel[..., :6] = mirror_free_joint(qpos[..., :7], qvel[..., :6])
            qpos[..., jq] = mirror_joints(m["qpos"][..., jq])
            qvel[..., jv] = mirror_joints(m["qvel"][..., jv])
            out["qpos"][:, h:], out["qvel"][:, h:] = qpos, qvel
        quat = out["qpos"][..., 3:7]
        out["qpos"][..., 3:7] = quat / np.linalg.norm(quat, axis=-1, keepdims=True)
        out["states"][..., _YAW] = 0.0
        return out

    def save(self, path: Path | str) -> Path:
        """Write atomically (see :func:`lorm.reference.motion.write_reference_file`)."""
        from lorm.reference.motion import write_reference_file

        arrays = {"states": self.states, "actions": self.actions, "qpos": self.qpos, "qvel": self.qvel,
                  "x_move_m": self.axes[0], "y_move_m": self.axes[1], "a_move_rad": self.axes[2]}  # fmt: skip
        return write_reference_file(path, arrays, self.metadata, FORMAT_VERSION)


def load_reference_grid(
    path: Path | str | None = None, servo: str = "webots", expected_checksum: str | None = None
) -> CommandedReference:
    """Load a grid file (default: the one shipped for ``servo``); errors as ``load_reference``."""
    from lorm.reference.motion import read_reference_file

    path = Path(path) if path is not None else grid_path(servo)

    def make(z, meta):
        axes = (z["x_move_m"], z["y_move_m"], z["a_move_rad"])
        return CommandedReference(z["states"], z["actions"], z["qpos"], z["qvel"], axes, meta)

    return read_reference_file(
        path, "commanded reference grid", "lorm reference build-grid", FORMAT_VERSION,
        expected_checksum, make,
    )  # fmt: skip


def record_reference_grid(servo: str = "webots", progress=None) -> CommandedReference:
    """Record the engine's steady cycle at every point of :data:`ENGINE_GRID` on plain ground."""
    from lorm.reference.record import record_reference

    shape = tuple(len(v) for v in ENGINE_GRID.values())
    cycles = {}
    velocity = {}
    for ix, x in enumerate(ENGINE_GRID["x_move_m"]):
        for iy, y in enumerate(ENGINE_GRID["y_move_m"]):
            for ia, a in enumerate(ENGINE_GRID["a_move_rad"]):
                params = dataclasses.replace(GaitParams(), x_move_m=x, y_move_m=y, a_move_rad=a)
                ref, vel = record_reference(servo, params, return_velocity=True)
                cycles[ix, iy, ia] = ref
                velocity[f"{x:.4f},{y:.4f},{a:.4f}"] = vel
                if progress is not None:
                    progress(len(cycles), int(np.prod(shape)))
    first = cycles[0, 0, 0]

    def stack(name):
        arr = np.empty(shape + getattr(first, name).shape)
        for key, ref in cycles.items():
            arr[key] = getattr(ref, name)
        return arr

    meta = {k: v for k, v in first.metadata.items() if k not in ("engine_params", "symmetrized")}
    meta["engine_params"] = dataclasses.asdict(GaitParams())
    meta["engine_velocity"] = velocity  # "x,y,a" -> [v_x m/s, v_y m/s, ω_z rad/s] over the cycle
    meta["control_dt"] = CONTROL_DT
    meta["num_phases"] = NUM_PHASES
    axes = tuple(np.array(v) for v in ENGINE_GRID.values())
    return CommandedReference(
        stack("states"), stack("actions"), stack("qpos"), stack("qvel"), axes, meta
    )
