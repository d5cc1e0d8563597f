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


@pytest.fixture(scope="session")
def assert_same_recording():
    """Compare a recording made now (reference cycle, command grid) with the shipped one, array by
    array. The one tolerance for that: bit for bit on the processor that recorded the file, but
    another kind of processor (AMD EPYC against Intel Xeon, measured) differs by up to 5e-11 in
    MuJoCo's floating-point paths, so 1e-9 absolute (and 1e-7 relative) is allowed."""
    import numpy as np

    def check(new, shipped, names):
        for name in names:
            np.testing.assert_allclose(
                getattr(new, name), getattr(shipped, name), rtol=1e-7, atol=1e-9, err_msg=name
            )

    return check
