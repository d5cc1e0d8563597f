"""Export a policy for a robot: one ONNX graph, a numpy weight file and the metadata to run it.

``export_onnx(policy, "OUT.onnx")`` writes three files side by side:

``OUT.onnx``
    One graph ``obs`` (N, 71) float32 -> ``action`` (N, 12) float32, N dynamic (74-D observations
    for task "command"). Inside it: the observation normalisation of training,
    ``clip((obs - mean) / sqrt(var + 1e-8), -clip, clip)``, the actor MLP and its output layer
    (the Gaussian mean: the deterministic action) and the clip of the action to [-1, 1] that
    Stable-Baselines3's ``predict`` applies for Box action spaces.
``OUT.npz``
    The same numbers for the pure-numpy forward pass of :mod:`lorm.controller`: ``mean``, ``std``,
    ``clip``, ``low``, ``high`` and, per layer k, ``weight_k`` (out, in), ``bias_k`` (out,);
    the layer activations are listed in the metadata.
``OUT.json``
    What a robot runtime needs beside the network (see :func:`robot_metadata`): the reference
    (the 18 x 20 reference actions [rad] and the 18 x 36 reference part of the observation, or the
    commanded grid's file name and sha256 for task "command"), symmetry and mirror maps, action
    scale [rad], control period [s], joint orders, control range [rad], observation layout, the
    env config, the source policy and sha256 checksums of the .onnx and .npz files, and the
    export check: the largest difference between the graph (onnxruntime, and the numpy forward
    pass) and the torch policy over >= 10,000 observations from rollouts of the policy in the
    env. The export is refused (``ValueError``) if it exceeds :data:`TOLERANCE`.

Needs torch (the source policy) and onnxruntime (the check); the robot side needs neither torch
nor MuJoCo (:mod:`lorm.controller`).
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import io
import json
import warnings
from pathlib import Path

import numpy as np

from lorm.envs.config import config_to_dict
from lorm.envs.core import ACT_DIM, LormBatch, observation_size, observation_structure
from lorm.policies import OBS_NORM_EPS, Policy
from lorm.robot.constants import (
    CONTROL_DT,
    CONTROLLED_JOINTS,
    HALF_PHASES,
    JOINT_NAMES,
    NUM_PHASES,
)
from lorm.robot.state import STATE_LAYOUT
from lorm.symmetry import (
    ACTION_MIRROR_PERM,
    ACTION_MIRROR_SIGN,
    COMMAND_MIRROR_SIGN,
    STATE_MIRRORS,
)
from lorm.utils import atomic_output, atomic_write_bytes, atomic_write_text

ONNX_FORMAT = "lorm-onnx-policy"
ONNX_FORMAT_VERSION = 1
OPSET = 17
TOLERANCE = 1e-5  # largest accepted |ONNX action - torch action| over the check observations
INPUT_NAME, OUTPUT_NAME = "obs", "action"
ACTIVATIONS = ("tanh", "relu")
# Check observations: CHECK_STEPS steps of CHECK_SEEDS simulations of the policy in its env (reset
# at falls), plus one copy of them per PERTURBATIONS entry with Gaussian noise of that many
# normalisation standard deviations (the largest drives the normalisation clip and the action
# clip): 8 x 250 x (1 + 4) = 10,000 observations.
CHECK_SEEDS, CHECK_STEPS = 8, 250
PERTURBATIONS = (0.1, 0.3, 1.0, 3.0)


def sha256_file(path: Path | str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def companion_paths(onnx_path: Path | str) -> tuple[Path, Path]:
    """The ``.json`` metadata and ``.npz`` weight files beside an ``.onnx`` file."""
    p = Path(onnx_path)
    return p.with_suffix(".json"), p.with_suffix(".npz")


# --- the network ---------------------------------------------------------------------------------
def actor_layers(policy: Policy) -> list[tuple[np.ndarray, np.ndarray, str | None]]:
    """The deterministic actor of an SB3 ActorCriticPolicy as (weight (out, in), bias (out,),
    activation or None) per linear layer: ``mlp_extractor.policy_net`` then ``action_net``.

    Raises ``ValueError`` for a policy this export does not cover (another features extractor,
    squashed outputs, a layer other than Linear/Tanh/ReLU)."""
    import torch
    from gymnasium import spaces
    from stable_baselines3.common.torch_layers import FlattenExtractor

    sb3 = policy.model.policy
    where = f"policy {policy.path}"
    if not isinstance(policy.model.action_space, spaces.Box) or sb3.squash_output:
        raise ValueError(f"{where}: only unsquashed Box actions can be exported")
    if not isinstance(sb3.pi_features_extractor, FlattenExtractor):
        raise ValueError(
            f"{where}: features extractor {type(sb3.pi_features_extractor).__name__} is not "
            "supported (only FlattenExtractor)"
        )
    layers: list[tuple[np.ndarray, np.ndarray, str | None]] = []
    for module in [*sb3.mlp_extractor.policy_net, sb3.action_net]:
        if isinstance(module, torch.nn.Linear):
            w = module.weight.detach().cpu().numpy().astype(np.float32)
            b = module.bias.detach().cpu().numpy().astype(np.float32)
            layers.append((w, b, None))
        elif isinstance(module, torch.nn.Tanh | torch.nn.ReLU) and layers:
            if layers[-1][2] is not None:
                raise ValueError(f"{where}: two activations in a row in the actor network")
            name = "tanh" if isinstance(module, torch.nn.Tanh) else "relu"
            layers[-1] = (layers[-1][0], layers[-1][1], name)
        else:
            raise ValueError(f"{where}: actor layer {module!r} is not supported")
    return layers


def input_size(cfg) -> int:
    """The graph's input: the whole observation, or for observation "robot" the actor's part
    alone (the value network's privileged state is not exported; lorm.envs.robot_obs)."""
    if cfg.observation == "robot":
        return observation_structure(cfg)["actor"].stop
    return observation_size(cfg)


def _normalisation(policy: Policy, obs_dim: int) -> tuple[np.ndarray, np.ndarray, float]:
    """(mean, std, clip) of the policy's observation normalisation over its first ``obs_dim``
    entries; identity if it has none."""
    if policy.mean is None:
        return np.zeros(obs_dim), np.ones(obs_dim), float(np.finfo(np.float32).max)
    return policy.mean[:obs_dim], policy.std[:obs_dim], float(policy.clip)


def _actor_module(policy: Policy, obs_dim: int):
    """A torch module: raw observation -> deterministic action clipped to the action space."""
    import torch

    sb3 = policy.model.policy
    mean, std, clip = _normalisation(policy, obs_dim)
    space = policy.model.action_space

    class DeterministicActor(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.policy_net = copy.deepcopy(sb3.mlp_extractor.policy_net).cpu().eval()
            self.action_net = copy.deepcopy(sb3.action_net).cpu().eval()
            # Normalised in float64, as Policy does: in float32 the rounding of obs - mean,
            # divided by the smallest std (1e-4), moves the action by 2e-5.
            self.register_buffer("mean", torch.as_tensor(mean, dtype=torch.float64))
            self.register_buffer("std", torch.as_tensor(std, dtype=torch.float64))
            self.register_buffer("low", torch.as_tensor(space.low, dtype=torch.float32))
            self.register_buffer("high", torch.as_tensor(space.high, dtype=torch.float32))
            self.clip = clip

        def forward(self, obs):
            x = torch.clamp((obs.double() - self.mean) / self.std, -self.clip, self.clip)
            a = self.action_net(self.policy_net(x.float()))
            return torch.minimum(torch.maximum(a, self.low), self.high)

    return DeterministicActor().eval()


def onnx_bytes(policy: Policy) -> bytes:
    """The policy as one serialized ONNX graph ``obs`` (N, obs_dim) -> ``action`` (N, 12)."""
    import torch

    obs_dim = input_size(policy.env_config)
    module = _actor_module(policy, obs_dim)
    buf = io.BytesIO()
    with warnings.catch_warnings(), torch.no_grad():
        warnings.filterwarnings("ignore", message=".*legacy TorchScript-based ONNX export.*")
        warnings.filterwarnings("ignore", message="The feature will be removed", module="torch")
        # The TorchScript exporter: the dynamo one needs onnxscript, and this graph is plain.
        torch.onnx.export(
            module, (torch.zeros(1, obs_dim),), buf, dynamo=False, opset_version=OPSET,
            input_names=[INPUT_NAME], output_names=[OUTPUT_NAME],
            dynamic_axes={INPUT_NAME: {0: "batch"}, OUTPUT_NAME: {0: "batch"}},
        )  # fmt: skip
    return buf.getvalue()


def weight_arrays(policy: Policy) -> tuple[dict[str, np.ndarray], list[str | None]]:
    """The ``.npz`` contents (float64 normalisation, float32 layers) and the activation of each
    layer."""
    obs_dim = input_size(policy.env_config)
    mean, std, clip = _normalisation(policy, obs_dim)
    space = policy.model.action_space
    arrays = {
        "mean": np.asarray(mean, dtype=np.float64), "std": np.asarray(std, dtype=np.float64),
        "clip": np.float64(clip), "low": space.low.astype(np.float32),
        "high": space.high.astype(np.float32),
    }  # fmt: skip
    layers = actor_layers(policy)
    for k, (w, b, _) in enumerate(layers):
        arrays[f"weight_{k}"], arrays[f"bias_{k}"] = w, b
    return arrays, [act for _, _, act in layers]


# --- the check -----------------------------------------------------------------------------------
def collect_check_observations(
    policy: Policy,
    seeds: int = CHECK_SEEDS,
    steps: int = CHECK_STEPS,
    perturbations: tuple[float, ...] = PERTURBATIONS,
) -> np.ndarray:
    """(seeds x steps x (1 + len(perturbations)), obs_dim) float32 observations: the policy run in
    its training env (``seeds`` simulations with seeds 0.., reset at falls and time-outs), plus
    perturbed copies (Gaussian noise of each factor x the normalisation std)."""
    cfg = dataclasses.replace(policy.env_config, seed=0)
    sim = LormBatch(cfg, num_envs=seeds, nthread=1)
    obs = sim.reset()
    rows = []
    for _ in range(steps):
        rows.append(obs.copy())
        obs, _, terminated, truncated, _ = sim.step(np.asarray(policy(obs)).reshape(seeds, -1))
        done = np.flatnonzero(terminated | truncated)
        if len(done):
            obs[done] = sim.reset(done)
    real = np.concatenate(rows).astype(np.float64)
    scale = policy.std if policy.std is not None else real.std(axis=0) + 1e-3
    rng = np.random.default_rng(0)
    noisy = [real + f * scale * rng.standard_normal(real.shape) for f in perturbations]
    return np.concatenate([real, *noisy]).astype(np.float32)


def _max_abs_diff(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64))))


