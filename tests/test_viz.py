"""Plots (paper Figs. 5, 13, 14, 20-22) write non-empty PNGs; the video writer renders MP4 / PNG."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports mujoco (see lorm.viz.video)

import math  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from lorm.evaluation import Rollout  # noqa: E402
from lorm.robot.constants import (  # noqa: E402
    CONTROL_DT,
    JOINT_INDEX,
    JOINT_NAMES,
    NUM_JOINTS,
    NUM_PHASES,
)
from lorm.viz import (  # noqa: E402
    plot_ankles,
    plot_push_response,
    plot_reference_cycle,
    plot_step_responses,
    push_windows,
    write_all_plots,
)

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def walking_rollout(steps: int = 200, pushes: bool = True, nq: int = 7 + NUM_JOINTS) -> Rollout:
    """A synthetic 0.3 m/s walk with swaying torso, swinging ankles and an 8-step push every 100."""
    n = steps + 1
    t = np.arange(n) * CONTROL_DT
    phase = 2 * np.pi * np.arange(n) / NUM_PHASES
    pos = np.column_stack([0.3 * t, 0.01 * np.sin(phase / 2), 0.3 + 0.005 * np.cos(phase)])
    euler = np.column_stack(
        [0.05 * np.sin(phase), 0.03 * np.cos(phase), 0.1 * np.sin(t / t[-1] * np.pi)]
    )
    joints = np.zeros((n, NUM_JOINTS))
    joints[:, JOINT_INDEX["AnkleR"]] = 0.5 + 0.2 * np.sin(phase)
    joints[:, JOINT_INDEX["AnkleL"]] = -0.5 + 0.2 * np.sin(phase)
    push = np.zeros((n, 3))
    if pushes:
        for k in range(50, n, 100):
            push[k : k + 8] = [10.0, 0.0, 0.0]
    qpos = np.zeros((n, nq))
    qpos[:, :3] = pos
    qpos[:, 3] = 1.0
    return Rollout(
        base_pos=pos,
        euler=euler,
        base_lin_vel=np.gradient(pos, CONTROL_DT, axis=0),
        base_ang_vel=np.gradient(euler, CONTROL_DT, axis=0),
        joint_pos=joints,
        qpos=qpos,
        push_force=push,
        control_dt=CONTROL_DT,
        terrain="plain",
        seed=3,
        target_speed_mps=0.313,
        fall_step=None,
        steps=steps,
        policy="synthetic",
    )


def assert_png(path) -> None:
    assert path.exists() and path.stat().st_size > 1000, path
    assert path.read_bytes()[:8] == PNG_MAGIC


@pytest.fixture
def drawn(monkeypatch):
    """{file name: the Figure written to it}: every figure the plots save, kept for its artists
    (the PNG is still written, by the real writer)."""
    import lorm.viz.plots as plots

    figures, save = {}, plots._save

    def keep(fig, out):
        figures[Path(out).name] = fig
        return save(fig, out)

    monkeypatch.setattr(plots, "_save", keep)
    return figures


def lines_by_label(ax) -> dict:
    return {line.get_label(): line for line in ax.get_lines()}


def assert_pixel_drawn(png, ax, x: float, y: float, colour: str, radius: int = 2) -> None:
    """A pixel of ``colour`` within ``radius`` px of the data point (x, y) of ``ax`` in the PNG
    read back (matplotlib.image): the line is drawn where the data says."""
    from matplotlib.colors import to_rgb
    from matplotlib.image import imread

    image = imread(png)[:, :, :3]
    px, py = ax.transData.transform((x, y))
    row, col = round(image.shape[0] - py), round(px)
    patch = image[row - radius : row + radius + 1, col - radius : col + radius + 1]
    distance = np.abs(patch - np.array(to_rgb(colour))).sum(axis=2)
    assert distance.min() < 0.1, (png.name, x, y, colour, float(distance.min()))


def test_push_windows():
    f = np.zeros((20, 3))
    f[2:5, 0] = 10.0
    f[10, 1] = -6.0
    assert push_windows(f) == [(2, 4), (10, 10)]
    assert push_windows(np.zeros((5, 3))) == []


def test_write_all_plots(tmp_path, drawn):
    rollout = walking_rollout()
    paths = write_all_plots(rollout, tmp_path / "plots")
    names = sorted(p.name for p in paths)
    assert names == ["ankles.png", "position_orientation.png", "push_response.png", "speed.png"]
    for p in paths:
        assert_png(p)
    # what each plot shows, from the synthetic walk's definition (start yaw 0: the start frame is
    # the world's, from the start position): x = 0.3 t, y = 0.01 sin(phase / 2), roll 0.05 sin,
    # pitch 0.03 cos, yaw 0.1 sin(pi t / T) [rad, plotted in deg]
    t = np.arange(201) * CONTROL_DT
    phase = 2 * np.pi * np.arange(201) / NUM_PHASES
    position, path, angles = drawn["position_orientation.png"].axes
    lines = lines_by_label(position)
    np.testing.assert_allclose(lines["x (forward)"].get_xdata(), t)
    np.testing.assert_allclose(lines["x (forward)"].get_ydata(), 0.3 * t, atol=1e-12)
    np.testing.assert_allclose(lines["y (lateral)"].get_ydata(), 0.01 * np.sin(phase / 2),
                               atol=1e-12)  # fmt: skip
    end = [0.3 * 200 * 0.032, 0.01 * np.sin(np.pi * 200 / 18)]  # the path's end, step 200
    np.testing.assert_allclose(path.get_lines()[0].get_xydata()[-1], end, atol=1e-12)
    euler = [line.get_ydata() for line in angles.get_lines()]
    np.testing.assert_allclose(euler[0], np.degrees(0.05 * np.sin(phase)), atol=1e-9)
    np.testing.assert_allclose(euler[1], np.degrees(0.03 * np.cos(phase)), atol=1e-9)
    np.testing.assert_allclose(euler[2], np.degrees(0.1 * np.sin(t / t[-1] * np.pi)), atol=1e-9)
    # Fig. 14: 0.3 m/s from one cycle on (x over 18 steps), the mean 0.3 and the target 0.313
    (speed,) = drawn["speed.png"].axes
    measured, mean, target = speed.get_lines()
    np.testing.assert_allclose(measured.get_xdata(), t[18:])
    np.testing.assert_allclose(measured.get_ydata(), 0.3, rtol=1e-12)
    assert mean.get_ydata()[0] == pytest.approx(0.3) and target.get_ydata()[0] == 0.313
    # Fig. 20: the ankles 0.5 + 0.2 sin and -0.5 + 0.2 sin [rad] in deg, and drawn there
    (ankles,) = drawn["ankles.png"].axes
    lines = lines_by_label(ankles)
    np.testing.assert_allclose(lines["AnkleR"].get_ydata(), np.degrees(0.5 + 0.2 * np.sin(phase)))
    np.testing.assert_allclose(lines["AnkleL"].get_ydata(), np.degrees(-0.5 + 0.2 * np.sin(phase)))
    png = tmp_path / "plots" / "ankles.png"
    for k in (10, 60, 150):
        assert_pixel_drawn(png, ankles, t[k], np.degrees(0.5 + 0.2 * np.sin(phase[k])), "C0")
        assert_pixel_drawn(png, ankles, t[k], np.degrees(-0.5 + 0.2 * np.sin(phase[k])), "C1")
    # Figs. 21-22: the two 8-step pushes of 10 N shaded from step 50 and 150, in both panels
    for ax in drawn["push_response.png"].axes:
        spans = [(p.get_x(), p.get_x() + p.get_width()) for p in ax.patches]  # data x [s]
        assert spans == [
            pytest.approx((50 * CONTROL_DT, 58 * CONTROL_DT)),
            pytest.approx((150 * CONTROL_DT, 158 * CONTROL_DT)),
        ]
    notes = [text.get_text() for text in drawn["push_response.png"].axes[0].texts]
    assert notes == ["[10,0,0] N", "[10,0,0] N"]
    assert not list((tmp_path / "plots").glob(".*"))  # no temp files left behind
    # No pushes -> no push plot.
    paths = write_all_plots(walking_rollout(pushes=False), tmp_path / "nopush")
    assert "push_response.png" not in {p.name for p in paths}


def test_plot_ankles_with_terrain_and_push_plot(tmp_path, drawn):
    def slope_height(x: float) -> float:  # scalar-only: the plot must evaluate it pointwise
        return math.tan(0.1) * max(0.0, x - 1.0)

    assert_png(plot_ankles(walking_rollout(100), tmp_path / "ankles.png", slope_height))
    ankles, ground = drawn["ankles.png"].axes  # the ground under the torso: flat, then the slope
    x = 0.3 * np.arange(101) * CONTROL_DT
    np.testing.assert_allclose(ground.get_lines()[0].get_ydata(),
                               np.tan(0.1) * np.maximum(0.0, x - 1.0), atol=1e-12)  # fmt: skip
    assert_png(plot_push_response(walking_rollout(100), tmp_path / "push.png"))


def test_plot_reference_cycle(tmp_path, drawn):
    rng = np.random.default_rng(0)
    raw = rng.normal(0.0, 0.3, (NUM_PHASES, NUM_JOINTS))
    assert_png(plot_reference_cycle(raw, raw * 0.9, tmp_path / "fig5.png"))
    axes = drawn["fig5.png"].axes  # one panel per joint, JOINT_NAMES order: raw and symmetric
    assert [ax.get_title() for ax in axes] == list(JOINT_NAMES)
    for j, ax in enumerate(axes):
        solid, dashed = ax.get_lines()
        np.testing.assert_allclose(solid.get_ydata(), np.degrees(raw[:, j]))
        np.testing.assert_allclose(dashed.get_ydata(), np.degrees(0.9 * raw[:, j]))
        assert (solid.get_linestyle(), dashed.get_linestyle()) == ("-", "--")
    with pytest.raises(ValueError):
        plot_reference_cycle(raw[:, :12], raw[:, :12], tmp_path / "bad.png")


def test_plot_step_responses(tmp_path, drawn):
    t = np.linspace(0.0, 0.5, 51)
    fast = (t, 1.0 - np.exp(-t / 0.02))
    slow = (t, 1.0 - np.exp(-t / 0.1))
    out = plot_step_responses(t, {"kp=20": fast, "kp=5": slow}, 1.0, tmp_path / "step.png")
    assert_png(out)
    lines = lines_by_label(drawn["step.png"].axes[0])
    np.testing.assert_array_equal(lines["kp=20"].get_ydata(), fast[1])
    np.testing.assert_array_equal(lines["kp=5"].get_ydata(), slow[1])
    assert_pixel_drawn(out, drawn["step.png"].axes[0], t[10], slow[1][10], "C1")
    assert_png(plot_step_responses(t, {"a": fast}, np.ones_like(t), tmp_path / "step2.png"))


# ------------------------------------------------------------------ video

TINY_XML = """
<mujoco>
  <worldbody>
    <light pos="0 0 3"/>
    <geom type="plane" size="2 2 0.1" rgba="0.8 0.8 0.8 1"/>
    <body name="torso" pos="0 0 0.3">
      <freejoint/>
      <geom type="box" size="0.05 0.08 0.1" rgba="0.2 0.4 0.8 1"/>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def video_module():
    video = pytest.importorskip("lorm.viz.video")
    try:
        video.check_rendering()
    except RuntimeError as exc:  # only when EGL/OSMesa truly cannot render here
        pytest.skip(f"offscreen MuJoCo rendering unavailable: {exc}")
    return video


