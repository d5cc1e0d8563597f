"""Shared fixtures. MUJOCO_GL must be set before anything imports mujoco (lorm sets it too)."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402


@pytest.fixture(scope="session")
def tiny_policy(tmp_path_factory):
    """A policy trained for one PPO update: enough to exercise loading, eval and demo."""
    from lorm.envs.config import LormConfig
    from lorm.training import get_preset, train

    run = tmp_path_factory.mktemp("tiny")
    cfg = get_preset(
        "fast", total_steps=1024, num_envs=8, n_steps=128, batch_size=512, checkpoint_every=1024
    )
    return train(LormConfig(max_episode_steps=100), cfg, run, quiet=True)