# --- the metadata --------------------------------------------------------------------------------
def sensor_metadata() -> dict:
    """The sensor model a robot-observation policy was trained with (lorm.sensors)."""
    from lorm import leg_odometry, sensors

    names = (
        "TICKS_PER_REV", "ENCODER_CENTRE", "RAD_PER_TICK", "IMU_CENTRE", "GYRO_RAD_S_PER_COUNT",
        "ACCEL_M_S2_PER_COUNT", "GRAVITY_FILTER_GAIN",
    )  # fmt: skip
    return {
        "scales": {n.lower(): getattr(sensors, n) for n in names},
        "layout": {k: [s.start, s.stop] for k, s in sensors.ROBOT_OBS_LAYOUT.items()},
        "axes": "torso: x forward, y left, z up; the CM-730 board axes are mapped by the runtime",
        "odometry": {
            "window_steps": leg_odometry.NUM_PHASES,
            "sole_point_m": leg_odometry.SOLE_POINT.tolist(),
            "chain": list(leg_odometry.LEG_CHAIN),
        },  # fmt: skip
        "note": "Controller.step_raw(ticks, gyro_counts, accel_counts, command) builds the input",
    }


def _reference_metadata(policy: Policy, sim: LormBatch) -> dict:
    """The reference the policy was trained with, as its env builds it."""
    cfg = policy.env_config
    symmetrized = cfg.symmetry != "none"
    if cfg.task == "command" and cfg.command.reference == "grid":
        from lorm.reference.commanded import grid_path

        path = grid_path(cfg.servo)
        return {
            "kind": "commanded-grid", "file": path.name, "sha256": sha256_file(path),
            "robot_checksum": sim.grid.metadata.get("robot_checksum"), "symmetrized": symmetrized,
            "note": "the reference of a command c is CommandedReference.lookup(c, symmetrized)",
        }  # fmt: skip
    ref = {
        "kind": "cycle",
        "symmetrized": symmetrized,
        "robot_checksum": sim.reference.metadata.get("robot_checksum"),
        "actions": sim.reference.actions.tolist(),  # (18, 20) joint targets [rad], JOINT_NAMES
    }
    if cfg.task == "command":  # the paper's cycle for every command; observation from the command
        ref["note"] = "task command, reference 'fixed': the cycle for every command, yaw 0"
    else:  # (18, 36) reference state and phase entry fed at each phase (mirrored at 9-17)
        ref["observation"] = sim._ref_obs.tolist()
    return ref


