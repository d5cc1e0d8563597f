"""N LORM environments stepped together with ``mujoco.batch``: the one implementation behind both the
Gymnasium env (N = 1) and the fast vector env. See :class:`lorm.envs.lorm_env.LormEnv` for the spec.

Everything per step is vectorised over the N simulations in numpy; each simulation has its own
random generator, so simulation i of a batch behaves exactly like a single env with the same seed.
"""

from __future__ import annotations

import mujoco
import mujoco.batch
import numpy as np

from lorm.envs.config import LormConfig
from lorm.reference.motion import ReferenceMotion, load_reference
from lorm.rewards import RewardTerms, compute_rewards
from lorm.robot.constants import CONTROLLED_INDEX, HALF_PHASES, NUM_CONTROLLED, NUM_PHASES
from lorm.robot.model import RobotIndex, build_model, robot_checksum
from lorm.robot.state import robot_state
from lorm.symmetry import STATE_DIM, mirror_action, mirror_state

OBS_DIM = 2 * STATE_DIM + 1  # environment state, reference state, phase (paper "State space")
ACT_DIM = NUM_CONTROLLED

# name -> slice of the 71-D observation (documented in LormEnv, tested against the real obs).
OBSERVATION_STRUCTURE: dict[str, slice] = {
    "env_state": slice(0, STATE_DIM),
    "reference_state": slice(STATE_DIM, 2 * STATE_DIM),
    "phase": slice(2 * STATE_DIM, OBS_DIM),
}

TERMINATION_CAUSES = ("none", "com_height", "tilt", "heading", "diverged")
MAX_JOINT_SPEED = 1e3  # [rad/s] beyond this the simulation is treated as diverged
# Stages computed at the new state after a step or reset: the feet and centre of mass need the
# position stage; the velocity stage on top costs nothing, since a persistent batch's next step
# starts from it (mj_step2) rather than recomputing it.
_END_STAGE = mujoco.mjtStage.mjSTAGE_VEL


def load_env_reference(config: LormConfig) -> ReferenceMotion:
    """The shipped reference for the config's servo model, symmetrized if the config asks."""
    ref = load_reference(
        servo=config.servo, expected_checksum=robot_checksum(config.servo, config.timestep)
    )
    return ref if config.symmetry == "none" else ref.symmetrized()


