"""Offscreen MuJoCo rendering of recorded ``qpos`` to MP4 / PNG (the paper's walking sequences,
Figs. 15-19).

Rendering backend: MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` **when ``mujoco`` is first
imported**. This module does ``os.environ.setdefault("MUJOCO_GL", "egl")`` before importing mujoco,
which only takes effect if nothing imported mujoco earlier in the process; for scripts, set it in
the shell (``MUJOCO_GL=egl python ...``) or at the very top of the entry point. EGL works headless:
on a GPU machine it uses the NVIDIA driver, on a CPU-only machine Mesa's software EGL (Debian/Ubuntu
packages ``libegl1 libgl1 libgles2 libegl-mesa0``). ``MUJOCO_GL=osmesa`` (``libosmesa6``) is the
slower fallback. :func:`check_rendering` raises a ``RuntimeError`` naming the fix if none works.

Each frame: copy the row into ``MjData.qpos``, ``mj_forward``, then render from a tracking camera
(``mjCAMERA_TRACKING`` on ``track_body``: the look-at point follows that body, while distance,
azimuth and elevation stay fixed). MP4s are H.264 (``libx264``, ``yuv420p``) written with
imageio-ffmpeg; every file is written to a temp file in the same directory then ``os.replace``-d.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # must precede the first `import mujoco` (see above)

import copy  # noqa: E402
import math  # noqa: E402
from collections.abc import Iterator  # noqa: E402
from pathlib import Path  # noqa: E402

import imageio.v2 as imageio  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from lorm.utils import atomic_output  # noqa: E402

MAX_VIDEO_FPS = 30.0
DEFAULT_CAMERA = {"distance": 1.2, "azimuth": 120.0, "elevation": -15.0}

_FIX_HINT = (
    "Set MUJOCO_GL=egl before mujoco is first imported (e.g. `MUJOCO_GL=egl python ...`); on a "
    "headless Debian/Ubuntu machine EGL needs `apt-get install -y libegl1 libgl1 libgles2 "
    "libegl-mesa0` (Mesa software rendering when there is no GPU). Alternatively MUJOCO_GL=osmesa "
    "with `apt-get install -y libosmesa6`."
)


def gl_backend() -> str:
    """The OpenGL backend mujoco actually loaded at import: ``"egl"``, ``"osmesa"``, ``"glfw"``...

    It can differ from ``os.environ["MUJOCO_GL"]`` when mujoco was imported before that was set.
    """
    context = getattr(mujoco, "GLContext", None)
    return "none" if context is None else context.__module__.rsplit(".", 1)[-1]


def _unavailable(what: str, exc: BaseException) -> RuntimeError:
    env = os.environ.get("MUJOCO_GL")
    loaded = gl_backend()
    msg = f"MuJoCo offscreen rendering {what} (MUJOCO_GL={env!r}, backend loaded: {loaded!r}): "
    msg += f"{type(exc).__name__}: {exc}. "
    if env is not None and loaded != env.lower().strip():
        msg += (
            f"mujoco was imported before MUJOCO_GL={env!r} was set, so it loaded {loaded!r}; set "
            "MUJOCO_GL in the shell or before the first `import mujoco`. "
        )
    return RuntimeError(msg + _FIX_HINT)


def _make_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """A ``mujoco.Renderer``; the model's offscreen buffer is enlarged (on a copy) if needed."""
    if width <= 0 or height <= 0:
        raise ValueError(f"width and height must be positive pixels, got {width}x{height}")
    if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
        model = _copy_model(model)
        model.vis.global_.offwidth = max(width, model.vis.global_.offwidth)
        model.vis.global_.offheight = max(height, model.vis.global_.offheight)
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # mujoco raises various errors when no GL context can be made
        raise _unavailable("is unavailable", exc) from exc


def _copy_model(model: mujoco.MjModel) -> mujoco.MjModel:
    return copy.deepcopy(model)


def check_rendering() -> None:
    """Raise ``RuntimeError`` (naming MUJOCO_GL and the fix) if offscreen rendering fails.

    Renders one 16x16 frame of an empty scene.
    """
    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
    renderer = _make_renderer(model, 16, 16)
    try:
        renderer.update_scene(mujoco.MjData(model))
        renderer.render()
    except Exception as exc:
        raise _unavailable("failed", exc) from exc
    finally:
        renderer.close()


