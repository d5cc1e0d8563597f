"""The observation's layout: which entries of a config's observation hold what.

The paper's tasks observe Table 2's 71-D state: the robot's 35-D state, the reference's at the
phase, the phase (:data:`OBSERVATION_STRUCTURE`); task ``command`` appends the command (and, with
``command.observe_velocity``, the cycle-mean velocity). Observation ``robot`` (what a Darwin-OP
measures, with a privileged critic) is laid out by :func:`lorm.envs.robot_obs.robot_structure`.
"""

from __future__ import annotations

from lorm.envs.config import LormConfig
from lorm.envs.robot_obs import robot_structure
from lorm.robot.state import STATE_DIM
from lorm.symmetry import reference_observation_table  # noqa: F401  (its old home)

OBS_DIM = 2 * STATE_DIM + 1  # environment state, reference state, phase (paper "State space")
COMMAND_DIM = 3  # task "command": (v_x, v_y, ω_z) after the 71-D observation
VELOCITY_DIM = 3  # command.observe_velocity: the cycle-mean (v̄_x, v̄_y, ω̄_z) after the command


def observation_size(config: LormConfig) -> int:
    """Observation length of a config: 71, plus the command for task "command" (and the
    cycle-mean velocity with ``command.observe_velocity``)."""
    return max(s.stop for s in observation_structure(config).values())


# name -> slice of the 71-D observation (documented in LormEnv, tested against the real obs).
OBSERVATION_STRUCTURE: dict[str, slice] = {
    "env_state": slice(0, STATE_DIM),
    "reference_state": slice(STATE_DIM, 2 * STATE_DIM),
    "phase": slice(2 * STATE_DIM, OBS_DIM),
}


def observation_structure(config: LormConfig) -> dict[str, slice]:
    """Name -> slice of a config's observation: OBSERVATION_STRUCTURE, then for task "command"
    the command and, with ``command.observe_velocity``, the cycle-mean velocity; for observation
    "robot", :func:`lorm.envs.robot_obs.robot_structure` (actor, then critic)."""
    if config.observation == "robot":
        return robot_structure(OBS_DIM + COMMAND_DIM, config.sensor_history)
    out = dict(OBSERVATION_STRUCTURE)
    if config.task == "command":
        out["command"] = slice(OBS_DIM, OBS_DIM + COMMAND_DIM)
        if config.command.observe_velocity:
            out["velocity"] = slice(OBS_DIM + COMMAND_DIM, OBS_DIM + COMMAND_DIM + VELOCITY_DIM)
    return out
