"""An SB3 ``VecEnv`` that steps N LORM simulations with ``mujoco.batch`` on a thread pool.

Observations, rewards and resets are computed vectorised in numpy (:class:`lorm.envs.core.LormBatch`),
so per-sample Python overhead stays small. It honours SB3's contract: finished simulations are reset
automatically, ``infos[i]["terminal_observation"]`` holds the last observation, and
``infos[i]["TimeLimit.truncated"]`` marks time-outs so PPO bootstraps them instead of treating
them as falls. Simulation i with seed s behaves exactly like ``LormEnv`` reset with seed s.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvStepReturn

from lorm.envs.config import LormConfig
from lorm.envs.core import ACT_DIM, LormBatch
from lorm.envs.lorm_env import split_info
from lorm.reference.motion import ReferenceMotion


class LormVecEnv(VecEnv):
    """``num_envs`` LORM environments in one process, stepped on ``nthread`` MuJoCo threads.

    ``stagger=True`` spreads the first episodes' step counters over [0, max_episode_steps) so that
    time-outs do not all fall on the same step (the counters only decide truncation).
    """

    def __init__(
        self,
        config: LormConfig | None = None,
        num_envs: int = 16,
        nthread: int = 2,
        stagger: bool = False,
        reference: ReferenceMotion | None = None,
    ):
        self.config = config or LormConfig()
        self.sim = LormBatch(self.config, num_envs=num_envs, nthread=nthread, reference=reference)
        obs_space = gym.spaces.Box(-np.inf, np.inf, (self.sim.obs_dim,), np.float32)
        act_space = gym.spaces.Box(-1.0, 1.0, (ACT_DIM,), np.float32)
        self.render_mode = None  # SB3 reads it; rendering goes through lorm.viz
        super().__init__(num_envs, obs_space, act_space)
        self.stagger = stagger
        self.step_seconds = 0.0  # wall-clock spent in step_wait (simulation + env logic)
        self._actions = np.zeros((num_envs, ACT_DIM))
        self._seeds: list[int | None] = [None] * num_envs
        self.last_info: dict[str, np.ndarray] = {}

    def reset(self) -> np.ndarray:
        ids = np.arange(self.num_envs)
        seeded = [i for i in ids if self._seeds[i] is not None]
        if seeded:
            self.sim.seed(np.array(seeded), [self._seeds[i] for i in seeded])
            self._seeds = [None] * self.num_envs
        obs = self.sim.reset(ids)
        if self.stagger:
            rng = np.random.default_rng(self.sim.rngs[0].integers(2**31))
            self.sim.steps[:] = rng.integers(0, self.config.max_episode_steps, self.num_envs)
        self.reset_infos = [{} for _ in ids]
        return obs

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        if seed is None:
            seed = int(np.random.default_rng().integers(2**31))
        self._seeds = [seed + i for i in range(self.num_envs)]
        return self._seeds

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        start = time.perf_counter()
        obs, reward, terminated, truncated, info = self.sim.step(self._actions)
        done = terminated | truncated
        self.last_info = info  # the step's (N,) arrays, which infos splits per simulation
        infos = split_info(info)
        ids = np.flatnonzero(done)
        if len(ids):
            for i in ids:
                infos[i]["terminal_observation"] = obs[i].copy()
                infos[i]["TimeLimit.truncated"] = bool(truncated[i])
            obs[ids] = self.sim.reset(ids)
        self.step_seconds += time.perf_counter() - start
        return obs, reward.astype(np.float32), done, infos

    def get_state(self) -> dict[str, np.ndarray]:
        """The simulations' state between steps (:meth:`lorm.envs.core.LormBatch.get_state`)."""
        return self.sim.get_state()

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        """Continue from a :meth:`get_state`: the next step is the one the saved env would have
        taken (no reset; pending seeds are dropped)."""
        self.sim.set_state(state)
        self._seeds = [None] * self.num_envs

    def set_curriculum_steps(self, steps: int) -> None:
        """Training samples so far: drives the randomization curriculum (ramp_steps)."""
        self.sim.curriculum_steps = int(steps)

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list[Any]:
        raise NotImplementedError("LormVecEnv has no per-environment objects to call methods on")

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)
