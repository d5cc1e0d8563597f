"""lorm: Learn and Outperform the Reference Motion, on a simulated ROBOTIS Darwin-OP in MuJoCo.

The public Python API, named here and defined in :mod:`lorm.api`:

| name | what |
|---|---|
| :func:`lorm.make_env` | the Gymnasium env ``lorm/DarwinOP-v0`` |
| :func:`lorm.train` | PPO training into a run folder (``lorm train``) |
| :func:`lorm.load_policy` | a shipped or trained policy |
| :func:`lorm.evaluate` | one evaluation episode and its metrics (``lorm eval``) |
| :func:`lorm.export_policy` | a policy file from a run; ONNX for the robot (``lorm export``) |
| :class:`lorm.LormConfig` | every env setting (:mod:`lorm.envs.config`) |
| :class:`lorm.TrainConfig` | every training setting (:mod:`lorm.training.presets`) |
| :class:`lorm.TerrainConfig` | a terrain (:mod:`lorm.terrain`) |

They load on first use: ``import lorm`` imports neither MuJoCo nor torch.
"""

import importlib
import os
import sys
from typing import TYPE_CHECKING

__version__ = "0.1.0"

# MuJoCo picks its OpenGL backend when it is first imported. Headless Linux has no display for
# GLFW, so default to EGL (Mesa renders it on the CPU) unless the user chose a backend.
if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")

# name -> the module that defines it, imported on first use (PEP 562).
_API = {
    "Evaluation": "lorm.api", "evaluate": "lorm.api", "export_policy": "lorm.api",
    "load_policy": "lorm.api", "make_env": "lorm.api", "train": "lorm.api",
    "LormConfig": "lorm.envs.config", "TrainConfig": "lorm.training.presets",
    "TerrainConfig": "lorm.terrain",
}  # fmt: skip

__all__ = [  # the names of _API, and the version
    "Evaluation", "LormConfig", "TerrainConfig", "TrainConfig", "__version__", "evaluate",
    "export_policy", "load_policy", "make_env", "train",
]  # fmt: skip

if TYPE_CHECKING:  # for type checkers and the API reference; at run time, __getattr__ below
    from lorm.api import Evaluation, evaluate, export_policy, load_policy, make_env, train
    from lorm.envs.config import LormConfig
    from lorm.terrain import TerrainConfig
    from lorm.training.presets import TrainConfig


def __getattr__(name: str):
    if name not in _API:
        raise AttributeError(f"module 'lorm' has no attribute {name!r}")
    value = getattr(importlib.import_module(_API[name]), name)
    globals()[name] = value  # once: later lookups do not come here
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_API})
