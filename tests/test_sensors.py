"""The robot observation's sensor model (lorm.sensors, lorm.envs.robot_obs): scales, signs, frames,
quantization, latency and calibration, each against numbers worked out by hand here, not by the
code under test."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lorm import sensors
from lorm.envs.config import LormConfig
from lorm.envs.core import LormBatch
from lorm.envs.robot_obs import ACTOR_DIM, CRITIC_DIM, tilt_matrix

TICK = 2 * math.pi / 4096  # 0.0015339808 rad, 0.088°


def test_encoder_ticks_by_hand():
    # 0 rad is the centre tick 2048; a quarter turn is 1024 ticks; the framework's
    # Angle2Value(deg) = deg * 11.378 + 2048 gives 3072 for 90°.
    assert sensors.angle_to_ticks(0.0) == 2048
    assert sensors.angle_to_ticks(math.pi / 2) == 3072
    assert sensors.angle_to_ticks(-math.pi / 2) == 1024
    # 0.0015 rad is 0.978 of a tick: rounds to one tick; 0.0007 rad rounds to none.
    assert sensors.angle_to_ticks(0.0015) == 2049
    assert sensors.angle_to_ticks(0.0007) == 2048
    assert sensors.angle_to_ticks(4.0) == 4095  # 2048 + 2608 clamps to the last tick
    assert sensors.angle_to_ticks(-4.0) == 0
    assert sensors.ticks_to_angle(3072) == pytest.approx(math.pi / 2, abs=1e-12)
    assert sensors.ticks_to_angle(2049) == pytest.approx(TICK, abs=1e-12)


def test_gyro_counts_by_hand():
    # 1600/512 = 3.125 °/s per count: 100 °/s is 32 counts above the centre 512.
    assert sensors.gyro_to_raw(np.radians([100.0, -100.0, 0.0])).tolist() == [544, 480, 512]
    assert sensors.raw_to_gyro(544) == pytest.approx(math.radians(100.0))
    assert sensors.gyro_to_raw(math.radians(1700.0)) == 1023  # saturates at about 1600 °/s
    assert sensors.gyro_to_raw(math.radians(-1700.0)) == 0


def test_accelerometer_counts_by_hand():
    # 4 g / 512 counts: 1 g = 128 counts; standing upright the specific force is +1 g along z.
    assert sensors.accel_to_raw([0.0, 0.0, 9.81]).tolist() == [512, 512, 640]
    assert sensors.accel_to_raw([-9.81, 0.0, 0.0]).tolist() == [384, 512, 512]
    assert sensors.raw_to_accel(640) == pytest.approx(9.81)
    assert sensors.accel_to_raw(5 * 9.81) == 1023  # ±4 g full scale


def test_observer_rates_heading_and_gravity_by_hand():
    obs = sensors.RobotObserver(1)
    still = np.array([[512, 512, 512]])
    up = np.array([[512, 512, 640]])
    ticks = np.full((1, 20), 2048)
    obs.reset([0], ticks, still, up)
    o = obs.observation()
    lay = sensors.ROBOT_OBS_LAYOUT
    assert o[0, lay["gravity"]].tolist() == [0.0, 0.0, 1.0]
    assert o[0, lay["heading"]][0] == 0.0
    # Ten ticks in one 32 ms step: 10 * 0.0015339808 / 0.032 = 0.479369 rad/s. The gyro turns at
    # 100 °/s = 1.745329 rad/s about z (up), no command: the heading grows by 1.745329 * 0.032 =
    # 0.0558505 rad.
    ticks2 = ticks.copy()
    ticks2[0, 4] += 10
    obs.update(ticks2, np.array([[512, 512, 544]]), up, np.zeros((1, 3)))
    o = obs.observation()
    assert o[0, lay["joint_vel"]][4] == pytest.approx(0.479369, abs=1e-6)
    assert o[0, lay["joint_pos"]][4] == pytest.approx(10 * TICK)
    assert o[0, lay["heading"]][0] == pytest.approx(0.0558505, abs=1e-7)
    # The same turn commanded (ω_z = 1.745329 rad/s): no heading error accumulates.
    obs.update(ticks2, np.array([[512, 512, 544]]), up, np.array([[0.0, 0.0, math.radians(100)]]))
    assert obs.observation()[0, lay["heading"]][0] == pytest.approx(0.0558505, abs=1e-7)
    # Gravity filter, no rotation, the accelerometer along +x: up = unit(0.9 (0, 0, 1) + 0.1 (1, 0,
    # 0)) = (0.1, 0, 0.9) / 0.905539 = (0.110432, 0, 0.993884).
    g = sensors.RobotObserver(1)
    g.reset([0], ticks, still, up)
    g.update(ticks, still, np.array([[640, 512, 512]]), np.zeros((1, 3)))
    assert g.observation()[0, lay["gravity"]] == pytest.approx([0.110432, 0.0, 0.993884], abs=1e-6)


def test_robot_obs_mirror_signs():
    x = np.arange(sensors.ROBOT_OBS_DIM, dtype=np.float64) + 1.0
    m = sensors.mirror_robot_obs(x)
    lay = sensors.ROBOT_OBS_LAYOUT
    g = x[lay["gyro"]]
    assert m[lay["gyro"]].tolist() == [-g[0], g[1], -g[2]]  # roll and yaw rates flip
    gr = x[lay["gravity"]]
    assert m[lay["gravity"]].tolist() == [gr[0], -gr[1], gr[2]]  # up's lateral part flips
    assert m[lay["heading"]][0] == -x[lay["heading"]][0]
    # Joints: ShoulderR (index 0) and ShoulderL (1) swap and negate (FACTS §1c).
    q = x[lay["joint_pos"]]
    assert m[lay["joint_pos"]][0] == -q[1] and m[lay["joint_pos"]][1] == -q[0]
    assert np.array_equal(sensors.mirror_robot_obs(m), x)


def test_tilt_matrix_by_hand():
    # Axis at angle 0 is x: a rotation by θ about x.
    t = 0.1
    c, s = math.cos(t), math.sin(t)
    assert tilt_matrix(0.0, t) == pytest.approx(np.array([[1, 0, 0], [0, c, -s], [0, s, c]]))


def _batch(**randomization) -> LormBatch:
    cfg = LormConfig(
        task="command", observation="robot", seed=0, command={"fixed": (0.0, 0.0, 0.0)},
        randomization=randomization,
    )  # fmt: skip
    return LormBatch(cfg, num_envs=1)


def test_reading_frames_and_signs_by_hand():
    b = _batch()
    b.reset(phases=np.array([0]))
    # Torso pitched nose-down by 0.1 rad (a rotation of +0.1 about y): the specific force at rest
    # in torso axes is R^T (0, 0, g) = (-g sin 0.1, 0, g cos 0.1) = (-0.979366, 0, 9.760991) m/s².
    b.qpos[0, 3:7] = [math.cos(0.05), 0.0, math.sin(0.05), 0.0]
    # Turning counter-clockwise (seen from above) at 1 rad/s: the gyro reads +1 rad/s about z.
    b.qvel[0, 3:6] = [0.0, 0.0, 1.0]
    r = b.sensing._reading(np.array([0]), at_rest=True)[0]
    assert r[20:23] == pytest.approx([0.0, 0.0, 1.0])
    assert r[23:26] == pytest.approx([-0.979366, 0.0, 9.760991], abs=1e-5)
    ticks, gyro, accel = b.sensing._raw(np.array([0]), r[None])
    # 1 rad/s / 0.0545415 rad/s per count = 18.33 -> 512 + 18; 9.761 / 0.0766406 = 127.36 -> 639.
    assert gyro[0].tolist() == [512, 512, 530]
    assert accel[0].tolist() == [499, 512, 639]


def test_walking_in_place_reads_one_g_up_over_a_cycle():
    # Over whole gait cycles the torso does not accelerate on average: the accelerometer's mean
    # is 1 g up (9.81 m/s²), give or take the robot's lean. A single substep's sensor sample
    # would read about 1.6 g (the contacts chatter every other 4 ms substep); the step mean does not.
    b = _batch()
    b.reset(phases=np.array([0]))
    readings = []
    for _ in range(54):
        b.step(np.zeros((1, 12)))
        readings.append(sensors.raw_to_accel(b.sensing.last_accel[0]))
    mean = np.mean(readings[18:], axis=0)
    assert np.linalg.norm(mean) == pytest.approx(9.81, abs=0.5)
    # The gravity estimate agrees with the torso's true tilt: up = (-sin pitch, sin roll cos
    # pitch, cos roll cos pitch) for small angles, within a few degrees.
    roll, pitch = b.state[0, 3], b.state[0, 4]
    expected = [-np.sin(pitch), np.sin(roll) * np.cos(pitch), np.cos(roll) * np.cos(pitch)]
    assert b.sensing.observer.up[0] == pytest.approx(expected, abs=0.06)


def test_observation_latency_of_one_step_reads_the_previous_step():
    b = _batch(obs_latency=(1.0, 1.0), mass_scale=(1.0, 1.0))
    b.reset(phases=np.array([0]))
    b.step(np.zeros((1, 12)))
    q1 = b.qpos[0, b.index.joint_qpos].copy()
    b.step(np.zeros((1, 12)))
    # 32 ms late: after step 2 the encoders show the angles at the end of step 1.
    expected = np.rint(q1 / TICK) + 2048
    assert b.sensing.last_ticks[0].tolist() == expected.astype(int).tolist()
    fresh = _batch()
    fresh.reset(phases=np.array([0]))
    fresh.step(np.zeros((1, 12)))
    fresh.step(np.zeros((1, 12)))
    q2 = fresh.qpos[0, fresh.index.joint_qpos]
    assert fresh.sensing.last_ticks[0].tolist() == (np.rint(q2 / TICK) + 2048).astype(int).tolist()


def test_joint_offsets_shift_the_encoder_and_the_servo():
    b = _batch(joint_offset=0.05)
    b.reset(phases=np.array([0]))
    off = b.sensing.joint_offset[0].copy()
    assert np.all(np.abs(off) <= 0.05) and np.any(np.abs(off) > 0.01)
    q = b.qpos[0, b.index.joint_qpos]
    assert (
        b.sensing.last_ticks[0].tolist() == (np.rint((q + off) / TICK) + 2048).astype(int).tolist()
    )
    targets = b.joint_targets(np.zeros((1, 12)), noise=False)
    b.step(np.zeros((1, 12)))
    # A miscalibrated servo holds its goal minus its offset.
    assert b.ctrl[0] == pytest.approx(targets[0] - off)


def test_actor_and_critic_layout():
    b = _batch()
    obs = b.reset(phases=np.array([0]))
    assert obs.shape == (1, ACTOR_DIM + CRITIC_DIM) == (1, 100 + 77)
    s = b.obs_structure
    # The actor's command entries are the command; the critic's true velocity is its last three.
    assert obs[0, s["command"]].tolist() == [0.0, 0.0, 0.0]
    assert obs[0, s["phase"]][0] == 0.0
    # The actor's encoder angles are the critic's joint angles, quantized to a tick.
    critic_joints = obs[0, s["critic"]][15:35]
    assert np.max(np.abs(obs[0, s["sensors"]][:20] - critic_joints)) <= TICK / 2 + 1e-6


def test_mean_rate_by_hand():
    from lorm.envs.robot_obs import _mean_rate

    # A turn of 0.032 rad about z in one 32 ms step is 1 rad/s about z; about x, 0.5 rad/s.
    q0 = np.array([[1.0, 0.0, 0.0, 0.0]])
    q1 = np.array([[math.cos(0.016), 0.0, 0.0, math.sin(0.016)]])
    assert _mean_rate(q0, q1, 0.032)[0] == pytest.approx([0.0, 0.0, 1.0])
    q2 = np.array([[math.cos(0.008), math.sin(0.008), 0.0, 0.0]])
    assert _mean_rate(q0, q2, 0.032)[0] == pytest.approx([0.5, 0.0, 0.0])
    # Body axes: from a start yawed by 90°, a further turn about the body's x is still about x.
    qa = np.array([[math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)]])
    qb = np.array([[math.cos(math.pi / 4) * math.cos(0.008), math.cos(math.pi / 4) * math.sin(0.008),
                    math.sin(math.pi / 4) * math.sin(0.008), math.sin(math.pi / 4) * math.cos(0.008)]])  # fmt: skip
    assert _mean_rate(qa, qb, 0.032)[0] == pytest.approx([0.5, 0.0, 0.0], abs=1e-9)


def test_previous_action_is_observed_in_the_body_frame_and_mirrored_with_the_phase():
    b = _batch()
    b.reset(phases=np.array([0]))
    a = np.zeros((1, 12))
    a[0, 0] = 0.4  # ShoulderR's output: a bias of 0.4 x action_scale 0.5 = 0.2 rad
    obs = b.step(a)[0]
    lay = sensors.ROBOT_OBS_LAYOUT
    prev = obs[0, b.obs_structure["sensors"]][lay["prev_action"]]
    assert prev[0] == pytest.approx(0.4) and np.count_nonzero(prev) == 1
    # At phase 9 the policy acts in the mirrored frame (Fig. 6): its ShoulderR output is the
    # body's ShoulderL, negated (FACTS §1c: q_L' = -q_R) -> the body-frame bias is -0.4 on
    # ShoulderL; at phase 10, still mirrored, the observation shows it mirrored back: +0.4 on
    # ShoulderR.
    b2 = _batch()
    b2.reset(phases=np.array([9]))
    b2.step(a)
    assert b2.sensing.observer.prev_action[0, :2] == pytest.approx([0.0, -0.4])
    obs2 = b2.observe(np.array([0]))
    prev2 = obs2[0, b2.obs_structure["sensors"]][lay["prev_action"]]
    assert prev2[:2] == pytest.approx([0.4, 0.0])


def test_the_speed_loops_velocity_is_forward_in_the_heading_frame():
    # The paper walk's speed loop reads the cycle-mean velocity (command.observe_velocity). A
    # torso that moves 1 cm along its heading in one step moves at 0.01 / 0.032 = 0.3125 m/s
    # forward; facing +y (yaw 90°), that is a move along world +y.
    cfg = LormConfig(task="command", seed=0, command={"fixed": (0.3, 0.0, 0.0),
                                                      "observe_velocity": True})  # fmt: skip
    b = LormBatch(cfg, num_envs=1)
    b.reset(phases=np.array([0]))
    yaw = math.pi / 2
    b.state[0, 5] = yaw  # the robot's heading (heading_cmd is 0)
    b._start_history(np.array([0]))
    prev = b.qpos[:, 0:2].copy()
    b.qpos[0, 1] += 0.01
    b.steps[:] = 1
    forward = b._measure_velocity(prev, np.array([True]))
    assert forward[0] == pytest.approx(0.01)
    assert b.body_vel[0, 0] == pytest.approx(0.3125)
    assert b.cycle_vx[0] == pytest.approx(0.3125)  # the window is one step long here
    assert b.body_vel[0, 1] == pytest.approx(0.0, abs=1e-12)  # no sideways part


def test_a_history_of_two_steps_by_hand():
    """RobotObserver(history=2): encoder ticks 2048 + 10·t on joint 0 at step t, the action set
    after step t = t / 10 on output 0. The observation's blocks of 61 are steps t, t-1, t-2; the
    reset fills them with the first; each past block carries the action its step took; the
    mirror reflects every block alike (the gyro's x flips in each)."""
    from lorm.sensors import RobotObserver, mirror_robot_obs

    obs = RobotObserver(1, history=2)
    tick = 2 * np.pi / 4096
    gyro = np.array([[600, 512, 512]])  # +88 counts about x: 88 × 3.125 °/s
    accel = np.array([[512, 512, 640]])

    def ticks(t):
        out = np.full((1, 20), 2048)
        out[0, 0] += 10 * t
        return out

    obs.reset([0], ticks(0), gyro, accel)
    o = obs.observation()
    assert o.shape == (1, 183)
    assert o[0, 0] == o[0, 61] == o[0, 122] == 0.0
    obs.set_action([0], np.r_[0.0, np.zeros(11)])
    for t in (1, 2):
        obs.update(ticks(t), gyro, accel, np.zeros((1, 3)))
        obs.set_action([0], np.r_[t / 10, np.zeros(11)])
    o = obs.observation()[0]
    assert o[0] == pytest.approx(20 * tick) and o[61] == pytest.approx(10 * tick)
    assert o[122] == 0.0
    assert o[20] == pytest.approx(10 * tick / 0.032)  # joint 0's rate now
    assert o[61 + 20] == pytest.approx(10 * tick / 0.032) and o[122 + 20] == 0.0
    # prev_action (49-60): now the action of step 2; step 1's block: its own, 0.1; step 0's: 0
    assert o[49] == pytest.approx(0.2) and o[61 + 49] == pytest.approx(0.1) and o[122 + 49] == 0.0
    rate = np.radians(88 * 3.125)
    m = mirror_robot_obs(obs.observation())[0]
    for k in (0, 61, 122):
        assert o[k + 40] == pytest.approx(rate) and m[k + 40] == pytest.approx(-rate)