def make_camera(
    model: mujoco.MjModel,
    track_body: str | None = "torso",
    distance: float = DEFAULT_CAMERA["distance"],
    azimuth: float = DEFAULT_CAMERA["azimuth"],
    elevation: float = DEFAULT_CAMERA["elevation"],
) -> mujoco.MjvCamera:
    """A camera tracking body ``track_body`` (distance m, azimuth/elevation deg).

    With ``track_body=None`` a free camera looks at the model's centre (``model.stat.center``).
    Raises ``ValueError`` listing the bodies if ``track_body`` is not in the model.
    """
    cam = mujoco.MjvCamera()
    cam.distance, cam.azimuth, cam.elevation = float(distance), float(azimuth), float(elevation)
    if track_body is None:
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = model.stat.center
        return cam
    body_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, track_body)
    if body_id < 0:
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, i) for i in range(model.nbody)]
        raise ValueError(f"track_body {track_body!r} is not a body of the model; bodies: {names}")
    cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    cam.trackbodyid = body_id
    return cam


def _as_qpos_rows(model: mujoco.MjModel, qpos: np.ndarray) -> np.ndarray:
    q = np.asarray(qpos, dtype=np.float64)
    if q.ndim == 1:
        q = q[None]
    if q.ndim != 2 or q.shape[1] != model.nq or q.shape[0] == 0:
        raise ValueError(f"qpos must have shape (n>=1, nq={model.nq}), got {np.shape(qpos)}")
    return q


def render_frames(
    model: mujoco.MjModel,
    qpos: np.ndarray,
    width: int = 640,
    height: int = 480,
    track_body: str | None = "torso",
    shadows: bool = False,
    **camera_kwargs: float,
) -> Iterator[np.ndarray]:
    """Yield one (height, width, 3) uint8 RGB image per row of ``qpos`` (n, nq).

    Shadows and reflections triple the cost of a frame on a CPU renderer (126 vs 42 ms at 640x480,
    Mesa llvmpipe), so they are off unless asked for.
    """
    rows = _as_qpos_rows(model, qpos)
    cam = make_camera(model, track_body, **camera_kwargs)
    data = mujoco.MjData(model)
    renderer = _make_renderer(model, width, height)
    try:
        for q in rows:
            data.qpos[:] = q
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=cam)
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = shadows
            yield renderer.render()
    finally:
        renderer.close()


def frame_stride(fps: float, max_fps: float = MAX_VIDEO_FPS) -> int:
    """Render every ``stride``-th row so the video runs at about ``max_fps`` or less.

    ``stride = max(1, round(fps / max_fps))``; e.g. 31.25 fps (control_dt 0.032 s) -> 1,
    100 fps -> 3 (33.3 fps), 500 fps -> 17 (29.4 fps).
    """
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a positive number of frames per second, got {fps}")
    return max(1, int(round(fps / max_fps)))


def write_video(
    model: mujoco.MjModel,
    qpos: np.ndarray,
    out: str | os.PathLike,
    fps: float,
    width: int = 640,
    height: int = 480,
    track_body: str | None = "torso",
    max_fps: float = MAX_VIDEO_FPS,
    **camera_kwargs: float,
) -> Path:
    """Render ``qpos`` (n, nq), one row per recorded step at ``fps`` (1 / control_dt), to MP4.

    Rows are subsampled by :func:`frame_stride` to at most about ``max_fps``; the video's frame
    rate is ``fps / stride`` so it plays in real time. Writes H.264 (libx264, yuv420p) atomically
    and returns ``out``. ``camera_kwargs``: ``distance`` (m), ``azimuth``, ``elevation`` (deg).

    Raises:
        RuntimeError: if offscreen rendering is unavailable (message names MUJOCO_GL and the fix).
        ValueError: on a bad ``qpos`` shape, ``fps`` or ``track_body``.
    """
    out = Path(out)
    rows = _as_qpos_rows(model, qpos)
    stride = frame_stride(fps, max_fps)
    with atomic_output(out, suffix=".mp4") as tmp:
        writer = imageio.get_writer(
            tmp,
            format="FFMPEG",
            mode="I",
            fps=fps / stride,
            codec="libx264",
            pixelformat="yuv420p",
            macro_block_size=2,
            ffmpeg_log_level="error",
        )
        try:
            for frame in render_frames(
                model, rows[::stride], width, height, track_body, **camera_kwargs
            ):
                writer.append_data(frame)
        finally:
            writer.close()
    return out


def render_still(
    model: mujoco.MjModel,
    qpos: np.ndarray,
    out_png: str | os.PathLike,
    width: int = 640,
    height: int = 480,
    track_body: str | None = "torso",
    **camera_kwargs: float,
) -> Path:
    """Render one pose ``qpos`` (nq,) to a PNG, atomically; returns the path."""
    out_png = Path(out_png)
    q = np.asarray(qpos, dtype=np.float64)
    if q.ndim != 1:
        raise ValueError(f"render_still takes one pose of shape (nq={model.nq},), got {q.shape}")
    (frame,) = list(
        render_frames(model, q, width, height, track_body, shadows=True, **camera_kwargs)
    )
    with atomic_output(out_png, suffix=".png") as tmp:
        imageio.imwrite(tmp, frame, format="png")
    return out_png