def robot_metadata(policy: Policy, sim: LormBatch) -> dict:
    """Everything but the network that a robot runtime needs (see the module docstring)."""
    cfg = policy.env_config
    obs_dim = input_size(cfg)
    structure = {
        k: [s.start, s.stop] for k, s in observation_structure(cfg).items()
        if s.stop <= obs_dim and k != "actor"
    }  # fmt: skip
    perm, sign = STATE_MIRRORS[cfg.mirror]
    norm = {
        k: (v[:obs_dim] if isinstance(v, list) else v) for k, v in policy.meta["obs_norm"].items()
    }
    observation = {
        "kind": cfg.observation, "size": obs_dim, "dtype": "float32", "structure": structure,
        "state_layout": {k: [s.start, s.stop] for k, s in STATE_LAYOUT.items()},
        "normalisation": {**norm, "eps": OBS_NORM_EPS, "in_graph": True},
    }  # fmt: skip
    if cfg.observation == "robot":
        observation["sensors"] = sensor_metadata()
    return {
        "observation": observation,
        "action": {"size": ACT_DIM, "dtype": "float32", "range": [-1.0, 1.0]},
        "control_dt_s": CONTROL_DT, "num_phases": NUM_PHASES, "half_phases": HALF_PHASES,
        "action_scale_rad": cfg.action_scale,
        "joint_names": list(JOINT_NAMES), "controlled_joints": list(CONTROLLED_JOINTS),
        "ctrl_range_rad": [sim.ctrl_low.tolist(), sim.ctrl_high.tolist()],
        "symmetry": cfg.symmetry, "mirror": cfg.mirror,
        "state_action_symmetry": cfg.symmetry == "reference+state-action",
        "mirror_maps": {
            "state_perm": perm.tolist(), "state_sign": sign.tolist(),
            "action_perm": ACTION_MIRROR_PERM.tolist(), "action_sign": ACTION_MIRROR_SIGN.tolist(),
            "command_sign": COMMAND_MIRROR_SIGN.tolist(),
        },
        "reference": _reference_metadata(policy, sim),
        "task": cfg.task,
        "env_config": config_to_dict(cfg),
    }  # fmt: skip


