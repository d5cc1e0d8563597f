"""lorm: Learn and Outperform the Reference Motion, on a simulated ROBOTIS Darwin-OP in MuJoCo."""

import os
import sys

__version__ = "0.1.0"

# MuJoCo picks its OpenGL backend when it is first imported. Headless Linux has no display for
# GLFW, so default to EGL (Mesa renders it on the CPU) unless the user chose a backend.
if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")
