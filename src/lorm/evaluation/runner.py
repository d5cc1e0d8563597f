"""Run one evaluation episode of a policy in the LORM environment and record it as a Rollout."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from lorm.envs.config import LormConfig
from lorm.envs.core import TERMINATION_CAUSES, LormBatch
from lorm.evaluation.rollout import ARRAY_FIELDS, Rollout
from lorm.robot.constants import CONTROL_DT
from lorm.robot.state import quat_to_euler

PolicyFn = Callable[[np.ndarray], np.ndarray]  # (N, 71) observations -> (N, 12) actions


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

    def rollout(self, **scalars) -> Rollout:
        arrays = {k: np.array(v) for k, v in self.rows.items()}
        return Rollout(**arrays, control_dt=CONTROL_DT, steps=len(self.rows["qpos"]) - 1, **scalars)


def run_episode(
    policy: PolicyFn,
    config: LormConfig,
    steps: int = 1440,
    seed: int = 0,
    label: str = "policy",
    progress: Callable[[int], None] | None = None,
) -> tuple[Rollout, dict]:
    """Run ``policy`` for up to ``steps`` control steps (stopping at a fall) and record it.

    Returns the rollout and a summary with the termination cause and the summed reward terms.
    """
    config = dataclasses.replace(config, max_episode_steps=steps, seed=seed)
    sim = LormBatch(config, num_envs=1, nthread=1)
    obs = sim.reset()
    rec = RolloutRecorder(sim.index.joint_qpos)
    rec.record(sim.qpos[0], sim.qvel[0], np.zeros(3))
    fall_step, cause = None, "none"
    totals: dict[str, float] = {}
    for k in range(1, steps + 1):
        action = np.asarray(policy(obs), dtype=np.float64).reshape(1, -1)
        if not np.all(np.isfinite(action)):
            raise ValueError(f"the policy returned NaN or inf at step {k}: {action.tolist()}")
        obs, _, terminated, _, info = sim.step(action)
        for key, value in info.items():
            if key.startswith("reward_"):
                totals[key] = totals.get(key, 0.0) + float(value[0])
        rec.record(sim.qpos[0], sim.qvel[0], info["push_force"][0])
        if progress is not None:
            progress(k)
        if terminated[0]:
            cause = TERMINATION_CAUSES[int(info["termination"][0])]
            fall_step = k
            break
    rollout = rec.rollout(
        terrain=config.terrain.name, seed=seed,
        target_speed_mps=config.target_speed if config.task == "track" else None,
        fall_step=fall_step, policy=label,
    )  # fmt: skip
    return rollout, {"termination": cause, "reward_sums": totals}


def zero_policy(obs: np.ndarray) -> np.ndarray:
    """Adds no bias: the robot replays the reference cycle (a = â, Eq. 18 with δa = 0)."""
    return np.zeros((obs.shape[0], 12))