def controller_for(policy, phase: int = 0, speed_loop="export"):
    """A :class:`lorm.controller.Controller` for anything ``lorm eval`` takes: an ``.onnx`` export
    as it is (no torch needed), or a shipped name, ``.zip`` or run folder, whose actor runs in
    numpy from the weights and metadata an export would write (loading it needs torch)."""
    from lorm.controller import Controller
    from lorm.policies import load_policy

    if str(policy).endswith(".onnx"):
        return Controller(policy, phase=phase, speed_loop=speed_loop)
    loaded = load_policy(str(policy))
    arrays, activations = weight_arrays(loaded)
    sim = LormBatch(dataclasses.replace(loaded.env_config, seed=0), num_envs=1, nthread=1)
    meta = {**robot_metadata(loaded, sim), "speed_loop": loaded.meta.get("speed_loop"),
            "weights": {"activations": activations}}  # fmt: skip
    return Controller.from_memory(loaded.path, meta, arrays, phase, speed_loop)


# --- export --------------------------------------------------------------------------------------
def export_onnx(policy: Policy, out_path: Path | str, check_obs: np.ndarray | None = None) -> dict:
    """Write ``out_path`` (.onnx) with its ``.npz`` and ``.json`` beside it; returns the metadata.

    ``check_obs`` (N, obs_dim): the observations to check the graph on; by default
    :func:`collect_check_observations` (10,000 from rollouts). Raises ``ValueError`` if
    ``out_path`` does not end in .onnx, if the check observations have the wrong shape, or if the
    graph or the numpy forward pass differs from the torch policy by more than :data:`TOLERANCE`
    on any of them (nothing is written then).
    """
    import onnxruntime as ort

    from lorm import __version__

    out = Path(out_path)
    if out.suffix != ".onnx":
        raise ValueError(f"--onnx output {out} must end in .onnx")
    cfg = policy.env_config
    obs_dim = observation_size(cfg)
    given = check_obs is not None
    if not given:
        check_obs = collect_check_observations(policy)
    check_obs = np.asarray(check_obs, dtype=np.float32)
    if check_obs.ndim != 2 or check_obs.shape[1] != obs_dim or len(check_obs) == 0:
        raise ValueError(f"check observations must be (N, {obs_dim}); got {check_obs.shape}")
    graph_obs = check_obs[:, : input_size(cfg)]  # the actor's part (all of it but for "robot")

    graph = onnx_bytes(policy)
    arrays, activations = weight_arrays(policy)
    expected = np.asarray(policy(check_obs)).reshape(len(check_obs), ACT_DIM)
    session = ort.InferenceSession(graph, providers=["CPUExecutionProvider"])
    got_ort = session.run([OUTPUT_NAME], {INPUT_NAME: graph_obs})[0]
    from lorm.controller import numpy_forward  # the robot's own fallback, checked here too

    got_np = numpy_forward(arrays, activations, graph_obs)
    diff_ort, diff_np = _max_abs_diff(got_ort, expected), _max_abs_diff(got_np, expected)
    for backend, diff in (("onnxruntime", diff_ort), ("numpy", diff_np)):
        if not diff <= TOLERANCE:
            raise ValueError(
                f"ONNX export of policy {policy.path} to {out}: the {backend} forward pass differs "
                f"from the torch policy by up to {diff:.3g} on {len(check_obs)} observations "
                f"(tolerance {TOLERANCE:g}); nothing written"
            )

    source = (
        "given by the caller"
        if given
        else (
            f"{CHECK_SEEDS} simulations x {CHECK_STEPS} steps of the policy in its env, and copies "
            f"with noise of {list(PERTURBATIONS)} x the normalisation std"
        )
    )
    json_path, npz_path = companion_paths(out)
    atomic_write_bytes(out, graph)
    with atomic_output(npz_path, suffix=".npz") as tmp:
        np.savez(tmp, **arrays)
    sim = LormBatch(dataclasses.replace(cfg, seed=0), num_envs=1, nthread=1)
    meta = {
        "format": ONNX_FORMAT,
        "format_version": ONNX_FORMAT_VERSION,
        "lorm_version": __version__,
        "source_policy": {
            "name": policy.name,
            "file": policy.path.name,
            "sha256": sha256_file(policy.path),
            "train": policy.meta.get("train"),
            "description": policy.meta.get("description"),
        },
        "onnx": {
            "file": out.name,
            "sha256": sha256_file(out),
            "opset": OPSET,
            "input": INPUT_NAME,
            "output": OUTPUT_NAME,
        },
        "weights": {
            "file": npz_path.name,
            "sha256": sha256_file(npz_path),
            "activations": activations,
        },
        **robot_metadata(policy, sim),
        "speed_loop": policy.meta.get("speed_loop"),  # the loop Controller runs by default
        "export_check": {
            "observations": len(check_obs),
            "source": source,
            "tolerance": TOLERANCE,
            "max_abs_diff_onnxruntime": diff_ort,
            "max_abs_diff_numpy": diff_np,
            "onnxruntime_version": ort.__version__,
        },
    }
    atomic_write_text(json_path, json.dumps(meta, indent=1))
    return meta
