"""Run one evaluation episode of a policy in the LORM environment and record it as a Rollout."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from lorm.envs.config import LormConfig
from lorm.envs.core import ACT_DIM, LormBatch
from lorm.evaluation.rollout import ARRAY_FIELDS, Rollout
from lorm.robot.constants import CONTROL_DT, NUM_PHASES
from lorm.robot.state import quat_to_euler
from lorm.speed_loop import SpeedLoop, SpeedLoopConfig
from lorm.termination import TERMINATION_CAUSES
from lorm.utils import torch_threads

PolicyFn = Callable[[np.ndarray], np.ndarray]  # (N, 71 or 74) observations -> (N, 12) actions


class RolloutRecorder:
    """Collects the per-step arrays of a Rollout from a simulation's qpos/qvel."""

    def __init__(self, joint_qpos: np.ndarray):
        self.joint_qpos = joint_qpos
        self.rows: dict[str, list[np.ndarray]] = {k: [] for k in ARRAY_FIELDS}

    def record(self, qpos: np.ndarray, qvel: np.ndarray, push: np.ndarray) -> None:
        self.rows["base_pos"].append(qpos[0:3].copy())
        self.rows["euler"].append(quat_to_euler(qpos[3:7]))
        self.rows["base_lin_vel"].append(qvel[0:3].copy())
        self.rows["base_ang_vel"].append(qvel[3:6].copy())
        self.rows["joint_pos"].append(qpos[self.joint_qpos].copy())
        self.rows["qpos"].append(qpos.copy())
        self.rows["push_force"].append(np.asarray(push, dtype=float).copy())

    def rollout(self, commands: list[np.ndarray] | None = None, **scalars) -> Rollout:
        arrays = {k: np.array(v) for k, v in self.rows.items()}
        command = None if commands is None else np.array(commands)
        return Rollout(
            **arrays, control_dt=CONTROL_DT, steps=len(self.rows["qpos"]) - 1, command=command,
            **scalars,
        )  # fmt: skip


DEFAULT_EVAL_COMMAND = (0.3, 0.0, 0.0)  # [m/s, m/s, rad/s] a commanded policy's default command


def evaluation_config(trained: LormConfig, **changes) -> LormConfig:
    """The config a trained policy is evaluated in by default: its own, without training noise,
    pushes or domain randomization, and for task command the held command
    :data:`DEFAULT_EVAL_COMMAND` (each can be asked for again through ``changes``). The one rule
    behind ``lorm eval``, ``lorm demo``, the experiments and the export's selection."""
    from lorm.envs.config import RandomizationConfig

    # A walk on robot observations keeps its sensors' noise and biases (a robot's sensors have
    # them; lorm.sensors), at the size it trained with.
    noise = trained.randomization.obs_noise if trained.observation == "robot" else 0.0
    base = dataclasses.replace(
        trained,
        action_noise_std=0.0,
        pushes=dataclasses.replace(trained.pushes, force_x=0.0, force_y=0.0),
        randomization=RandomizationConfig(obs_noise=noise),
    )
    if trained.task == "command" and trained.command.random:
        base = dataclasses.replace(
            base, command=dataclasses.replace(trained.command, fixed=DEFAULT_EVAL_COMMAND)
        )
    return dataclasses.replace(base, **changes)


def run_episode(
    policy: PolicyFn,
    config: LormConfig,
    steps: int = 1440,
    seed: int = 0,
    label: str = "policy",
    progress: Callable[[int], None] | None = None,
    speed_loop: SpeedLoopConfig | None = None,
) -> tuple[Rollout, dict]:
    """Run ``policy`` for up to ``steps`` control steps (stopping at a fall) and record it.

    Returns the rollout and a summary with the termination cause and the summed reward terms
    (and, for a walk on robot observations, ``odometry_error``: (k, 2) leg odometry minus the
    true cycle-mean (v_x, v_y) [m/s], per step from step 18 on).
    """
    return run_episodes(policy, config, steps, [seed], label, progress, speed_loop=speed_loop)[0]


def every_start(seeds) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """Each seed from each of the NUM_PHASES start phases of the reference cycle: the ``seeds``
    and ``start_phases`` of :func:`run_episodes`, seed by seed (phases 0, 1, ... within each)."""
    return (
        tuple(s for s in seeds for _ in range(NUM_PHASES)),
        tuple(p for _ in seeds for p in range(NUM_PHASES)),
    )


