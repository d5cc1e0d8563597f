"""PPO training of LORM policies with Stable-Baselines3 (paper "Proximal policy gradient", Table 1).

A run folder holds everything needed to continue or reproduce a run::

    RUN/config.json          the resolved env + training config, command line, versions
    RUN/checkpoints/N/       model.zip + obs_norm.npz at N env steps, written then renamed, and
                             the rest of the run's state at that rollout boundary (simulations and
                             generators: env_state.npz; SB3, normalisation, episode statistics,
                             global generators: training_state.pkl)
    RUN/latest.json          which checkpoint is the newest (replaced atomically)
    RUN/tb/                  TensorBoard logs: reward/<term>, episode length, forward speed
    RUN/progress.csv         the learning curve, one row per update (steps, training wall-clock,
                             mean episode reward and length, forward speed, samples/s)
    RUN/policy.zip + .json   the final exported policy (see lorm.policies)

``--resume`` continues from ``latest.json``; a run killed at any moment (even by kill -9) loses at
most one checkpoint interval (plus the rollout in progress), never leaves a half-written checkpoint
in use, and ends bit-identical to an uninterrupted run.
"""

from lorm.training.presets import PRESETS, TrainConfig, get_preset
from lorm.training.train import read_progress, train

__all__ = ["PRESETS", "TrainConfig", "get_preset", "read_progress", "train"]
