"""The LORM environment (paper "General framework of LORM") and its Gymnasium registration."""

from gymnasium.envs.registration import register, registry

from lorm.envs.config import LormConfig, PushConfig, RewardWeights, config_from_dict
from lorm.envs.lorm_env import LormEnv

ENV_ID = "lorm/DarwinOP-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="lorm.envs.lorm_env:LormEnv")

__all__ = ["ENV_ID", "LormConfig", "LormEnv", "PushConfig", "RewardWeights", "config_from_dict"]
