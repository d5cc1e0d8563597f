"""The 35-D robot state's layout (paper Table 2) is one table, and the docstring shows that table."""

from __future__ import annotations

import numpy as np

import lorm.robot.state as state_mod
from lorm.robot.constants import NUM_JOINTS
from lorm.robot.state import STATE_DIM, STATE_LAYOUT, STATE_PARTS, quat_to_euler, robot_state


def _docstring_table() -> list[tuple[str, int]]:
    rows = []
    for line in state_mod.__doc__.splitlines():
        words = line.split()
        if len(words) >= 2 and words[0] in STATE_LAYOUT and words[1].isdigit():
            rows.append((words[0], int(words[1])))
    return rows


def test_layout_is_the_parts_table_and_the_docstring_agrees():
    assert _docstring_table() == list(STATE_PARTS)
    assert STATE_DIM == 15 + NUM_JOINTS == 35
    assert list(STATE_LAYOUT) == [name for name, _ in STATE_PARTS]
    stops = [s.stop for s in STATE_LAYOUT.values()]
    starts = [s.start for s in STATE_LAYOUT.values()]
    assert starts == [0] + stops[:-1] and stops[-1] == STATE_DIM
    assert [s.stop - s.start for s in STATE_LAYOUT.values()] == [d for _, d in STATE_PARTS]


def test_robot_state_fills_each_part_from_its_source():
    rng = np.random.default_rng(3)
    n, nq = 4, 7 + NUM_JOINTS
    qpos = rng.normal(size=(n, nq))
    qpos[:, 3:7] /= np.linalg.norm(qpos[:, 3:7], axis=1, keepdims=True)
    qvel = rng.normal(size=(n, nq - 1))
    joint_qpos = np.arange(7, nq)[::-1].copy()
    ankles = rng.normal(size=(n, 2, 3))
    com = rng.normal(size=(n, 3))
    ground = rng.normal(size=n)
    s = robot_state(qpos, qvel, joint_qpos, ankles, com, ground)
    assert s.shape == (n, STATE_DIM) and s.dtype == np.float64 and s.flags.c_contiguous
    np.testing.assert_array_equal(s[:, STATE_LAYOUT["euler"]], quat_to_euler(qpos[:, 3:7]))
    np.testing.assert_array_equal(s[:, STATE_LAYOUT["ang_vel"]], qvel[:, 3:6])
    np.testing.assert_array_equal(s[:, STATE_LAYOUT["joint_pos"]], qpos[:, joint_qpos])
    base_z = s[:, STATE_LAYOUT["base_pos"]][:, 2]
    np.testing.assert_array_equal(base_z, qpos[:, 2] - ground)
