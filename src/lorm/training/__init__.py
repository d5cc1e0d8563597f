"""PPO training of LORM policies with Stable-Baselines3 (paper "Proximal policy gradient", Table 1).

:func:`train` writes a run folder that holds everything needed to continue or reproduce the run;
its format (config.json, checkpoints/N/, latest.json, tb/, progress.csv, policy.zip + .json) is
documented in :mod:`lorm.run_folder`, the one module that names its files.

``--resume`` continues from ``latest.json``; a run killed at any moment (even by kill -9) loses at
most one checkpoint interval (plus the rollout in progress), never leaves a half-written checkpoint
in use, and ends bit-identical to an uninterrupted run.
"""

from lorm.run_folder import read_progress
from lorm.training.presets import PRESETS, TrainConfig, get_preset
from lorm.training.train import train

__all__ = ["PRESETS", "TrainConfig", "get_preset", "read_progress", "train"]
