"""The traditional walking engine walked open loop and recorded like a policy's episode: the
reference gait's row of every evaluation (``lorm reference eval``, ``lorm demo``, the benches).
Here, not in :mod:`lorm.reference`, so that the reference does not depend on the evaluation."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from lorm.evaluation.rollout import Rollout
from lorm.evaluation.runner import RolloutRecorder
from lorm.gait import GaitParams
from lorm.reference.record import EngineWalker
from lorm.terrain import TerrainConfig


def evaluate_engine(
    terrain: TerrainConfig | None = None,
    steps: int = 1440,
    servo: str = "webots",
    params: GaitParams | None = None,
    heading_feedback: bool = False,
    progress: Callable[[int], None] | None = None,
) -> Rollout:
    """Walk the engine open loop for ``steps`` control steps (stopping at a fall) and record it."""
    walker = EngineWalker(terrain, servo, params, heading_feedback)
    rec = RolloutRecorder(walker.index.joint_qpos)
    rec.record(walker.data.qpos, walker.data.qvel, np.zeros(3))
    fall_step = None
    for k in range(1, steps + 1):
        walker.step()
        rec.record(walker.data.qpos, walker.data.qvel, np.zeros(3))
        if progress is not None:
            progress(k)
        if walker.fallen():
            fall_step = k
            break
    return rec.rollout(
        terrain=(terrain or TerrainConfig()).name, seed=None, target_speed_mps=None,
        fall_step=fall_step, policy="reference",
    )  # fmt: skip
