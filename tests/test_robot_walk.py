"""A walk on robot observations: the asymmetric policy, the controller from raw readings, the
export, resume and config checks (lorm.envs.robot_obs, lorm.training.asymmetric,
lorm.controller.Controller.step_raw)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lorm.envs.config import LormConfig
from lorm.envs.core import LormBatch

ROBOT_RANDOMIZATION = {
    "obs_noise": 1.0, "obs_latency": (0.0, 1.0), "joint_offset": 0.05, "imu_tilt": (0.0, 0.035),
    "latency_max": 1.0, "mass_scale": (0.9, 1.1),
}  # fmt: skip


def _tiny_robot_walk(run, **env_changes):
    """A walk on robot observations trained for one PPO update (enough for the plumbing)."""
    from lorm.policies import load_policy
    from lorm.training import get_preset, train

    cfg = get_preset(
        "fast", total_steps=1024, num_envs=8, n_steps=128, batch_size=512, checkpoint_every=1024
    )
    env = LormConfig(task="command", observation="robot", max_episode_steps=200,
                     randomization=ROBOT_RANDOMIZATION, **env_changes)  # fmt: skip
    return load_policy(str(train(env, cfg, run, quiet=True)))


@pytest.fixture(scope="module")
def robot_policy(tmp_path_factory):
    return _tiny_robot_walk(tmp_path_factory.mktemp("robot-walk"))


@pytest.fixture(scope="module")
def history_policy(tmp_path_factory):
    """The same with two past steps of the sensors in the actor's input (sensor_history 2)."""
    return _tiny_robot_walk(tmp_path_factory.mktemp("robot-walk-history"), sensor_history=2)


def test_actor_reads_the_robots_part_only(robot_policy):
    import torch

    from lorm.training.asymmetric import AsymmetricActorCriticPolicy

    sb3 = robot_policy.model.policy
    assert isinstance(sb3, AsymmetricActorCriticPolicy) and sb3.actor_dim == 100
    sim = LormBatch(dataclasses.replace(robot_policy.env_config, seed=0), num_envs=4)
    obs = sim.reset()
    other = obs.copy()
    other[:, 100:] += 5.0  # a different privileged state
    a1, a2 = robot_policy(obs), robot_policy(other)
    np.testing.assert_array_equal(a1, a2)
    with torch.no_grad():
        v1 = sb3.predict_values(sb3.obs_to_tensor(robot_policy.normalise(obs))[0])
        v2 = sb3.predict_values(sb3.obs_to_tensor(robot_policy.normalise(other))[0])
    assert not torch.allclose(v1, v2)  # the critic sees it
    changed = obs.copy()
    changed[:, 5] += 0.5  # one encoder angle
    assert not np.array_equal(robot_policy(changed), a1)


def _run_side_by_side(policy, controller, steps=150, seed=0):
    """The env and the controller on the env's raw readings, step for step: the largest
    |targets| difference [rad] and |actor observation| difference."""
    # Commands that change every five steps (the heading integrates the previous step's turn).
    schedule = tuple((0.16 * k, (0.2, 0.3, 0.0, -0.1)[k % 4], (0.0, 0.05)[k % 2],
                      (0.0, 0.3, -0.2)[k % 3]) for k in range(40))  # fmt: skip
    cfg = dataclasses.replace(
        policy.env_config, seed=seed, action_noise_std=0.0,
        command=dataclasses.replace(policy.env_config.command, fixed=None, schedule=schedule),
        randomization=dataclasses.replace(policy.env_config.randomization, ramp_steps=0),
    )  # fmt: skip
    sim = LormBatch(cfg, num_envs=1)
    obs = sim.reset(phases=np.array([0]))
    controller.reset(0)
    worst_t = worst_o = 0.0
    for k in range(steps):
        s = sim.sensing
        targets = controller.step_raw(s.last_ticks[0], s.last_gyro[0], s.last_accel[0],
                                      sim.command[0])  # fmt: skip
        action = np.asarray(policy(obs)).reshape(1, -1)
        expected = sim.joint_targets(action, noise=False)[0]
        worst_t = max(worst_t, float(np.abs(expected - targets).max()))
        actor = controller.last_observation
        assert len(actor) == sim.obs_structure["actor"].stop
        worst_o = max(worst_o, float(np.abs(actor - obs[0, : len(actor)]).max()))
        obs, _, term, trunc, _ = sim.step(action)
        ran = k + 1
        if term[0] or trunc[0]:
            break
    assert ran >= 20, f"the episode ended after {ran} steps: too short to compare"
    return worst_t, worst_o


@pytest.mark.parametrize("name", ["robot_policy", "history_policy"])
def test_controller_from_raw_readings_gives_the_envs_targets(name, request):
    from lorm.export_onnx import controller_for

    robot_policy = request.getfixturevalue(name)
    controller = controller_for(robot_policy.path)
    assert controller.observation == "robot"
    worst_t, worst_o = _run_side_by_side(robot_policy, controller)
    # The same float32 actor input (up to the float32 rounding of each entry) and the same
    # targets: the controller and the simulation run one implementation of the observation.
    assert worst_o <= 1e-5
    assert worst_t <= 1e-6