def run_episodes(
    policy: PolicyFn,
    config: LormConfig,
    steps: int = 1440,
    seeds: list[int] | tuple[int, ...] = (0,),
    label: str = "policy",
    progress: Callable[[int], None] | None = None,
    start_phases: list[int] | tuple[int, ...] | None = None,
    speed_loop: SpeedLoopConfig | None = None,
) -> list[tuple[Rollout, dict]]:
    """:func:`run_episode` for several seeds at once, in one batch: episode i is exactly the
    single episode with ``seeds[i]``, whatever the other seeds (each simulation has its own
    generator and physics, and the policy is called on one observation at a time: a network's
    batched matrix product can round a row differently by its place in the batch, by one float32
    ulp, and the closed loop grows that to 0.1 rad within 20 steps, so the shipped ``walk``
    called on all rows at once gave seed 0 a different episode among seeds 0-2 than alone). A
    fallen episode stops being recorded.

    A seed picks the reference phase its episode starts at (RSI's draw), and for a deterministic
    policy without pushes or noise that phase is all a seed changes: seeds 0 and 2 both start at
    phase 15, so they run the same episode. ``start_phases[i]`` starts episode i at that phase
    instead (its seed still draws everything else). Each summary holds its ``start_phase``.

    ``speed_loop`` (task "command" only) runs :mod:`lorm.speed_loop` between the command and the
    policy: the policy sees the shaped v_x, the env (reference, rewards, the recorded command)
    the command as given."""
    seeds = [int(s) for s in seeds]
    if start_phases is not None and len(start_phases) != len(seeds):
        raise ValueError(f"{len(start_phases)} start phases for {len(seeds)} seeds")
    config = dataclasses.replace(config, max_episode_steps=steps, seed=seeds[0])
    n = len(seeds)
    sim = LormBatch(config, num_envs=n, nthread=min(n, 2))
    ids = np.arange(n)
    sim.seed(ids, seeds)
    obs = sim.reset(phases=start_phases)
    phases = [int(p) for p in sim.phase]
    recs = [RolloutRecorder(sim.index.joint_qpos) for _ in ids]
    for i, rec in enumerate(recs):
        rec.record(sim.qpos[i], sim.qvel[i], np.zeros(3))
    commands = [[sim.command[i].copy()] for i in ids] if sim.commanded else None
    fall_step: list[int | None] = [None] * n
    causes = ["none"] * n
    totals: list[dict[str, float]] = [{} for _ in ids]
    live = np.ones(n, dtype=bool)
    loop = None if speed_loop is None else SpeedLoop.for_config(speed_loop, config, n)
    # A walk on robot observations: its leg odometry's error against the true cycle-mean velocity
    # (v_x, v_y in the heading frame), per step once a whole cycle has passed.
    odometry_error: list[list[np.ndarray]] = [[] for _ in ids]
    with torch_threads(1):  # one observation per call: another thread would only spin (utils)
        for k in range(1, steps + 1):
            if commands is not None:
                for i in np.flatnonzero(live):
                    commands[i].append(sim.command[i].copy())  # the command of this step
            action = np.zeros((n, ACT_DIM))  # fallen episodes idle until the others end
            seen = obs if loop is None else loop(obs, sim.mirrored())
            for i in np.flatnonzero(live):  # one row per call: see the docstring
                row = np.asarray(policy(seen[i : i + 1]), dtype=np.float64).reshape(-1)
                if row.shape != (ACT_DIM,):
                    raise ValueError(f"the policy returned {row.size} actions for one observation, "
                                     f"not {ACT_DIM}")  # fmt: skip
                action[i] = row
            if not np.all(np.isfinite(action[live])):
                raise ValueError(f"the policy returned NaN or inf at step {k}: {action.tolist()}")
            obs, _, terminated, _, info = sim.step(action)
            for i in np.flatnonzero(live):
                for key, value in info.items():
                    if key.startswith("reward_"):
                        totals[i][key] = totals[i].get(key, 0.0) + float(value[i])
                recs[i].record(sim.qpos[i], sim.qvel[i], info["push_force"][i])
                if sim.sensing is not None and k >= NUM_PHASES:
                    estimate = sim.sensing.observer.odometry.velocity(np.array([i]))[0]
                    true = (sim.cycle_vx[i], sim.body_vel[i, 1])
                    odometry_error[i].append(estimate - np.asarray(true))
                if terminated[i]:
                    causes[i] = TERMINATION_CAUSES[int(info["termination"][i])]
                    fall_step[i] = k
                    live[i] = False
            if progress is not None:
                progress(k)
            if not live.any():
                break
    if config.task == "track":
        target = config.target_speed
    elif config.task == "command" and config.command.fixed is not None:
        target = config.command.fixed[0]
    else:
        target = None
    out = []
    for i in ids:
        rollout = recs[i].rollout(
            None if commands is None else commands[i], terrain=config.terrain.name,
            seed=seeds[i], target_speed_mps=target, fall_step=fall_step[i], policy=label,
        )  # fmt: skip
        summary = {"termination": causes[i], "reward_sums": totals[i], "start_phase": phases[i]}
        if sim.sensing is not None:
            summary["odometry_error"] = np.array(odometry_error[i]).reshape(-1, 2)
        out.append((rollout, summary))
    return out


def zero_policy(obs: np.ndarray) -> np.ndarray:
    """Adds no bias: the robot replays the reference cycle (a = â, Eq. 18 with δa = 0)."""
    return np.zeros((obs.shape[0], 12))
