"""The robot side of an exported policy (:mod:`lorm.export_onnx`): one observation in, the 20 joint
targets of the next 32 ms control step out. Needs numpy, and onnxruntime or nothing else: the
numpy backend runs the same network from the ``.npz`` written at export, for a robot CPU without
an onnxruntime wheel. No torch, no MuJoCo.

Per step (:meth:`Controller.step`): the network maps the (71,) observation (74 for task "command",
77 when it also observes its cycle-mean velocity, ``velocity`` in the structure: the robot's
estimate of its mean velocity over the last gait cycle; float32, laid out as ``LormBatch.observe``
builds it, see ``observation.structure`` in the JSON) to
the deterministic action (12,) in [-1, 1]; Eq. 18 (:mod:`lorm.residual`) adds it, times the action
scale [rad] and mirrored at phases 9-17 under state-action symmetry, to the reference action of the
controller's phase and clips to the control range; the phase then advances (0..17, one per step).
The controller keeps the phase: a robot starts it at 0 with the robot in the reference's phase-0
pose, and it checks that every observation carries the phase entry it expects. For task "command",
``speed_loop`` runs :mod:`lorm.speed_loop` inside :meth:`Controller.step` exactly as the
simulation's evaluation does: the network sees the shaped forward command, the reference the
command in the observation. By default it runs the loop the export's JSON names (``speed_loop``,
copied from the policy file; none for a file without one).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from lorm.residual import apply_residual, residual_delta
from lorm.robot.constants import CONTROLLED_JOINTS, HALF_PHASES, JOINT_NAMES, NUM_PHASES
from lorm.robot.state import STATE_LAYOUT
from lorm.sensors import RobotObserver, actor_observation
from lorm.speed_loop import SpeedLoop, SpeedLoopConfig, loop_from_metadata
from lorm.symmetry import (
    ACTION_MIRROR_PERM,
    ACTION_MIRROR_SIGN,
    COMMAND_MIRROR_SIGN,
    mirror_command,
    reference_observation_table,
)
from lorm.utils import file_sha256

BACKENDS = ("auto", "onnxruntime", "numpy")
FORMAT = "lorm-onnx-policy"  # lorm.export_onnx.ONNX_FORMAT, not imported: that module needs torch
FORMAT_VERSION = 1


def numpy_forward(arrays: dict, activations: list[str | None], obs: np.ndarray) -> np.ndarray:
    """The exported graph in numpy: (N, obs_dim) raw observations -> (N, 12) float32 actions
    (normalisation in float64, as in the graph, then float32).

    ``arrays`` holds ``mean``, ``std``, ``clip``, ``low``, ``high`` and ``weight_k`` (out, in),
    ``bias_k`` for each layer k; ``activations`` names each layer's ("tanh", "relu" or None)."""
    x = np.asarray(obs, dtype=np.float32).astype(np.float64)
    x = np.clip((x - arrays["mean"]) / arrays["std"], -arrays["clip"], arrays["clip"])
    x = x.astype(np.float32)
    for k, act in enumerate(activations):
        x = x @ arrays[f"weight_{k}"].T + arrays[f"bias_{k}"]
        if act == "tanh":
            x = np.tanh(x)
        elif act == "relu":
            x = np.maximum(x, 0.0)
        elif act is not None:
            raise ValueError(f"unknown activation {act!r} of layer {k}")
    return np.minimum(np.maximum(x, arrays["low"]), arrays["high"])


def read_metadata(onnx_path: Path | str) -> dict:
    """The ``.json`` beside an exported ``.onnx``, checked: format, the .onnx checksum, and joint
    orders and mirror maps equal to this lorm's. Raises ``FileNotFoundError`` or ``ValueError``."""
    path = Path(onnx_path)
    if path.suffix != ".onnx":
        raise ValueError(f"exported policy {path} must be an .onnx file")
    meta_path = path.with_suffix(".json")
    for p in (path, meta_path):
        if not p.exists():
            raise FileNotFoundError(
                f"exported policy file {p} not found; write it with `lorm export`"
            )
    try:
        meta = json.loads(meta_path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"exported policy metadata {meta_path} is corrupt: {exc}") from exc
    if meta.get("format") != FORMAT or meta.get("format_version") != FORMAT_VERSION:
        raise ValueError(
            f"{meta_path} is not lorm ONNX metadata of format version {FORMAT_VERSION} "
            f"(format {meta.get('format')!r}, version {meta.get('format_version')!r})"
        )
    if file_sha256(path) != meta["onnx"]["sha256"]:
        raise ValueError(f"{path} does not match the sha256 in {meta_path.name}: file changed?")
    maps = meta["mirror_maps"]
    if (
        meta["joint_names"] != list(JOINT_NAMES)
        or meta["controlled_joints"] != list(CONTROLLED_JOINTS)
        or maps["action_perm"] != ACTION_MIRROR_PERM.tolist()
        or maps["action_sign"] != ACTION_MIRROR_SIGN.tolist()
        or meta["num_phases"] != NUM_PHASES
    ):
        raise ValueError(f"{meta_path} was exported for other joints, mirror maps or phases")
    return meta