class LormBatch:
    """State and dynamics of ``num_envs`` LORM environments."""

    def __init__(
        self,
        config: LormConfig,
        num_envs: int = 1,
        nthread: int = 1,
        reference: ReferenceMotion | None = None,
    ):
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.config = config
        self.num_envs = num_envs
        self.model, self.terrain = build_model(config.terrain, config.servo, config.timestep)
        self.index = RobotIndex(self.model)
        self.reference = reference if reference is not None else load_env_reference(config)
        # Persistent: one MjData per simulation, so the positions and velocities computed at the
        # end of a step (stage=_END_STAGE, needed for the state) are where the next step starts
        # instead of being computed twice. Results are bit-identical to plain mj_step loops.
        self.batch = mujoco.batch.Batch(self.model, nsim=num_envs, nthread=nthread, persistent=True)
        b = self.batch
        self.qpos, self.qvel, self.ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl")
        self.time, self.xfrc = b.bind("time"), b.bind("xfrc_applied")
        self.xpos, self.subtree_com = b.bind("xpos"), b.bind("subtree_com")
        self.ctrl_low = self.model.actuator_ctrlrange[:, 0].copy()
        self.ctrl_high = self.model.actuator_ctrlrange[:, 1].copy()
        self.symmetric_policy = config.symmetry == "reference+state-action"
        self._ref_obs = self._reference_observations()

        n = num_envs
        self.phase = np.zeros(n, dtype=np.int64)
        self.steps = np.zeros(n, dtype=np.int64)
        self.prev_x = np.zeros(n)
        self.push = np.zeros((n, 3))
        self.state = np.zeros((n, STATE_DIM))
        self.rngs = [
            np.random.default_rng(None if config.seed is None else config.seed + i)
            for i in range(n)
        ]

    # --- seeding and reset ------------------------------------------------------------------
    def seed(self, ids: np.ndarray, seeds: list[int | None]) -> None:
        for i, s in zip(ids, seeds, strict=True):
            self.rngs[i] = np.random.default_rng(s)

    def reset(self, ids: np.ndarray | None = None) -> np.ndarray:
        """Start new episodes in simulations ``ids`` (RSI or FSI); returns their observations."""
        ids = np.arange(self.num_envs) if ids is None else np.asarray(ids, dtype=np.int64)
        if self.config.init == "rsi":
            phases = np.array([self.rngs[i].integers(NUM_PHASES) for i in ids], dtype=np.int64)
        else:
            phases = np.zeros(len(ids), dtype=np.int64)
        self.batch.reset(ids, stage=mujoco.mjtStage.mjSTAGE_NONE)
        self.qpos[ids] = self.reference.qpos[phases]
        self.qvel[ids] = self.reference.qvel[phases]
        self.ctrl[ids] = self.reference.actions[phases]
        self.xfrc[ids] = 0.0
        self.batch.forward(ids, stage=_END_STAGE)
        self.phase[ids] = phases
        self.steps[ids] = 0
        self.prev_x[ids] = self.qpos[ids, 0]
        self.push[ids] = 0.0
        self.state[ids] = self._robot_state(ids)
        return self.observe(ids)

    # --- observation ------------------------------------------------------------------------
    def _robot_state(self, ids: np.ndarray | slice) -> np.ndarray:
        qpos = self.qpos[ids]
        ground = self.terrain.height(qpos[:, 0], qpos[:, 1])
        return robot_state(
            qpos, self.qvel[ids], self.index.joint_qpos, self.xpos[ids][:, self.index.feet],
            self.subtree_com[ids, self.index.torso], ground,
        )  # fmt: skip

    def _reference_observations(self) -> np.ndarray:
        """(18, 36) reference-state-and-phase part of the observation at each phase; with
        state-action symmetry, phases 9-17 are mirrored and fed as phase - 9 (Fig. 6)."""
        phases = np.arange(NUM_PHASES)
        ref_state = self.reference.states.copy()
        phase_obs = phases.astype(np.float64)
        if self.symmetric_policy:
            second = phases >= HALF_PHASES
            ref_state[second] = mirror_state(ref_state[second], self.config.mirror)
            phase_obs[second] -= HALF_PHASES
        return np.concatenate([ref_state, phase_obs[:, None]], axis=1)

    def observe(self, ids: np.ndarray | slice) -> np.ndarray:
        """71-D observations; with state-action symmetry, phases 9-17 are mirrored (Fig. 6)."""
        env_state = self.state[ids]
        phase = self.phase[ids]
        if self.symmetric_policy:
            second = phase >= HALF_PHASES
            if np.any(second):
                env_state = env_state.copy()
                env_state[second] = mirror_state(env_state[second], self.config.mirror)
        out = np.empty((len(phase), OBS_DIM), dtype=np.float32)
        out[:, :STATE_DIM] = env_state
        out[:, STATE_DIM:] = self._ref_obs[phase]
        return out

    # --- step -------------------------------------------------------------------------------
    def joint_targets(self, actions: np.ndarray, noise: bool = True) -> np.ndarray:
        """Eq. 18: a = â + δa on the 12 controlled joints; the other 8 follow the reference."""
        delta = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0) * self.config.action_scale
        if self.symmetric_policy:
            second = self.phase >= HALF_PHASES
            delta = np.where(second[:, None], mirror_action(delta), delta)
        if noise and self.config.action_noise_std > 0:
            std = self.config.action_noise_std
            delta = delta + np.stack([rng.normal(0.0, std, ACT_DIM) for rng in self.rngs])
        targets = self.reference.actions[self.phase].copy()
        targets[:, CONTROLLED_INDEX] += delta
        return np.clip(targets, self.ctrl_low, self.ctrl_high)

    def _update_pushes(self) -> None:
        p = self.config.pushes
        if not p.enabled:
            return
        k = self.steps - p.start
        active = (k >= 0) & (k % p.interval < p.duration)
        starting = active & (k % p.interval == 0)
        for i in np.flatnonzero(starting):
            if not p.random:
                self.push[i] = (p.force_x, p.force_y, 0.0)
                continue
            rng = self.rngs[i]
            fx = rng.uniform(-p.force_x, p.force_x)
            fy = rng.uniform(-p.force_y, p.force_y)
            if p.axes == "one" and fx != 0.0 and fy != 0.0:  # fore-aft or sideways, even odds
                if rng.integers(2) == 0:
                    fy = 0.0
                else:
                    fx = 0.0
            self.push[i] = (fx, fy, 0.0)
        self.push[~active] = 0.0
        self.xfrc[:, self.index.torso, :3] = self.push

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """Advance every simulation one 32 ms control step.

        Returns observations (N, 71), rewards (N,), terminated (N,), truncated (N,) and a dict of
        (N,) arrays: every reward term, ``x_position``, ``forward_step``, ``phase``, ``push_force``
        and ``termination`` (index into TERMINATION_CAUSES). Does not reset finished simulations.
        """
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs, ACT_DIM):
            raise ValueError(
                f"actions must have shape {(self.num_envs, ACT_DIM)}, got {actions.shape}"
            )
        if not np.all(np.isfinite(actions)):
            bad = np.flatnonzero(~np.all(np.isfinite(actions), axis=1))
            raise ValueError(
                f"actions contain NaN or inf (simulations {bad.tolist()}); the policy is broken"
            )
        targets = self.joint_targets(actions)
        self.ctrl[:] = targets
        self._update_pushes()
        push_now = self.push.copy()
        start_time = self.time.copy()
        diverged = np.zeros(self.num_envs, dtype=bool)
        try:
            self.batch.step(nstep=self.config.substeps, stage=_END_STAGE)
        except mujoco.batch.SimulationError as err:
            diverged[np.asarray(err.ids, dtype=np.int64)] = True
        # MuJoCo resets a simulation whose accelerations blow up (time goes back to 0). The reset also
        # zeroes ctrl, which catches a blow-up in an episode's first step, where time starts at 0.
        diverged |= self.time < start_time + 0.5 * self.config.substeps * self.model.opt.timestep
        diverged |= np.any(self.ctrl != targets, axis=1)
        diverged |= ~np.all(np.isfinite(self.qpos), axis=1)
        diverged |= np.any(np.abs(self.qvel) > MAX_JOINT_SPEED, axis=1)

        self.steps += 1
        self.phase = (self.phase + 1) % NUM_PHASES
        ok = ~diverged
        if np.any(diverged):
            self.qpos[diverged] = np.nan_to_num(self.qpos[diverged])
            self.state[ok] = self._robot_state(np.flatnonzero(ok))
        else:
            self.state[:] = self._robot_state(slice(None))
        x = self.qpos[:, 0]
        forward_step = np.where(ok, x - self.prev_x, 0.0)
        self.prev_x = x.copy()
        terms: RewardTerms = compute_rewards(
            self.state, self.reference.states[self.phase], forward_step, self.config
        )
        reward = np.where(ok, terms.total, 0.0)

        cfg = self.config
        com_height = self.subtree_com[:, self.index.torso, 2] - self.terrain.height(
            self.subtree_com[:, self.index.torso, 0], self.subtree_com[:, self.index.torso, 1]
        )
        euler = self.state[:, 3:6]
        cause = np.zeros(self.num_envs, dtype=np.int64)
        cause[np.abs(euler[:, 2]) > np.radians(cfg.heading_limit_deg)] = TERMINATION_CAUSES.index(
            "heading"
        )
        tilt = np.abs(euler[:, :2]).max(axis=1) > np.radians(cfg.tilt_limit_deg)
        cause[tilt] = TERMINATION_CAUSES.index("tilt")
        cause[com_height < cfg.com_height_limit] = TERMINATION_CAUSES.index("com_height")
        cause[diverged] = TERMINATION_CAUSES.index("diverged")
        terminated = cause > 0
        truncated = (self.steps >= cfg.max_episode_steps) & ~terminated

        info = terms.as_dict()
        info.update(
            x_position=x.copy(), forward_step=forward_step, phase=self.phase.copy(),
            termination=cause, diverged=diverged, push_force=push_now,
        )  # fmt: skip
        return self.observe(slice(None)), reward, terminated, truncated, info
