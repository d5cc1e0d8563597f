"""``lorm view``: the live browser viewer (lorm.viz.viewer) on MuJoCo Studio's web viewer.

The browser test opens the page in headless Chromium through Playwright (``executable_path`` from
``LORM_CHROMIUM``, default ``/usr/bin/chromium``; Debian: ``apt-get install chromium``), waits for
state frames on the ``/state`` WebSocket, screenshots the page into the test's folder and checks
it shows the robot, then presses a key on the page and checks the new command reaches the
simulation. Without Playwright or Chromium it skips, saying why. With ``LORM_VIEWER_SCREENSHOT``
set it also copies the screenshot there; the README's picture is made with

    LORM_VIEWER_SCREENSHOT=docs/img/viewer.png python -m pytest tests/test_view.py -k browser
"""

from __future__ import annotations

import base64
import os
import shutil
import socket
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from lorm.cli import main

CHROMIUM = os.environ.get("LORM_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--enable-unsafe-swiftshader",  # WebGL in software: the page renders with WebGL 2
]  # fmt: skip
# Software WebGL on a loaded CI machine takes tens of seconds per step below; the limits are wide.
PAGE_TIMEOUT_S = 240.0


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait(condition, timeout: float, what: str, poll: float = 0.2, page=None):
    """Poll ``condition`` until true; with a Playwright ``page`` wait inside Playwright, which
    is where its sync API delivers events (a plain sleep would hold them back)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        page.wait_for_timeout(poll * 1000) if page is not None else time.sleep(poll)
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")


@pytest.fixture(scope="module")
def walk_scene():
    """The shipped commanded policy ``walk`` with the reference beside it, as ``lorm view walk
    --reference`` builds it."""
    from lorm.cli import build_parser, policy_eval_config
    from lorm.policies import load_policy
    from lorm.viz.viewer import PolicyScene

    args = build_parser().parse_args(["view", "walk", "--reference"])
    policy = load_policy("walk")
    return PolicyScene(policy, policy_eval_config(args, policy), reference=True)


def _tiny_rollout():
    from lorm.envs.config import LormConfig
    from lorm.evaluation.runner import run_episode, zero_policy

    rollout, _ = run_episode(zero_policy, LormConfig(), steps=12, label="reference")
    return rollout


# --- without a browser ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    "argv, message",
    [
        (["view"], "needs a POLICY or --rollout"),
        (["view", "walk", "--rollout", "x.npz"], "needs a POLICY or --rollout"),
        (["view", "--rollout", "x.npz", "--reference"], "--reference needs a POLICY"),
        (["view", "--rollout", "x.npz", "--speed-loop"], "--speed-loop needs a POLICY"),
        (["view", "fast-plain", "--speed-loop"], "--speed-loop needs a commanded policy"),
        (["view", "walk", "--port", "70000"], "--port 70000: must be 0"),
        (["view", "walk", "--host", "no.such.host.invalid"], "--host 'no.such.host.invalid'"),
        (["view", "walk", "--host", "192.0.2.1"], "--host 192.0.2.1: cannot listen there"),
        (["view", "walk", "--terrain", "moon"], "unknown terrain 'moon'; valid choices: plain"),
        (["view", "--rollout", "missing.npz"], "no rollout file at missing.npz"),
        (["view", "walk", "--command", "nan", "0", "0"], "--command: values must be finite"),
        (["view", "fast-plain", "--command", "0.2", "0", "0"], "need a commanded policy"),
        (["eval", "walk", "--save-rollout", "r.csv"], "--save-rollout 'r.csv'"),
    ],
)
def test_bad_input_exits_2_with_one_clear_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


def test_a_taken_port_is_refused_before_loading(capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        assert main(["view", "walk", "--port", str(port)]) == 2
    err = capsys.readouterr().err.strip()
    assert f"--port {port}" in err and "cannot listen" in err


def test_eval_saves_a_rollout_that_view_replays(tmp_path, capsys):
    """``lorm eval --save-rollout`` writes the episode; the replay scene steps through its rows
    and a served viewer answers with the page."""
    from lorm.evaluation.rollout import Rollout
    from lorm.viz.viewer import LiveViewer, RolloutScene

    out = tmp_path / "walk.npz"
    assert main(["eval", "walk", "--steps", "20", "--json", "--save-rollout", str(out)]) == 0
    rollout = Rollout.load(out)
    assert rollout.steps == 20 and rollout.command is not None
    scene = RolloutScene(rollout)
    for k in range(1, 6):
        scene.step()
        np.testing.assert_array_equal(scene.qpos, rollout.qpos[k])
    viewer = LiveViewer(RolloutScene(_tiny_rollout()), port=_free_port())
    url = viewer.start()
    try:
        page = urllib.request.urlopen(url, timeout=30).read().decode()
        assert "<canvas" in page and "MuJoCo" in page
        _wait(lambda: viewer.frames >= 3, 30, "state frames")
    finally:
        viewer.stop()


def test_ctrl_c_ends_lorm_view_cleanly(tmp_path):
    """``lorm view`` prints its URL and serves until SIGINT, then exits 0 without a traceback."""
    import signal
    import subprocess
    import sys

    rollout = tmp_path / "tiny.npz"
    _tiny_rollout().save(rollout)
    port = _free_port()
    cmd = [sys.executable, "-c", "import sys; from lorm.cli import main; sys.exit(main())"]
    proc = subprocess.Popen(
        [*cmd, "view", "--rollout", str(rollout), "--port", str(port)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        line = ""
        while "lorm view:" not in line:
            line = proc.stdout.readline()
            assert line or proc.poll() is None, proc.stderr.read()
        assert f"http://127.0.0.1:{port}/" in line
        assert b"<canvas" in urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=30).read()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    assert "Traceback" not in err and "lorm view: stopped" in err


def test_policy_scene_is_the_eval_episode(walk_scene):
    """The viewer's robot is lorm eval's episode: same config, seed and steps, same qpos."""
    from lorm.cli import build_parser, policy_eval_config
    from lorm.evaluation.runner import run_episode

    policy = walk_scene.policy
    args = build_parser().parse_args(["eval", "walk"])
    rollout, _ = run_episode(policy, policy_eval_config(args, policy), steps=15, seed=0)
    walk_scene.reset()
    np.testing.assert_array_equal(walk_scene.qpos[: walk_scene.nq], rollout.qpos[0])
    for k in range(1, 16):
        walk_scene.step()
        np.testing.assert_array_equal(walk_scene.qpos[: walk_scene.nq], rollout.qpos[k])
    ref = walk_scene.qpos[walk_scene.nq :]
    assert ref.shape == (walk_scene.nq,) and ref[1] != walk_scene.qpos[1]  # walks beside it


def test_policy_scene_with_the_speed_loop_is_the_eval_episode_with_it():
    """``lorm view walk --speed-loop`` runs lorm eval's episode with the loop (40 steps: it acts
    from step 18), and differs from the episode without it."""
    from lorm.cli import build_parser, policy_eval_config
    from lorm.evaluation.runner import run_episode
    from lorm.policies import load_policy
    from lorm.speed_loop import SpeedLoopConfig
    from lorm.viz.viewer import PolicyScene

    policy = load_policy("walk")
    args = build_parser().parse_args(["view", "walk", "--speed-loop", "--command", "0.1", "0", "0"])
    cfg = policy_eval_config(args, policy)
    scene = PolicyScene(policy, cfg, speed_loop=SpeedLoopConfig())
    with_loop, _ = run_episode(policy, cfg, steps=40, speed_loop=SpeedLoopConfig())
    alone, _ = run_episode(policy, cfg, steps=40)
    for _ in range(40):
        scene.step()
    np.testing.assert_array_equal(scene.qpos[: scene.nq], with_loop.qpos[40])
    assert not np.array_equal(with_loop.qpos[40], alone.qpos[40])


def test_lorm_view_says_when_it_runs_the_policy_files_loop(tmp_path):
    """A policy file written with the loop is viewed in it (its URL line says so), and
    --no-speed-loop views the network alone."""
    import signal
    import subprocess
    import sys

    from lorm.cli import main

    walk = tmp_path / "walk-loop.zip"
    assert main(["export", "walk", "--speed-loop", "--out", str(walk)]) == 0
    lines = []
    for extra in ([], ["--no-speed-loop"]):
        cmd = [sys.executable, "-c", "import sys; from lorm.cli import main; sys.exit(main())",
               "view", str(walk), "--port", str(_free_port()), *extra]  # fmt: skip
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            line = ""
            while "lorm view:" not in line:
                line = proc.stdout.readline()
                assert line or proc.poll() is None, proc.stderr.read()
            proc.send_signal(signal.SIGINT)
            proc.communicate(timeout=60)
        finally:
            proc.kill()
        assert proc.returncode == 0
        lines.append(line)
    assert "command 0.3 0 0, in the speed loop at http" in lines[0]
    assert "speed loop" not in lines[1]


# --- in a real browser ---------------------------------------------------------------------------
def _browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("Playwright is not installed (pip install -e '.[test]')")
    if not Path(CHROMIUM).is_file():
        pytest.skip(f"no Chromium at {CHROMIUM} (apt-get install chromium, or set LORM_CHROMIUM)")
    manager = sync_playwright().start()
    try:
        context = manager.chromium.launch_persistent_context(
            tempfile.mkdtemp(prefix="lorm-view-chromium-"), executable_path=CHROMIUM,
            args=CHROMIUM_FLAGS, headless=True, viewport={"width": 800, "height": 500},
        )  # fmt: skip
    except Exception as exc:  # noqa: BLE001 - a browser that cannot start is a skip, said why
        manager.stop()
        pytest.skip(f"Chromium at {CHROMIUM} does not start under Playwright: {exc}")
    return manager, context


def _screenshot(page, path: Path) -> np.ndarray:
    """A PNG of the page through the DevTools protocol (Playwright's page.screenshot waits for a
    quiet frame, which a page rendering continuously in software WebGL may never give)."""
    import imageio.v2 as imageio

    cdp = page.context.new_cdp_session(page)
    shot = cdp.send("Page.captureScreenshot", {"format": "png"})
    path.write_bytes(base64.b64decode(shot["data"]))
    return np.asarray(imageio.imread(path))[..., :3].astype(int)


def _shows_robot(img: np.ndarray) -> bool:
    """The tracking camera keeps the robot in the middle of the picture: there, on the floor's
    checker (luminance 100-240 with or without ``light``), the robot's dark grey frame and blue
    shell (lorm.robot.model, luminance under 60 as lit) must show, neither missing nor filling it."""
    h, w, _ = img.shape
    lum = img[int(0.3 * h) : int(0.8 * h), int(0.35 * w) : int(0.65 * w)].mean(axis=2)
    robot, floor = (lum < 60).mean(), (lum > 80).mean()
    return 0.005 < robot < 0.5 and floor > 0.3


@pytest.mark.slow
def test_browser_shows_the_robot_and_a_key_changes_the_command(walk_scene, tmp_path, monkeypatch):
    from mujoco.studio.web import web_server

    from lorm.viz.viewer import KEY_STEPS, LiveViewer

    # The page must answer the /ui handshake within 5 s, which a browser rendering in software on
    # a loaded machine can miss again and again (no controls, no keys); give it longer.
    monkeypatch.setattr(web_server, "_HANDSHAKE_TIMEOUT_SEC", 120.0)

    walk_scene.reset()
    viewer = LiveViewer(walk_scene, port=_free_port(), light=True)
    manager, context = _browser()
    try:
        url = viewer.start()
        page = context.pages[0] if context.pages else context.new_page()
        frames = []
        page.on(
            "websocket",
            lambda ws: (
                ws.on("framereceived", lambda f: frames.append(1)) if "/state" in ws.url else None
            ),
        )
        page.goto(url, timeout=PAGE_TIMEOUT_S * 1000)
        _wait(
            lambda: len(frames) >= 10, PAGE_TIMEOUT_S, "10 state frames in the browser", 1.0, page
        )

        # The robot is drawn (a few tries: the first frames may still be the empty scene).
        shot = tmp_path / "viewer.png"
        deadline = time.monotonic() + PAGE_TIMEOUT_S
        while not _shows_robot(img := _screenshot(page, shot)):
            assert time.monotonic() < deadline, f"no robot in the screenshot {shot}"
            page.wait_for_timeout(5000)
        target = os.environ.get("LORM_VIEWER_SCREENSHOT")
        if target:
            shutil.copyfile(shot, target)
        assert img.shape[0] > 100 and viewer.status["step"] > 0

        # A key pressed on the page reaches the simulation's command.
        before = viewer.status["command"][0]
        page.mouse.click(400, 480)  # focus the page (an empty spot near the bottom)

        def pressed():
            page.keyboard.press("ArrowUp")
            return viewer.status["command"][0] > before + 0.5 * KEY_STEPS[0]

        _wait(pressed, PAGE_TIMEOUT_S, "ArrowUp to raise the commanded v_x", 3.0, page)
        assert walk_scene.sim.command[0, 0] > before
    finally:
        context.close()
        manager.stop()
        viewer.stop()
