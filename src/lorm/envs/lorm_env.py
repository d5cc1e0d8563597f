"""The LORM environment as a standard Gymnasium env."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from lorm.envs.config import LormConfig, config_from_dict, replace_config
from lorm.envs.core import ACT_DIM, OBSERVATION_STRUCTURE, LormBatch
from lorm.reference.motion import ReferenceMotion
from lorm.termination import TERMINATION_CAUSES


class LormEnv(gym.Env):
    """Darwin-OP learning to walk from, then faster than, a reference gait (the LORM paper).

    ## Description
    A simulated ROBOTIS Darwin-OP (2.93 kg, 20 servos) walks on a terrain. Each 32 ms control step
    the policy adds a bias to the joint targets of one recorded cycle of a traditional walking
    engine (18 phases, 576 ms); the reward mixes imitation of that cycle with a task reward.

    ## Action Space
    ``Box(-1, 1, (12,))``: the bias δa (Eq. 18) on the controlled joints of paper Table 3, scaled
    by ``action_scale`` (default 0.5 rad). The joint targets are a = â + δa; the other 8 joints
    follow the reference. Targets are clipped to the joint ranges.

    | idx | joint            | unit |     | idx | joint            | unit |
    |-----|------------------|------|-----|-----|------------------|------|
    | 0   | ShoulderR        | rad  |     | 6   | LegLowerR (knee) | rad  |
    | 1   | ShoulderL        | rad  |     | 7   | LegLowerL        | rad  |
    | 2   | PelvR (hip roll) | rad  |     | 8   | AnkleR (pitch)   | rad  |
    | 3   | PelvL            | rad  |     | 9   | AnkleL           | rad  |
    | 4   | LegUpperR (hip pitch) | rad |  | 10  | FootR (ankle roll) | rad |
    | 5   | LegUpperL        | rad  |     | 11  | FootL            | rad  |

    With ``symmetry="reference+state-action"``, actions at phases 9-17 are mirrored left/right
    before the adder (paper Fig. 6). Gaussian noise N(0, ``action_noise_std``) rad is added to δa.

    ## Observation Space
    ``Box(-inf, inf, (71,))`` (paper "State space"), see ``observation_structure``:

    | slice   | name             | meaning                                                   |
    |---------|------------------|-----------------------------------------------------------|
    | 0-34    | env_state        | 35-D state of Table 2, layout below                       |
    | 35-69   | reference_state  | the same 35-D state of the reference at the current phase |
    | 70      | phase            | phase 0-17 (0-8 with state-action symmetry: phase mod 9)  |

    35-D state (lorm.robot.state): base position 0-2 (torso minus mid-ankle point in the heading
    frame; z = height above ground) [m]; Euler roll, pitch, yaw 3-5 [rad] (yaw from +x); linear
    velocity 6-8 [m/s] heading frame; angular velocity 9-11 [rad/s] torso frame; centre of mass
    minus torso 12-14 [m] heading frame; 20 joint angles 15-34 [rad] in JOINT_NAMES order.
    With state-action symmetry both states are mirrored at phases 9-17: by default the exact
    reflection (``mirror="exact"``: joints, and the lateral, roll and yaw components), or only the
    joint angles (``mirror="joints"``, the paper's choice: "other dimensions remained unchanged").

    ## Rewards
    R = w_I R_I + w_T R_T (Eq. 19, w_I = 0.62, w_T = 0.38); see :mod:`lorm.rewards`.

    | term                 | formula                                   | eq.  |
    |----------------------|-------------------------------------------|------|
    | reward_r_joints      | exp(-Σ w_i (q̂_i - q_i)²), w 0.05/0.09     | 25   |
    | reward_r_com         | exp(-Σ (ĉ_j - c_j)²) [m]                   | 26   |
    | reward_r_euler       | exp(-Σ (ô_k - o_k)²) [rad]                 | 27   |
    | reward_imitation     | 0.6 r_joints + 0.3 r_com + 0.1 r_euler    | 24   |
    | reward_r_velocity    | fast: 50 min(Δx, L_max); track: exp(-1e5 (Δx - v_t·0.032)²) | 20, 21 |
    | reward_heading_penalty | -1 if abs(yaw) > 20° else 0             | 22   |
    | reward_task          | r_velocity + heading_penalty              | 23   |

    Every term is in ``info``; Δx is the torso's forward displacement in one control step [m].

    ## Starting State
    RSI (default): a uniformly random phase of the reference cycle, with its recorded joint angles,
    joint velocities, torso pose and velocity, at the origin facing +x. FSI: phase 0.

    ## Episode End
    Terminated (Eq. 28) when the centre of mass is lower than ``com_height_limit`` (0.12 m) above
    the ground, roll or pitch exceeds ``tilt_limit_deg`` (45°; the paper's "roll" and "yaw" are the
    tilt axes of its y-up frame), the heading leaves ``heading_limit_deg`` (60°), or the physics
    diverges (``info["diverged"]``). Truncated after ``max_episode_steps`` (1000). ``info
    ["termination"]`` names the cause.

    ## External Force
    Off by default. ``pushes=PushConfig(force_x=10, force_y=6)`` (paper "External force") applies
    a horizontal force at the torso's centre of mass for ``duration`` (8) control steps every
    ``interval`` (200), the first at step ``start`` (100):

    | option   | meaning                                                                   | unit |
    |----------|---------------------------------------------------------------------------|------|
    | random, axes="one" (default) | each push fore-aft, uniform in ±force_x, or sideways, uniform in ±force_y, even odds (the paper's "up to 10N from forward and back, or up to 6N from the left or right") | N |
    | random, axes="both" | both components drawn at once                                  | N    |
    | random=False | exactly (force_x, force_y) every push                                 | N    |
    | fore_aft_prob (ours; 0.5 = the paper's) | with axes="one", the odds that a push is fore-aft rather than sideways | probability |
    | min_scale (ours; 0 = off) | random pushes' sizes uniform in [min_scale, 1] × force, either sign: more large pushes than the paper's draw | fraction |
    | recovery_steps (ours; 0 = off) | for that many steps from each push's start the reward counts R_I = 1 (Eq. 19): the legs may leave the reference to recover | control steps |
    | recovery="all" | in that window the velocity reward pays its maximum too (only staying up counts; Eq. 22's penalty stays) | |
    | ramp_steps (ours; 0 = off) | in training the forces grow from 0 to full over this many samples, their own curriculum instead of the randomization's ramp_steps | samples |

    ``info["push_force"]`` is the force (x, y, z) in the world frame acting during the step.

    ## Task "command" (ours: the LORM method extended to a velocity-commanded walk)
    ``task="command"`` (options: :class:`lorm.envs.config.CommandConfig`) steers the robot with a
    command (v_x, v_y [m/s] in the heading frame, ω_z [rad/s]), drawn at every reset and redrawn
    every 100-300 steps in training (zero with odds 0.1), held (``command.fixed``) or scheduled
    (``command.schedule``) in evaluation. Deviations from the paper's tasks, all marked here:

    | item | task "command" |
    |------|----------------|
    | observation | ``Box(-inf, inf, (74,))``: the 71-D observation, then the command (71-73); with ``command.observe_velocity``, ``(77,)``: then the robot's cycle-mean velocity (74-76: v̄_x, v̄_y [m/s] heading frame, ω̄_z [rad/s], with the lin/ang velocity noise of ``obs_noise``); with state-action symmetry the command and velocity are mirrored with the state at phases 9-17: (v_x, -v_y, -ω_z) |
    | reference | ``command.reference="grid"``: the walking engine's cycle recorded over a grid of its step commands (``lorm.reference.commanded``), interpolated at the command; ``"fixed"``: the paper's one cycle for every command. Its yaw is 0 at every phase |
    | yaw | state yaw (obs 5) is measured from the commanded heading ψ_c = ∫ω_z dt, not from +x |
    | r_velocity | w_x exp(-vx_scale (Δx_h - v_x·0.032)²) + w_y exp(-((v̄_y - v_y)/σ_y)²) + w_z exp(-((ω̄_z - ω_z)/σ_z)²): Eq. 21's form per axis, Δx_h the forward step in the heading frame, v̄_y and ω̄_z averaged over the last cycle (18 steps) |
    | heading penalty, termination | Eq. 22 and the 60° limit on the yaw from the commanded heading |

    ``info`` adds ``reward_r_vx``, ``reward_r_vy``, ``reward_r_wz``, ``command`` (3) and
    ``body_velocity`` (forward step / dt, v̄_y, ω̄_z).

    ## Observation "robot" (ours: what a Darwin-OP measures; task "command" only)
    ``observation="robot"`` gives the policy only what the robot's 20 encoders and CM-730 IMU
    measure, read as the robot reads them (:mod:`lorm.envs.robot_obs`), and the value function
    the privileged state (asymmetric actor-critic, :mod:`lorm.training.asymmetric`; an export
    keeps the actor alone). ``Box(-inf, inf, (177,))`` = actor (0-99) | critic (100-176):

    | index | part | unit |
    |-------|------|------|
    | 0-19 | encoder angles (4096 ticks per turn; per-episode offsets ``randomization.joint_offset``) | rad |
    | 20-39 | joint rates: difference of successive encoder angles / 32 ms | rad/s |
    | 40-42 | gyro (10-bit counts, ±1600 °/s; 32 ms mean, noise, per-episode bias, board tilt ``imu_tilt``) | rad/s |
    | 43-45 | gravity estimate: unit "up" in torso axes, complementary filter of accelerometer and gyro | 1 |
    | 46 | heading: integrated yaw rate minus integrated commanded ω_z (drifts with the gyro's bias) | rad |
    | 47-48 | leg odometry (:mod:`lorm.leg_odometry`): cycle-mean v_x, v_y of the torso in its level frame, from the stance leg's kinematics | m/s |
    | 49-60 | previous action (residual bias / action_scale) | 1 |
    | 61-95 | reference state of the phase, as in the 71-D observation | |
    | 96 | the phase (0-17) | 1 |
    | 97-99 | the command (v_x, v_y, ω_z) | m/s, rad/s |
    | 100-173 | critic: the 74-D observation of task "command" without noise (Table 2's state) | |
    | 174-176 | critic: the true cycle-mean velocity (v̄_x, v̄_y, ω̄_z) | m/s, rad/s |

    With ``sensor_history`` = k > 0 (ours; 0 by default) the actor also sees the 61 sensor
    numbers (0-60 above) of each of the last k steps, newest first, right after this step's: the
    reference, phase, command and critic parts move up by 61 × k.

    The readings carry an observation latency of U(``obs_latency``) control steps (the previous
    and current readings interpolated), and are quantized to ticks and counts; the same
    :class:`lorm.sensors.RobotObserver` turns them into the actor's input in the simulation and
    in :meth:`lorm.controller.Controller.step_raw` on the robot. With state-action symmetry the
    sensor part and the command are mirrored at phases 9-17 (joints swap sides; the gyro's x, z,
    gravity's y, the heading, the odometry's v_y flip).

    ## Domain Randomization
    Off by default and for the paper's tasks. ``randomization=RandomizationConfig(...)`` draws,
    per simulation at every reset, link masses, contact friction, servo kp, joint damping and
    friction loss (``mujoco.batch`` per-simulation model fields, :mod:`lorm.envs.randomization`), a
    control latency of up to one step (the previous targets act for the first part of the step),
    Gaussian noise on the observed state (``OBS_NOISE_STD`` × ``obs_noise``) and, with
    ``terrains``, the episode's ground from a list (all laid in one model; a simulation collides
    with its own only), with equal odds or the odds of ``terrain_weights``. In training,
    ``ramp_steps`` grows all of it from nothing (a curriculum); ``sensor_ramp`` = (start, end)
    (ours) gives the sensor model of observation "robot" (observation and action latency, joint
    offsets, IMU tilt, sensor noise and biases) its own: off until ``start`` samples, full at
    ``end``.

    ## Arguments
    ``gymnasium.make("lorm/DarwinOP-v0", config=LormConfig(...))`` or keyword overrides of any
    :class:`LormConfig` field, e.g. ``gymnasium.make("lorm/DarwinOP-v0", task="track")``.

    ## Version History
    * v0: first version; task "command" and domain randomization added (the paper's tasks are
      bit-identical to before).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 1 / 0.032}
    observation_structure = OBSERVATION_STRUCTURE

    def __init__(
        self,
        config: LormConfig | None = None,
        render_mode: str | None = None,
        reference: ReferenceMotion | None = None,
        **overrides: Any,
    ):
        if config is None:
            config = LormConfig()
        elif isinstance(config, Mapping):
            config = config_from_dict(config)
        elif not isinstance(config, LormConfig):
            raise ValueError(
                f"config must be a LormConfig or a table of its fields; got {config!r}"
            )
        if overrides:
            config = replace_config(config, **overrides)
        self.config = config
        self.sim = LormBatch(config, num_envs=1, nthread=1, reference=reference)
        self.observation_structure = self.sim.obs_structure  # with the command's slices
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (self.sim.obs_dim,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (ACT_DIM,), np.float32)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self._renderer = None

    @property
    def model(self):
        return self.sim.model

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.sim.seed(np.array([0]), [seed])
        obs = self.sim.reset(np.array([0]))[0]
        return obs, {"phase": int(self.sim.phase[0])}

    def step(self, action):
        obs, reward, terminated, truncated, info = self.sim.step(np.asarray(action)[None])
        info = split_info(info)[0]
        return obs[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]), info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        import mujoco

        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, 480, 640)
        data = self.sim.batch.get_data(0)
        mujoco.mj_forward(self.model, data)
        self._renderer.update_scene(data, camera="track")
        return self._renderer.render()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def split_info(info: dict[str, np.ndarray]) -> list[dict[str, Any]]:
    """Per-simulation info dicts with plain Python values, from the batch's (N, ...) arrays.

    Converting each array once with ``tolist`` is several times faster than indexing N times.
    """
    keys = list(info)
    columns = [info[k].tolist() for k in keys]
    if "termination" in info:  # index -> name
        t = keys.index("termination")
        columns[t] = [TERMINATION_CAUSES[c] for c in columns[t]]
    return [dict(zip(keys, values, strict=True)) for values in zip(*columns, strict=True)]