@pytest.mark.parametrize("name, size", [("robot_policy", 100), ("history_policy", 100 + 2 * 61)])
def test_onnx_export_of_a_robot_walk_keeps_the_actor_alone(name, size, request, tmp_path):
    from lorm.controller import Controller
    from lorm.export_onnx import export_onnx

    robot_policy = request.getfixturevalue(name)
    meta = export_onnx(robot_policy, tmp_path / "walk.onnx")
    assert meta["observation"]["kind"] == "robot"
    assert meta["observation"]["size"] == size
    assert "critic" not in meta["observation"]["structure"]
    assert len(meta["observation"]["normalisation"]["mean"]) == size
    assert meta["observation"]["sensors"]["scales"]["ticks_per_rev"] == 4096
    for backend in ("onnxruntime", "numpy"):
        controller = Controller(tmp_path / "walk.onnx", backend=backend)
        worst_t, _ = _run_side_by_side(robot_policy, controller, steps=60)
        assert worst_t <= 1e-5, backend  # the export's float32 graph, per step


def test_step_raw_refuses_a_policy_on_the_papers_state():
    from lorm.export_onnx import controller_for

    controller = controller_for("fast-plain")
    assert controller.observation == "paper"
    with pytest.raises(ValueError, match="observation 'robot'"):
        controller.step_raw(np.full(20, 2048), [512] * 3, [512, 512, 640], (0.3, 0, 0))


@pytest.mark.parametrize("history", [0, 2])
def test_resume_restores_the_sensors_bit_for_bit(history):
    cfg = LormConfig(task="command", observation="robot", seed=1, randomization=ROBOT_RANDOMIZATION,
                     sensor_history=history)  # fmt: skip
    a = LormBatch(cfg, num_envs=2)
    a.reset()
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.3, 0.3, (10, 2, 12))
    for k in range(5):
        a.step(actions[k])
    state = a.get_state()
    first = [a.step(actions[k])[0] for k in range(5, 10)]
    b = LormBatch(cfg, num_envs=2)
    b.reset()
    b.set_state(state)
    second = [b.step(actions[k])[0] for k in range(5, 10)]
    for x, y in zip(first, second, strict=True):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"task": "fast"}, "observation 'robot' needs task command"),
        ({"command": {"observe_velocity": True}}, "cannot observe the true velocity"),
        ({"observation": "camera"}, "observation must be one of paper, robot"),
        ({"randomization": {"joint_offset": 0.5}}, "joint_offset must be in"),
        ({"randomization": {"obs_latency": (0.0, 2.0)}}, "obs_latency must be"),
        ({"sensor_history": 9}, r"sensor_history must be an integer in 0\.\.8"),
        ({"sensor_history": 1.5}, r"sensor_history must be an integer"),
        (
            {"observation": "paper", "sensor_history": 2},
            "sensor_history 2 needs observation 'robot'",
        ),
    ],
)
def test_config_refuses_what_a_robot_cannot_measure(changes, message):
    base = {"task": "command", "observation": "robot"}
    with pytest.raises(ValueError, match=message):
        LormConfig(**{**base, **changes})


def test_the_history_holds_the_past_steps_sensors_newest_first():
    """sensor_history 2 in the env: the actor's input is this step's 61 sensor numbers, then the
    previous step's, then the one before; the history does not change the physics or this
    step's numbers (the same episode without it), and each past block is the sensors of that
    step with the action it took (lorm.sensors.RobotObserver)."""
    base = LormConfig(
        task="command",
        observation="robot",
        seed=3,
        symmetry="none",  # no mirrored phases: each past block is that step's as it was seen
        randomization=ROBOT_RANDOMIZATION,
    )
    long = dataclasses.replace(base, sensor_history=2)
    a, b = LormBatch(base, num_envs=2), LormBatch(long, num_envs=2)
    assert b.obs_structure["actor"] == slice(0, 100 + 2 * 61)
    assert b.obs_structure["command"] == slice(183 + 36, 183 + 39)
    oa, ob = a.reset(), b.reset()
    np.testing.assert_array_equal(ob[:, 61:122], ob[:, :61])  # a new episode: filled with it
    np.testing.assert_array_equal(ob[:, 122:183], ob[:, :61])
    rng = np.random.default_rng(0)
    seen = [oa]
    for _ in range(4):
        action = rng.uniform(-0.3, 0.3, (2, 12))
        oa, _, ta, _, _ = a.step(action)
        ob, _, tb, _, _ = b.step(action)
        assert not ta.any() and not tb.any()
        seen.append(oa)
        np.testing.assert_array_equal(a.qpos, b.qpos)
        np.testing.assert_array_equal(ob[:, :61], oa[:, :61])
        np.testing.assert_array_equal(ob[:, 183:], oa[:, 61:])  # reference, command, critic
    pa = slice(49, 61)  # prev_action in the 61
    for j, block in ((1, slice(61, 122)), (2, slice(122, 183))):
        past, after = seen[-1 - j], seen[-j]  # the step's observation and the next one's
        np.testing.assert_array_equal(ob[:, block][:, :49], past[:, :49])
        np.testing.assert_array_equal(ob[:, block][:, pa], after[:, pa])  # the action it took
