"""N LORM environments stepped together with ``mujoco.batch``: the one implementation behind both the
Gymnasium env (N = 1) and the fast vector env. See :class:`lorm.envs.lorm_env.LormEnv` for the spec.

Everything per step is vectorised over the N simulations in numpy; each simulation has its own
random generator, so simulation i of a batch behaves exactly like a single env with the same seed.
"""

from __future__ import annotations

import json

import mujoco
import mujoco.batch
import numpy as np

from lorm.envs.config import OBS_NOISE_STD, LormConfig, replace_config
from lorm.envs.observation import (  # noqa: F401  (re-exported: lorm.envs.core is their old home)
    COMMAND_DIM,
    OBS_DIM,
    OBSERVATION_STRUCTURE,
    VELOCITY_DIM,
    observation_size,
    observation_structure,
    reference_observation_table,
)
from lorm.envs.randomization import DomainRandomizer
from lorm.envs.robot_obs import RobotSensing
from lorm.reference.motion import ReferenceMotion, load_reference
from lorm.residual import apply_residual, residual_delta
from lorm.rewards import RewardTerms, command_velocity_terms, compute_rewards
from lorm.robot.constants import (
    CONTROL_DT,
    HALF_PHASES,
    NUM_CONTROLLED,
    NUM_PHASES,
)
from lorm.robot.model import RobotIndex, build_mixed_model, build_model, robot_checksum
from lorm.robot.state import STATE_DIM, STATE_LAYOUT, robot_state, wrap_angle
from lorm.sensors import actor_observation
from lorm.symmetry import COMMAND_MIRROR_SIGN, mirror_state
from lorm.termination import termination_causes
from lorm.terrain import Terrain

ACT_DIM = NUM_CONTROLLED
COMMAND_MIRROR = COMMAND_MIRROR_SIGN  # y -> -y reflection of (v_x, v_y, ω_z)
_YAW = STATE_LAYOUT["euler"].start + 2


# TERMINATION_CAUSES: lorm.termination (the one rule, also the reference recorder's)
MAX_JOINT_SPEED = 1e3  # [rad/s] beyond this the simulation is treated as diverged
# Stages computed at the new state after a step or reset: the feet and centre of mass need the
# position stage; the velocity stage on top costs nothing, since a persistent batch's next step
# starts from it (mj_step2) rather than recomputing it.
_END_STAGE = mujoco.mjtStage.mjSTAGE_VEL