class _OrtNetwork:
    def __init__(self, path: Path, meta: dict, threads: int):
        import onnxruntime as ort

        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
        opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        self.session = ort.InferenceSession(
            str(path), sess_options=opts, providers=["CPUExecutionProvider"]
        )
        self.input, self.output = meta["onnx"]["input"], meta["onnx"]["output"]

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.session.run([self.output], {self.input: obs})[0]


class _NumpyNetwork:
    def __init__(self, path: Path | None, meta: dict, arrays: dict | None = None):
        self.activations = meta["weights"]["activations"]
        if arrays is not None:  # in memory (Controller.from_memory)
            self.arrays = arrays
            return
        npz = path.parent / meta["weights"]["file"]
        if not npz.exists():
            raise FileNotFoundError(f"weights file {npz} of the numpy backend not found")
        if file_sha256(npz) != meta["weights"]["sha256"]:
            raise ValueError(f"{npz} does not match the sha256 in {path.with_suffix('.json').name}")
        with np.load(npz, allow_pickle=False) as z:
            self.arrays = {k: z[k] for k in z.files}

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return numpy_forward(self.arrays, self.activations, obs)


def _resolve_backend(backend: str) -> str:
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; valid choices: {', '.join(BACKENDS)}")
    if backend != "auto":
        return backend
    try:
        import onnxruntime  # noqa: F401
    except ImportError:
        return "numpy"
    return "onnxruntime"


FROM_EXPORT = "export"  # Controller(speed_loop=...): the loop the export's JSON names