def test_frame_stride():
    from lorm.viz.video import frame_stride

    assert frame_stride(1 / CONTROL_DT) == 1  # 31.25 fps is about 30
    assert frame_stride(100.0) == 3
    assert frame_stride(500.0) == 17
    with pytest.raises(ValueError):
        frame_stride(0.0)


def test_write_video_and_still(tmp_path, video_module):
    import imageio.v2 as imageio
    import mujoco

    model = mujoco.MjModel.from_xml_string(TINY_XML)
    qpos = np.tile(model.qpos0, (10, 1))
    qpos[:, 0] = np.linspace(0.0, 0.2, 10)  # slide the box along x
    out = video_module.write_video(
        model, qpos, tmp_path / "vid" / "walk.mp4", fps=10.0, width=96, height=64
    )
    assert out.exists() and out.stat().st_size > 0
    assert not list(out.parent.glob(".*"))
    reader = imageio.get_reader(out)
    try:
        frames = [f for f in reader]
    finally:
        reader.close()
    assert len(frames) == 10 and frames[0].shape == (64, 96, 3)
    assert frames[0].std() > 0  # not a blank image

    png = video_module.render_still(model, qpos[0], tmp_path / "still.png", width=96, height=64)
    assert png.read_bytes()[:8] == PNG_MAGIC

    with pytest.raises(ValueError, match="track_body"):
        video_module.render_still(model, qpos[0], tmp_path / "x.png", track_body="nope")
    with pytest.raises(ValueError, match="qpos"):
        video_module.write_video(model, qpos[:, :3], tmp_path / "x.mp4", fps=10.0)