# Per-simulation arrays that, with the MuJoCo state rows, the randomized model fields and the
# generators, make up a batch's state between steps (LormBatch.get_state); task "command" adds
# COMMAND_STATE.
BATCH_STATE = ("phase", "steps", "prev_x", "push", "state", "terrain_id", "latency", "prev_targets")
COMMAND_STATE = (
    "command", "heading_cmd", "next_resample", "hist_xy", "hist_yaw", "yaw_unwrapped", "body_vel",
    "cycle_vx", "ref_states", "ref_actions", "ref_qpos", "ref_qvel", "ref_obs",
)  # fmt: skip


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
        rz = config.randomization
        if rz.terrains:
            self.model, self.terrains, terrain_geoms = build_mixed_model(
                rz.terrains, config.servo, config.timestep
            )
            self.terrain = self.terrains[0]
        else:
            self.model, self.terrain = build_model(config.terrain, config.servo, config.timestep)
            self.terrains, terrain_geoms = [self.terrain], []
        self.index = RobotIndex(self.model)
        self.reference = reference if reference is not None else load_env_reference(config)
        self.commanded = config.task == "command"
        self.obs_structure = observation_structure(config)
        self.paper_structure = observation_structure(
            replace_config(config, observation="paper", sensor_history=0)
        )
        self.obs_dim = observation_size(config)
        # Persistent: one MjData per simulation, so the positions and velocities computed at the
        # end of a step (stage=_END_STAGE, needed for the state) are where the next step starts
        # instead of being computed twice. Results are bit-identical to plain mj_step loops.
        self.batch = mujoco.batch.Batch(self.model, nsim=num_envs, nthread=nthread, persistent=True)
        b = self.batch
        self.qpos, self.qvel, self.ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl")
        self.time, self.xfrc = b.bind("time"), b.bind("xfrc_applied")
        self.xpos, self.subtree_com = b.bind("xpos"), b.bind("subtree_com")
        self.randomizer = None
        # The randomizer also draws the action latency: it must exist when only that is on (an
        # evaluation's latency row on the nominal robot and one ground).
        if rz.model_terms or len(terrain_geoms) > 1 or rz.latency_max > 0:
            self.randomizer = DomainRandomizer(
                b, self.model, rz, self.index.joint_qvel, terrain_geoms, config.substeps
            )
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
        self.curriculum_steps: int | None = None  # training samples so far, set by training
        self.terrain_id = np.zeros(n, dtype=np.int64)
        self.latency = np.zeros(n, dtype=np.int64)  # [substeps] of the previous targets
        self.prev_targets = np.zeros((n, self.model.nu))
        self.obs_noise = np.zeros(STATE_DIM)
        for part, std in OBS_NOISE_STD.items():
            self.obs_noise[STATE_LAYOUT[part]] = std * rz.obs_noise
        lin, ang = OBS_NOISE_STD["lin_vel"], OBS_NOISE_STD["ang_vel"]
        self.velocity_noise = np.array([lin, lin, ang]) * rz.obs_noise  # of observe_velocity
        if self.commanded:
            self._init_command_state()
        self.sensing = RobotSensing(self) if config.observation == "robot" else None

    def _ramp(self, ramp: int) -> float:
        """A curriculum's strength in [0, 1] after ``ramp`` training samples (1 outside training)."""
        if ramp == 0 or self.curriculum_steps is None:
            return 1.0
        return min(1.0, self.curriculum_steps / ramp)

    @property
    def strength(self) -> float:
        """The randomization curriculum's strength in [0, 1] (RandomizationConfig.ramp_steps)."""
        return self._ramp(self.config.randomization.ramp_steps)

    @property
    def sensor_strength(self) -> float:
        """The sensor model's size in [0, 1] of full (latencies, calibration, sensor noise): its
        own curriculum (RandomizationConfig.sensor_ramp) where it has one, else the
        randomization's."""
        start, end = self.config.randomization.sensor_ramp
        if end == 0:
            return self.strength
        if self.curriculum_steps is None:
            return 1.0
        return min(1.0, max(0.0, (self.curriculum_steps - start) / (end - start)))

    @property
    def push_strength(self) -> float:
        """The pushes' size in [0, 1] of full: their own curriculum (PushConfig.ramp_steps) where
        they have one, else the randomization's."""
        p = self.config.pushes
        return self._ramp(p.ramp_steps) if p.ramp_steps else self.strength

    # --- task "command" ---------------------------------------------------------------------
    def _init_command_state(self) -> None:
        from lorm.reference.commanded import load_reference_grid

        n, cfg = self.num_envs, self.config
        self.grid = None
        if cfg.command.reference == "grid":
            self.grid = load_reference_grid(
                servo=cfg.servo, expected_checksum=robot_checksum(cfg.servo, cfg.timestep)
            )
        self.command = np.zeros((n, 3))
        self.heading_cmd = np.zeros(n)  # [rad] integral of the commanded turn rate
        self.next_resample = np.zeros(n, dtype=np.int64)
        self.hist_xy = np.zeros((n, NUM_PHASES, 2))  # torso x, y of the last cycle, ring buffer
        self.hist_yaw = np.zeros((n, NUM_PHASES))  # unwrapped yaw of the last cycle
        self.yaw_unwrapped = np.zeros(n)
        self.body_vel = np.zeros((n, 3))  # forward step / dt, cycle-mean v_y, cycle-mean ω_z
        self.cycle_vx = np.zeros(n)  # [m/s] cycle-mean forward speed in the heading frame
        self.ref_states = np.zeros((n, NUM_PHASES, STATE_DIM))
        self.ref_actions = np.zeros((n, NUM_PHASES, self.model.nu))
        self.ref_qpos = np.zeros((n, NUM_PHASES, self.model.nq))
        self.ref_qvel = np.zeros((n, NUM_PHASES, self.model.nv))
        self.ref_obs = np.zeros((n, NUM_PHASES, STATE_DIM + 1))

    def _scheduled(self, steps: np.ndarray) -> np.ndarray:
        """The schedule's command at control step ``steps`` (N,) -> (N, 3)."""
        rows = np.array(self.config.command.schedule)
        k = np.searchsorted(rows[:, 0], steps * CONTROL_DT + 1e-9, side="right") - 1
        return rows[np.clip(k, 0, len(rows) - 1), 1:]

    def _draw_commands(self, ids: np.ndarray) -> None:
        """New commands for simulations ``ids`` (drawn, held or scheduled), and their reference."""
        c = self.config.command
        if c.fixed is not None:
            self.command[ids] = c.fixed
        elif c.schedule:
            self.command[ids] = self._scheduled(self.steps[ids])
        else:
            for i in ids:
                rng = self.rngs[i]
                cmd = np.zeros(3)
                if rng.uniform() >= c.zero_prob:
                    cmd[0] = rng.uniform(*c.vx_range)
                    if c.still_prob and rng.uniform() < c.still_prob:  # drawn only when on
                        cmd[0] = 0.0
                    if rng.uniform() < c.lateral_prob:
                        cmd[1] = rng.uniform(*c.vy_range)
                    if rng.uniform() < c.turn_prob:
                        cmd[2] = rng.uniform(*c.wz_range)
                self.command[i] = cmd
                self.next_resample[i] = self.steps[i] + rng.integers(
                    c.resample_min, c.resample_max + 1
                )
        self._set_reference(ids)

    def _set_reference(self, ids: np.ndarray) -> None:
        symmetrized = self.config.symmetry != "none"
        if self.grid is not None:
            ref = self.grid.lookup(self.command[ids], symmetrized=symmetrized)
        else:  # the one cycle of the paper for every command
            r = self.reference
            ref = {
                k: np.broadcast_to(getattr(r, k), (len(ids),) + getattr(r, k).shape).copy()
                for k in ("states", "actions", "qpos", "qvel")
            }
            ref["states"][..., _YAW] = 0.0
        self.ref_states[ids], self.ref_actions[ids] = ref["states"], ref["actions"]
        self.ref_qpos[ids], self.ref_qvel[ids] = ref["qpos"], ref["qvel"]
        self.ref_obs[ids] = reference_observation_table(
            ref["states"], self.symmetric_policy, self.config.mirror
        )

    def set_command(self, ids: np.ndarray, command) -> None:
        """Hold ``command`` (v_x, v_y, ω_z) in simulations ``ids`` from the next step on, with its
        reference cycle, as a schedule's row does (a live viewer's command). With a config that
        draws or schedules commands, the next draw or row replaces it."""
        if not self.commanded:
            raise ValueError(
                f"set_command needs task command; this batch is task {self.config.task}"
            )
        ids = np.asarray(ids, dtype=np.int64)
        self.command[ids] = np.asarray(command, dtype=np.float64)
        self._set_reference(ids)

    def _update_commands(self) -> None:
        """After a step: redraw due commands, follow the schedule."""
        c = self.config.command
        if c.schedule:
            new = self._scheduled(self.steps)
            changed = np.flatnonzero(np.any(new != self.command, axis=1))
            if len(changed):
                self.command[changed] = new[changed]
                self._set_reference(changed)
        elif c.random:
            due = np.flatnonzero(self.steps >= self.next_resample)
            if len(due):
                self._draw_commands(due)

    def _start_history(self, ids: np.ndarray) -> None:
        yaw = self.state[ids, _YAW] + self.heading_cmd[ids]
        self.yaw_unwrapped[ids] = yaw
        self.hist_xy[ids] = self.qpos[ids, None, 0:2]
        self.hist_yaw[ids] = yaw[:, None]
        self.body_vel[ids] = 0.0
        self.cycle_vx[ids] = 0.0

    def _measure_velocity(self, prev_xy: np.ndarray, ok: np.ndarray) -> np.ndarray:
        """After a step: body velocity estimates; returns the forward step [m] in the heading frame."""
        yaw = self.state[:, _YAW] + self.heading_cmd  # the robot's own heading
        self.yaw_unwrapped += wrap_angle(yaw - wrap_angle(self.yaw_unwrapped))
        c, s = np.cos(yaw), np.sin(yaw)
        d = self.qpos[:, 0:2] - prev_xy
        forward = np.where(ok, c * d[:, 0] + s * d[:, 1], 0.0)
        slot = self.steps % NUM_PHASES
        rows = np.arange(self.num_envs)
        old_xy, old_yaw = self.hist_xy[rows, slot], self.hist_yaw[rows, slot]
        window = np.minimum(self.steps, NUM_PHASES) * CONTROL_DT
        dc = self.qpos[:, 0:2] - old_xy
        self.body_vel[:, 0] = forward / CONTROL_DT
        self.body_vel[:, 1] = (-s * dc[:, 0] + c * dc[:, 1]) / window
        self.body_vel[:, 2] = (self.yaw_unwrapped - old_yaw) / window
        self.cycle_vx = (c * dc[:, 0] + s * dc[:, 1]) / window
        self.hist_xy[rows, slot] = self.qpos[:, 0:2]
        self.hist_yaw[rows, slot] = self.yaw_unwrapped
        return forward

    # --- state, for checkpoints --------------------------------------------------------------
    def _state_names(self) -> tuple[str, ...]:
        return BATCH_STATE + (COMMAND_STATE if self.commanded else ())

    def get_state(self) -> dict[str, np.ndarray]:
        """Everything the next steps depend on, as plain arrays (np.savez writes them without
        pickle): MuJoCo's state rows (``mjSTATE_INTEGRATION``: time, qpos, qvel, act, warm start,
        ctrl, applied forces...), the randomized model fields, the per-simulation arrays of
        BATCH_STATE (and COMMAND_STATE), the curriculum's sample count and each simulation's
        generator state (JSON text). :meth:`set_state` on a batch of the same config continues
        bit-identically."""
        out = {"mj_state": self.batch.state.copy()}
        if self.randomizer is not None:
            out.update({f"model.{k}": v.copy() for k, v in self.randomizer.fields.items()})
        out.update({name: getattr(self, name).copy() for name in self._state_names()})
        steps = -1 if self.curriculum_steps is None else self.curriculum_steps
        out["curriculum_steps"] = np.array(steps, dtype=np.int64)
        out["rngs"] = np.array(json.dumps([r.bit_generator.state for r in self.rngs]))
        if self.sensing is not None:
            out.update(self.sensing.get_state())
        return out

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        """Restore a state from :meth:`get_state`; ValueError naming the first field that is
        missing or does not fit this batch (another config or number of simulations)."""
        model_fields = self.randomizer.fields if self.randomizer is not None else {}
        expected = {"mj_state": self.batch.state}
        expected.update({f"model.{k}": v for k, v in model_fields.items()})
        expected.update({name: getattr(self, name) for name in self._state_names()})
        extra = sorted(k for k in state if k.startswith("model.") and k not in expected)
        if extra:
            raise ValueError(f"env state: randomized field {extra[0]} is not randomized here")
        for key, current in expected.items():
            if key not in state:
                raise ValueError(f"env state: {key} is missing")
            if np.shape(state[key]) != current.shape:
                raise ValueError(
                    f"env state: {key} has shape {np.shape(state[key])}, this env {current.shape}"
                )
        rngs = json.loads(str(state["rngs"]))
        if len(rngs) != self.num_envs:
            raise ValueError(f"env state: {len(rngs)} generators for {self.num_envs} simulations")
        for key, field in model_fields.items():
            field[...] = state[f"model.{key}"]
        if "body_mass" in model_fields:  # derived masses and inertias, as after a draw
            self.batch.set_const()
        self.batch.state[...] = state["mj_state"]
        for name in self._state_names():
            current = getattr(self, name)
            setattr(self, name, np.array(state[name], dtype=current.dtype))
        steps = int(state["curriculum_steps"])
        self.curriculum_steps = None if steps < 0 else steps
        for rng, saved in zip(self.rngs, rngs, strict=True):
            rng.bit_generator.state = saved
        if self.sensing is not None:
            self.sensing.set_state(state)
        # The positions and velocities a step ends with (stage _END_STAGE), where the next starts.
        self.batch.forward(stage=_END_STAGE)

    # --- seeding and reset ------------------------------------------------------------------
    def seed(self, ids: np.ndarray, seeds: list[int | None]) -> None:
        for i, s in zip(ids, seeds, strict=True):
            self.rngs[i] = np.random.default_rng(s)

    def reset(self, ids: np.ndarray | None = None, phases: np.ndarray | None = None) -> np.ndarray:
        """Start new episodes in simulations ``ids`` (RSI or FSI); returns their observations.

        ``phases``: the reference phase (0-17) each starts at, instead of RSI's draw; the
        generators still make that draw, so every later draw (commands, randomization, pushes) is
        the one the seed's own episode makes."""
        ids = np.arange(self.num_envs) if ids is None else np.asarray(ids, dtype=np.int64)
        if self.config.init == "rsi":
            drawn = np.array([self.rngs[i].integers(NUM_PHASES) for i in ids], dtype=np.int64)
        else:
            drawn = np.zeros(len(ids), dtype=np.int64)
        if phases is None:
            phases = drawn
        else:
            phases = np.asarray(phases, dtype=np.int64).reshape(-1)
            if phases.shape != ids.shape or phases.min() < 0 or phases.max() >= NUM_PHASES:
                raise ValueError(
                    f"start phases must be {len(ids)} integers in [0, {NUM_PHASES - 1}]; got "
                    f"{phases.tolist()}"
                )
        if self.randomizer is not None:
            self.terrain_id[ids], self.latency[ids] = self.randomizer.draw(
                ids, self.rngs, self.strength, self.sensor_strength
            )
        if self.sensing is not None:
            self.sensing.draw(ids, self.sensor_strength)
        self.steps[ids] = 0
        if self.commanded:
            self.heading_cmd[ids] = 0.0
            self._draw_commands(ids)
            qpos, qvel = self.ref_qpos[ids, phases], self.ref_qvel[ids, phases]
            actions = self.ref_actions[ids, phases]
        else:
            qpos, qvel = self.reference.qpos[phases], self.reference.qvel[phases]
            actions = self.reference.actions[phases]
        self.batch.reset(ids, stage=mujoco.mjtStage.mjSTAGE_NONE)
        self.qpos[ids] = qpos
        self.qvel[ids] = qvel
        self.ctrl[ids] = actions
        self.prev_targets[ids] = actions
        self.xfrc[ids] = 0.0
        self.batch.forward(ids, stage=_END_STAGE)
        self.phase[ids] = phases
        self.prev_x[ids] = self.qpos[ids, 0]
        self.push[ids] = 0.0
        self.state[ids] = self._robot_state(ids)
        if self.commanded:
            self._start_history(ids)
        if self.sensing is not None:
            self.sensing.reset(ids)
        return self.observe(ids)

    # --- observation ------------------------------------------------------------------------
    def ground_height(self, x: np.ndarray, y: np.ndarray, ids: np.ndarray | slice) -> np.ndarray:
        """Height of each simulation's own terrain under (x, y) [m]: (n, ...) points of simulations
        ``ids`` (n of them), or of every simulation with ``ids=slice(None)``."""
        if len(self.terrains) == 1:
            return self.terrain.height(x, y)
        out = np.empty(np.shape(x))
        for terrain, rows in self._terrain_rows(ids):
            out[rows] = terrain.height(x[rows], y[rows])
        return out

    def _terrain_rows(self, ids: np.ndarray | slice) -> list[tuple[Terrain, np.ndarray]]:
        """Each terrain in use and the rows (of ``ids``) on it (the heights are elementwise, so
        grouping changes no value)."""
        which = self.terrain_id[ids]
        rows = [(t, np.flatnonzero(which == k)) for k, t in enumerate(self.terrains)]
        return [(t, r) for t, r in rows if len(r)]

    def _robot_state(self, ids: np.ndarray | slice, ground: np.ndarray | None = None) -> np.ndarray:
        """The 35-D state of simulations ``ids``; ``ground``: the ground height under their torso,
        if known."""
        qpos = self.qpos[ids]
        if ground is None:
            ground = self.ground_height(qpos[:, 0], qpos[:, 1], ids)
        state = robot_state(
            qpos, self.qvel[ids], self.index.joint_qpos, self.xpos[ids][:, self.index.feet],
            self.subtree_com[ids, self.index.torso], ground,
        )  # fmt: skip
        if self.commanded:  # yaw from the commanded heading
            state[:, _YAW] = wrap_angle(state[:, _YAW] - self.heading_cmd[ids])
        return state

    def _reference_observations(self) -> np.ndarray:
        """(18, 36) reference-state-and-phase part of the observation at each phase."""
        return reference_observation_table(
            self.reference.states, self.symmetric_policy, self.config.mirror
        )

    def mirrored(self, ids: np.ndarray | slice = slice(None)) -> np.ndarray:
        """Which of these simulations observe the mirrored state and command now (phases 9-17
        under state-action symmetry, Fig. 6): a boolean array, all False without symmetry."""
        return (self.phase[ids] >= HALF_PHASES) & self.symmetric_policy

    def observe(self, ids: np.ndarray | slice) -> np.ndarray:
        """71-D observations (74-D with the command of task "command", 77-D with its cycle-mean
        velocity too); with state-action symmetry, phases 9-17 are mirrored (Fig. 6), the command
        and velocity with them. Observation "robot": [actor | critic], lorm.envs.robot_obs."""
        if self.sensing is not None:
            rows = np.arange(self.num_envs)[ids]
            second = self.mirrored(ids)
            actor = actor_observation(
                self.sensing.observer.observation(ids), self.ref_obs[rows, self.phase[ids]],
                self.command[ids], second, COMMAND_MIRROR,
            )  # fmt: skip
            velocity = np.stack(
                [self.cycle_vx[ids], self.body_vel[ids, 1], self.body_vel[ids, 2]], 1
            )
            velocity = np.where(second[:, None], velocity * COMMAND_MIRROR, velocity)
            critic = np.concatenate([self._paper_obs(ids, noise=False), velocity], axis=1)
            return np.concatenate([actor, critic], axis=1).astype(np.float32)
        return self._paper_obs(ids, noise=True)

    def _paper_obs(self, ids: np.ndarray | slice, noise: bool) -> np.ndarray:
        env_state = self.state[ids]
        phase = self.phase[ids]
        if noise and self.config.randomization.obs_noise > 0:
            rows = np.arange(self.num_envs)[ids]
            noise = np.empty((len(rows), STATE_DIM))
            for j, i in enumerate(rows):  # each simulation's own generator, in place
                self.rngs[i].standard_normal(out=noise[j])
            env_state = env_state + noise * (self.obs_noise * self.sensor_strength)
        second = self.mirrored(ids)
        if self.symmetric_policy:
            if np.any(second):
                env_state = env_state.copy()
                env_state[second] = mirror_state(env_state[second], self.config.mirror)
        dim = OBS_DIM + COMMAND_DIM * self.commanded if self.sensing is not None else self.obs_dim
        out = np.empty((len(phase), dim), dtype=np.float32)
        out[:, :STATE_DIM] = env_state
        if not self.commanded:
            out[:, STATE_DIM:] = self._ref_obs[phase]
            return out
        rows = np.arange(self.num_envs)[ids]
        out[:, STATE_DIM:OBS_DIM] = self.ref_obs[rows, phase]
        blocks = {"command": self.command[ids]}
        if self.config.command.observe_velocity:
            velocity = np.stack(
                [self.cycle_vx[ids], self.body_vel[ids, 1], self.body_vel[ids, 2]], 1
            )
            if self.config.randomization.obs_noise > 0:
                noise = np.stack([self.rngs[i].standard_normal(VELOCITY_DIM) for i in rows])
                velocity = velocity + noise * (self.velocity_noise * self.sensor_strength)
            blocks["velocity"] = velocity
        for name, block in blocks.items():  # both reflect as (v_x, -v_y, -ω_z)
            if self.symmetric_policy:
                block = np.where(second[:, None], block * COMMAND_MIRROR, block)
            out[:, self.paper_structure[name]] = block
        return out

    # --- step -------------------------------------------------------------------------------
    def joint_targets(self, actions: np.ndarray, noise: bool = True) -> np.ndarray:
        """Eq. 18 (:mod:`lorm.residual`): a = â + δa on the 12 controlled joints; the other 8
        follow the reference. (N, 12) actions -> (N, 20) joint targets [rad]."""
        delta = residual_delta(actions, self.phase, self.config.action_scale, self.symmetric_policy)
        self.last_delta = delta  # the bias the policy asked for (the robot observes its own)
        if noise and self.config.action_noise_std > 0:
            std = self.config.action_noise_std
            noise = np.empty((self.num_envs, ACT_DIM))
            for j, rng in enumerate(self.rngs):  # in place; normal(0, std) is 0 + std * N(0, 1)
                rng.standard_normal(out=noise[j])
            delta = delta + (0.0 + std * noise)
        if self.commanded:
            reference = self.ref_actions[np.arange(self.num_envs), self.phase]
        else:
            reference = self.reference.actions[self.phase]
        return apply_residual(reference, delta, self.ctrl_low, self.ctrl_high)

    def _update_pushes(self) -> None:
        p = self.config.pushes
        if not p.enabled:
            return
        active = p.in_window(self.steps, p.duration)
        starting = active & p.in_window(self.steps, 1)
        for i in np.flatnonzero(starting):
            if not p.random:
                self.push[i] = (p.force_x, p.force_y, 0.0)
                continue
            rng = self.rngs[i]
            fx = rng.uniform(-p.force_x, p.force_x)
            fy = rng.uniform(-p.force_y, p.force_y)
            if p.min_scale:  # sizes in [min_scale, 1] x force, the sign kept: the same draws
                fx = np.sign(fx) * (p.min_scale * abs(p.force_x) + (1 - p.min_scale) * abs(fx))
                fy = np.sign(fy) * (p.min_scale * abs(p.force_y) + (1 - p.min_scale) * abs(fy))
            fx, fy = fx * self.push_strength, fy * self.push_strength  # 1 without a curriculum
            if p.axes == "one" and fx != 0.0 and fy != 0.0:  # fore-aft or sideways
                if p.fore_aft_prob == 0.5:  # the paper's even odds, drawn as they always were
                    fore_aft = rng.integers(2) == 0
                else:
                    fore_aft = rng.random() < p.fore_aft_prob
                if fore_aft:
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
        if actions.dtype.kind not in "fiu":
            raise ValueError(f"actions must be numbers; got an array of {actions.dtype}")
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
        if self.sensing is not None:
            self.sensing.set_action(self.last_delta, self.config.action_scale)
        self._update_pushes()
        push_now = self.push.copy()
        p = self.config.pushes
        recovering = (
            p.in_window(self.steps, p.recovery_steps) if p.enabled and p.recovery_steps else None
        )
        start_time = self.time.copy()
        if self.sensing is not None:
            self.sensing.before_step()
        prev_xy = self.qpos[:, 0:2].copy() if self.commanded else None
        diverged = np.zeros(self.num_envs, dtype=bool)
        applied = self._advance(targets, diverged)
        # MuJoCo resets a simulation whose accelerations blow up (time goes back to 0). The reset also
        # zeroes ctrl, which catches a blow-up in an episode's first step, where time starts at 0.
        diverged |= self.time < start_time + 0.5 * self.config.substeps * self.model.opt.timestep
        # Per simulation only when some simulation fails a check (the usual step passes them all).
        if not np.array_equal(self.ctrl, applied):
            diverged |= np.any(self.ctrl != applied, axis=1)
        if not np.isfinite(self.qpos).all():
            diverged |= ~np.all(np.isfinite(self.qpos), axis=1)
        if not np.abs(self.qvel).max() <= MAX_JOINT_SPEED:  # also true for a NaN
            diverged |= np.any(np.abs(self.qvel) > MAX_JOINT_SPEED, axis=1)
        self.prev_targets = targets

        self.steps += 1
        self.phase = (self.phase + 1) % NUM_PHASES
        ok = ~diverged
        if self.commanded:  # the commanded heading turns during the step
            self.heading_cmd = wrap_angle(self.heading_cmd + self.command[:, 2] * CONTROL_DT)
        com = self.subtree_com[:, self.index.torso]
        com_ground = None
        if np.any(diverged):
            self.qpos[diverged] = np.nan_to_num(self.qpos[diverged])
            self.state[ok] = self._robot_state(np.flatnonzero(ok))
        else:  # the ground under the torso and under the centre of mass in one lookup
            xy = self.qpos[:, None, 0:2], com[:, None, 0:2]
            both = np.concatenate(xy, axis=1)  # (N, 2 points, x y)
            ground = self.ground_height(both[..., 0], both[..., 1], slice(None))
            com_ground = ground[:, 1]
            self.state[:] = self._robot_state(slice(None), ground[:, 0])
        x = self.qpos[:, 0]
        extra = {}
        if self.commanded:
            forward_step = self._measure_velocity(prev_xy, ok)
            rows = np.arange(self.num_envs)
            ref_state = self.ref_states[rows, self.phase]
            c = self.config.command
            vx_measure = forward_step if c.vx_window == "step" else self.cycle_vx * CONTROL_DT
            r_vx, r_vy, r_wz = command_velocity_terms(
                vx_measure, self.body_vel[:, 1], self.body_vel[:, 2], self.command, c
            )
            velocity = c.vx_weight * r_vx + c.vy_weight * r_vy + c.wz_weight * r_wz
            extra = {
                "reward_r_vx": r_vx, "reward_r_vy": r_vy, "reward_r_wz": r_wz,
                "command": self.command.copy(), "body_velocity": self.body_vel.copy(),
            }  # fmt: skip
        else:
            forward_step = np.where(ok, x - self.prev_x, 0.0)
            ref_state = self.reference.states[self.phase]
            velocity = None
        self.prev_x = x.copy()
        terms: RewardTerms = compute_rewards(
            self.state, ref_state, forward_step, self.config, velocity, recovering
        )
        reward = np.where(ok, terms.total, 0.0)

        cfg = self.config
        if com_ground is None:
            com_ground = self.ground_height(com[:, 0], com[:, 1], slice(None))
        com_height = com[:, 2] - com_ground
        euler = self.state[:, 3:6]
        cause = termination_causes(
            com_height, euler, diverged, cfg.com_height_limit, cfg.tilt_limit_deg,
            cfg.heading_limit_deg,
        )  # fmt: skip
        terminated = cause > 0
        truncated = (self.steps >= cfg.max_episode_steps) & ~terminated

        info = terms.as_dict()
        info.update(
            x_position=x.copy(), forward_step=forward_step, phase=self.phase.copy(),
            termination=cause, diverged=diverged, push_force=push_now, **extra,
        )  # fmt: skip
        if self.sensing is not None:  # the readings of the step, with the command held in it
            self.sensing.after_step(self.command)
        if self.commanded:
            self._update_commands()
        return self.observe(slice(None)), reward, terminated, truncated, info

    def _advance(self, targets: np.ndarray, diverged: np.ndarray) -> np.ndarray:
        """Step the physics one control step; returns the targets applied last. With latency,
        simulation i keeps its previous targets for its first ``latency[i]`` substeps: the step runs
        in segments between the distinct latencies."""
        n = self.config.substeps
        cuts = [0, *sorted(set(self.latency[(self.latency > 0) & (self.latency < n)].tolist())), n]
        late = np.any(self.latency)
        applied = targets
        for a, b in zip(cuts[:-1], cuts[1:], strict=True):
            if late:
                applied = np.where((self.latency > a)[:, None], self.prev_targets, targets)
            self.ctrl[:] = applied if self.sensing is None else applied - self.sensing.joint_offset
            stage = _END_STAGE if b == n else mujoco.mjtStage.mjSTAGE_NONE
            try:
                self.batch.step(nstep=b - a, stage=stage)
            except mujoco.batch.SimulationError as err:
                diverged[np.asarray(err.ids, dtype=np.int64)] = True
        return applied if self.sensing is None else applied - self.sensing.joint_offset