class Controller:
    """An exported policy with its phase, reference, mirror and residual.

    ``Controller("OUT.onnx", backend="auto")`` ("onnxruntime", or "numpy" for the fallback; "auto"
    picks onnxruntime when it is installed). ``step(obs)`` returns the (20,) joint targets [rad]
    for the current phase (JOINT_NAMES order) and advances the phase; ``actions(obs)`` is the
    network alone, (N, obs_dim) -> (N, 12). ``speed_loop`` (a :class:`SpeedLoopConfig`, task
    "command" only) shapes the forward command the network sees in :meth:`step`; by default
    (``FROM_EXPORT``) the loop the export's JSON names, if any; None runs the network alone.
    """

    def __init__(
        self, path: Path | str, backend: str = "auto", threads: int = 1, phase: int = 0,
        speed_loop: SpeedLoopConfig | None | str = FROM_EXPORT,
    ):  # fmt: skip
        self.path = Path(path)
        self.meta = read_metadata(self.path)
        self.backend = _resolve_backend(backend)
        if self.backend == "onnxruntime":
            network = _OrtNetwork(self.path, self.meta, threads)
        else:
            network = _NumpyNetwork(self.path, self.meta)
        self._setup(network, phase, speed_loop)

    @classmethod
    def from_memory(
        cls, path: Path | str, meta: dict, arrays: dict, phase: int = 0,
        speed_loop: SpeedLoopConfig | None | str = FROM_EXPORT,
    ) -> Controller:  # fmt: skip
        """A controller from an export's metadata and numpy weights held in memory (no files):
        :func:`lorm.export_onnx.controller_for` builds them from a trained policy."""
        self = cls.__new__(cls)
        self.path, self.meta, self.backend = Path(path), meta, "numpy"
        self._setup(_NumpyNetwork(None, meta, arrays), phase, speed_loop)
        return self

    def _setup(self, network, phase: int, speed_loop) -> None:
        self.network = network
        m = self.meta
        self.obs_dim = m["observation"]["size"]
        self.phase_index = m["observation"]["structure"]["phase"][0]
        self.command_slice = slice(*m["observation"]["structure"].get("command", (0, 0)))
        self.action_scale = m["action_scale_rad"]
        self.symmetric = m["state_action_symmetry"]
        self.ctrl_low, self.ctrl_high = (np.asarray(r) for r in m["ctrl_range_rad"])
        ref = m["reference"]
        self._cycle = np.asarray(ref["actions"]) if "actions" in ref else None
        self._grid = None
        self._command_key: bytes | None = None
        self._command_actions: np.ndarray | None = None
        if isinstance(speed_loop, str):
            if speed_loop != FROM_EXPORT:
                raise ValueError(f"speed_loop must be a SpeedLoopConfig, None or {FROM_EXPORT!r}; "
                                 f"got {speed_loop!r}")  # fmt: skip
            speed_loop = loop_from_metadata(m)
        self.speed_loop = None
        if speed_loop is not None:
            if m["task"] != "command":
                raise ValueError(f"the speed loop needs a commanded policy (task command); "
                                 f"{self.path.name} is task {m['task']!r}")  # fmt: skip
            env = m["env_config"]
            ranges = (env["command"][k] for k in ("vx_range", "vy_range"))
            self.speed_loop = SpeedLoop(speed_loop, 1, self.command_slice.start, *ranges,
                                        mirror=env["mirror"])  # fmt: skip
        self.observation = m["observation"].get("kind", "paper")  # "robot": step_raw
        self.observer = None
        if self.observation == "robot":
            history = int(m["env_config"].get("sensor_history", 0))
            self.observer = RobotObserver(1, history=history)
        self.reset(phase)

    def reset(self, phase: int = 0) -> None:
        """Start at ``phase`` (0..17): the phase of the reference pose the robot stands in. With
        a robot observation, the next :meth:`step_raw` starts the observer from its readings."""
        if not 0 <= phase < NUM_PHASES:
            raise ValueError(f"phase must be in 0..{NUM_PHASES - 1}; got {phase}")
        self.phase = int(phase)
        self._started = False
        self._prev_command = np.zeros(3)
        if self.speed_loop is not None:
            self.speed_loop.reset()

    def actions(self, obs: np.ndarray) -> np.ndarray:
        """(N, obs_dim) raw observations -> (N, 12) float32 actions in [-1, 1] (the network)."""
        obs = np.asarray(obs, dtype=np.float32)
        if obs.ndim != 2 or obs.shape[1] != self.obs_dim:
            raise ValueError(
                f"{self.path.name} takes observations of shape (N, {self.obs_dim}); got {obs.shape}"
            )
        return self.network(obs)

    def mirrored(self) -> bool:
        """Whether the observation at the current phase holds the mirrored state and command
        (phases 9-17 under state-action symmetry, Fig. 6)."""
        return bool(self.symmetric and self.phase >= HALF_PHASES)

    def phase_entry(self) -> int:
        """The phase entry of the observation at the current phase (phase - 9 at 9-17 under
        state-action symmetry)."""
        return self.phase - HALF_PHASES if self.mirrored() else self.phase

    def reference_actions(self, obs: np.ndarray) -> np.ndarray:
        """(18, 20) reference actions [rad]: the recorded cycle, or for task "command" with the
        commanded grid, the grid's cycle for the observation's command (cached per command)."""
        if self._cycle is not None:
            return self._cycle
        command = np.asarray(obs, dtype=np.float64)[self.command_slice]
        if self.mirrored():
            command = mirror_command(command)  # the observation holds the mirrored command
        return self._reference(command)["actions"]

    def _reference(self, command: np.ndarray) -> dict:
        """The commanded grid's cycle for ``command`` (cached per command): its ``actions``
        (18, 20) [rad], ``states`` (18, 35) and ``observation`` (18, 36), the reference part of
        the observation at each phase (mirrored at 9-17 under state-action symmetry)."""
        command = np.asarray(command, dtype=np.float64).reshape(3)
        key = command.tobytes()
        if key != self._command_key:
            grid = self._load_grid()
            symmetrized = self.meta["reference"]["symmetrized"]
            looked_up = grid.lookup(command[None], symmetrized=symmetrized)
            states = looked_up["states"][0]
            self._command_ref = {
                "actions": looked_up["actions"][0], "states": states,
                "observation": reference_observation_table(states, self.symmetric, self.meta["mirror"]),
            }  # fmt: skip
            self._command_key = key
        return self._command_ref

    def start_pose(self, command=(0.0, 0.0, 0.0)) -> np.ndarray:
        """(20,) joint angles [rad] of the reference at the controller's phase for ``command``:
        the pose a robot stands in before the first step."""
        if self._cycle is not None:
            raise ValueError("start_pose needs a commanded policy (task command, grid reference)")
        return self._reference(command)["states"][self.phase, STATE_LAYOUT["joint_pos"]].copy()

    def step_raw(self, ticks, gyro_raw, accel_raw, command) -> np.ndarray:
        """One control step of a robot-observation policy from the robot's raw readings: (20,)
        encoder ticks (JOINT_NAMES order), (3,) gyro and (3,) accelerometer counts in torso axes
        (lorm.sensors), the (3,) command (v_x, v_y [m/s], ω_z [rad/s]); returns the (20,) joint
        targets [rad] of the next 32 ms, as the simulation computes them (lorm.envs.robot_obs),
        and advances the phase. ``last_observation`` and ``last_action`` keep what it fed and got."""
        if self.observer is None:
            raise ValueError(
                f"{self.path.name} observes the paper's state (kind {self.observation!r}), which "
                "a robot does not measure; step_raw needs a policy with observation 'robot'"
            )
        ticks = np.asarray(ticks, dtype=np.int64).reshape(1, -1)
        gyro = np.asarray(gyro_raw, dtype=np.int64).reshape(1, 3)
        accel = np.asarray(accel_raw, dtype=np.int64).reshape(1, 3)
        command = np.array(command, dtype=np.float64).reshape(3)  # a copy: kept for the next step
        if ticks.shape[1] != len(JOINT_NAMES):
            raise ValueError(
                f"step_raw needs {len(JOINT_NAMES)} encoder readings; got {ticks.shape[1]}"
            )
        if not self._started:
            self.observer.reset([0], ticks, gyro, accel)
            self._started = True
        else:  # the readings after the step that ran under the previous command
            self.observer.update(ticks, gyro, accel, self._prev_command[None])
        ref = self._reference(command)
        obs = actor_observation(
            self.observer.observation(), ref["observation"][self.phase][None], command[None],
            np.array([self.mirrored()]), COMMAND_MIRROR_SIGN,
        )  # fmt: skip
        action = self.actions(obs)[0]
        delta = residual_delta(action[None], [self.phase], self.action_scale, self.symmetric)
        targets = apply_residual(
            ref["actions"][self.phase][None], delta, self.ctrl_low, self.ctrl_high
        )
        self.observer.set_action([0], delta / self.action_scale)
        self._prev_command = command
        self.last_observation, self.last_action = obs[0], action
        self.phase = (self.phase + 1) % NUM_PHASES
        return targets[0]

    def _load_grid(self):
        if self._grid is None:
            from lorm.reference.commanded import PACKAGE_GRID, load_reference_grid

            ref = self.meta["reference"]
            path = PACKAGE_GRID.with_name(ref["file"])
            if not path.exists():
                raise FileNotFoundError(f"commanded reference grid {path} not found")
            if file_sha256(path) != ref["sha256"]:
                raise ValueError(
                    f"commanded reference grid {path} differs from the one {self.path.name} was "
                    "exported with (sha256)"
                )
            self._grid = load_reference_grid(path)
        return self._grid

    def _checked(self, obs: np.ndarray) -> np.ndarray:
        """One observation as a flat float32 row, refused unless it carries the phase entry of the
        controller's phase."""
        obs = np.asarray(obs, dtype=np.float32).reshape(-1)
        entry = float(obs[self.phase_index]) if len(obs) == self.obs_dim else None
        if entry != self.phase_entry():
            raise ValueError(
                f"the observation's phase entry is {entry} but the controller is at phase "
                f"{self.phase} (entry {self.phase_entry()}); reset(phase) to the robot's phase"
            )
        return obs

    def targets(self, obs: np.ndarray, action: np.ndarray | None = None) -> np.ndarray:
        """(20,) joint targets [rad] at the current phase for one (obs_dim,) observation (Eq. 18);
        ``action`` (12,) skips the network. Does not advance the phase."""
        obs = self._checked(obs)
        if action is None:
            action = self.actions(obs[None])[0]
        delta = residual_delta(np.reshape(action, (1, -1)), [self.phase], self.action_scale,
                               self.symmetric)  # fmt: skip
        reference = self.reference_actions(obs)[self.phase][None]
        return apply_residual(reference, delta, self.ctrl_low, self.ctrl_high)[0]

    def step(self, obs: np.ndarray) -> np.ndarray:
        """(20,) joint targets [rad] for the next 32 ms, from one (obs_dim,) observation; then the
        phase advances by one (and the speed loop, if any, is fed this observation)."""
        action = None
        if self.speed_loop is not None:  # checked before the loop takes the observation in
            obs = self._checked(obs)
            action = self.actions(self.speed_loop(obs[None], np.array([self.mirrored()])))[0]
        targets = self.targets(obs, action)
        self.phase = (self.phase + 1) % NUM_PHASES
        return targets
