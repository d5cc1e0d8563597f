"""Live browser viewer (``lorm view``) on MuJoCo Studio's web viewer.

How it is served: ``mujoco.studio`` (the ``mujoco-studio`` package that ``mujoco>=4`` installs)
has a headless web viewer, :class:`mujoco.studio.web_viewer.WebViewer`, which needs no display,
windowing or OpenGL on this side. It serves everything through one port: the page and the
browser client (WebAssembly, shipped in the ``mujoco-studio-wasm`` wheel, so it works offline)
and the model over HTTP, the state stream at ``/state`` and the on-page ImGui controls at
``/ui`` (WebSockets). The browser renders the scene itself (WebGL). The viewer runs in a thread
(:func:`mujoco.studio.launch_thread.launch_thread`); this module owns the simulation loop on
the other side of Studio's :class:`~mujoco.studio.viewer_handle.ViewerHandle`: each control step
it advances a :class:`Scene` and calls ``handle.sync()``, which streams the new state.

What is stepped: :class:`PolicyScene` runs the policy in the project's own
:class:`lorm.envs.core.LormBatch` with one simulation, built, seeded and reset exactly as
:func:`lorm.evaluation.runner.run_episode` does, so the first steps shown are the episode
``lorm eval --seed S`` measures (until the command is changed live). With ``reference=True`` a
second robot (translucent, named ``ref_*``) walks the open-loop reference gait beside it: a second
``LormBatch`` on the same config stepped with :func:`lorm.evaluation.runner.zero_policy`
(a = â, the recorded reference cycle replayed without feedback). It is drawn ``REFERENCE_OFFSET``
m to the left where the ground there is the same, and over the policy's robot otherwise (uneven
ground); and since it walks far slower (0.09 m/s against the policy's 0.3-0.8) it is drawn beside
the policy's robot every frame, moved along x to the policy's torso (its height changed by the
ground's between the two places), so that the camera, which follows the policy's robot, keeps
both in the picture. How far the reference itself has walked is in the status window
(``reference_x_m``). A fallen robot lies still for ``FALL_HOLD_S`` s, then starts again with the same seed:
the policy's restarts the episode, the reference's only itself. :class:`RolloutScene` replays a recorded :class:`lorm.evaluation.rollout.Rollout` (e.g.
``lorm eval --save-rollout FILE.npz``) in a loop.

Pacing: one control step (``CONTROL_DT`` = 32 ms) per 32 ms of wall time; a loop that falls more
than ``MAX_LAG_S`` behind (a slow machine) drops the backlog instead of running fast to catch up.

Controls (on the page, an ImGui window "lorm"): the status, and for a commanded policy (task
"command") sliders for v_x, v_y, ω_z over the ranges it was trained on, plus keys: arrows up/down
v_x ∓/± ``KEY_STEPS``, arrows left/right ω_z (left +), A/D v_y (left +), space: the zero command,
R: restart the episode. :meth:`LiveViewer.set_command` does the same from Python.

The viewer binds ``host`` (default loopback only): Studio's server has no authentication.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Callable
from typing import Protocol

import mujoco
import numpy as np
from mujoco.studio import launch_thread, messages, plugin, viewer_protocol, web_viewer
from mujoco.studio.dear_imgui import dear_imgui as imgui

from lorm.envs.config import LormConfig
from lorm.robot.constants import CONTROL_DT
from lorm.terrain import Terrain, TerrainConfig

REFERENCE_OFFSET = 0.35  # [m] the reference robot walks this far to the policy's robot's left
REFERENCE_RGBA = (0.35, 0.6, 1.0, 0.45)  # tint of the reference robot
FALL_HOLD_S = 1.0  # [s] a fallen robot lies still this long before the episode restarts
MAX_LAG_S = 0.25  # [s] pacing: a loop further behind than this drops the backlog
KEY_STEPS = (0.05, 0.02, 0.1)  # (v_x [m/s], v_y [m/s], ω_z [rad/s]) per key press
DEFAULT_HOST = "127.0.0.1"
# mjtRndFlag order (shadow, wireframe, reflection, additive, skybox, fog, haze, depth, segment,
# idcolor, cull face, post-processing): Studio's defaults, and a cheap set for software WebGL.
RENDER_FLAGS = [1, 0, 1, 0, 1, 0, 1, 0, 0, 0, 1, 1]
LIGHT_RENDER_FLAGS = [0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 1, 0]


class Scene(Protocol):
    """What the viewer shows: a display model and one control step at a time."""

    model: mujoco.MjModel  # the display model (one robot, or two with the reference)
    qpos: np.ndarray  # (model.nq,) display qpos after the last reset or step
    commanded: bool  # whether set_command applies
    command_ranges: tuple[tuple[float, float], ...]  # (v_x, v_y, ω_z) ranges for the controls

    def reset(self) -> None: ...

    def step(self) -> None: ...

    def set_command(self, command: tuple[float, float, float]) -> None: ...

    def status(self) -> dict: ...


# --- display model -----------------------------------------------------------------------------
def display_model(
    terrain: TerrainConfig, servo: str = "webots", timestep: float | None = None,
    reference: bool = False,
) -> tuple[mujoco.MjModel, Terrain]:  # fmt: skip
    """The env's scene (:func:`lorm.robot.model.build_model`), with ``reference`` a second robot
    ``ref_*`` tinted ``REFERENCE_RGBA`` (display only: it is never stepped in this model)."""
    from lorm.robot.model import DEFAULT_TIMESTEP, build_model, scene_xml
    from lorm.robot.servo import get_servo_model

    timestep = DEFAULT_TIMESTEP if timestep is None else timestep
    model, built = build_model(terrain, servo, timestep)
    if not reference:
        return model, built
    xml = scene_xml(built, get_servo_model(servo), timestep)
    spec = mujoco.MjSpec.from_string(xml)
    ghost = mujoco.MjSpec.from_string(xml)
    for geom in ghost.geoms:
        geom.contype = geom.conaffinity = 0
        geom.rgba = REFERENCE_RGBA
        geom.material = ""
    spec.worldbody.add_frame().attach_body(ghost.body("torso"), "ref_", "")
    model = spec.compile()
    if built.hfield_data is not None:
        model.hfield_data[:] = built.hfield_data.ravel()
    return model, built


def reference_offset(terrain: Terrain) -> float:
    """Sideways offset [m] of the reference robot: ``REFERENCE_OFFSET`` where the ground there is
    the same as under the policy's robot (plain, slopes), else 0 (drawn over it)."""
    x = np.linspace(-1.0, 30.0, 300)
    same = np.allclose(
        terrain.height(x, np.zeros_like(x)), terrain.height(x, x * 0 + REFERENCE_OFFSET)
    )
    return REFERENCE_OFFSET if same else 0.0


# --- scenes ------------------------------------------------------------------------------------
class PolicyScene:
    """A policy walking in :class:`LormBatch` (one simulation), as ``lorm eval`` runs it; with
    ``reference`` the open-loop reference (zero policy) in a second batch beside it, and with
    ``speed_loop`` (a :class:`lorm.speed_loop.SpeedLoopConfig`) the policy behind that loop."""

    def __init__(
        self, policy: Callable[[np.ndarray], np.ndarray], config: LormConfig, seed: int = 0,
        reference: bool = False, steps: int = 1440, speed_loop=None,
    ):  # fmt: skip
        from lorm.envs.core import LormBatch
        from lorm.speed_loop import SpeedLoop

        self.policy = policy
        self.loop = None if speed_loop is None else SpeedLoop.for_config(speed_loop, config, 1)
        # run_episodes' config: the episode length only sets `truncated`, which the viewer ignores
        self.config = dataclasses.replace(config, max_episode_steps=steps, seed=seed)
        self.seed = seed
        self.sim = LormBatch(self.config, num_envs=1, nthread=1)
        self.ref = LormBatch(self.config, num_envs=1, nthread=1) if reference else None
        self.model, terrain = display_model(
            self.config.terrain, self.config.servo, self.config.timestep, reference
        )
        self.offset = reference_offset(terrain) if reference else 0.0
        self.terrain = terrain
        self.nq = self.sim.model.nq
        self.qpos = np.zeros(self.model.nq)
        self.commanded = self.sim.commanded
        c = self.config.command
        self.command_ranges = (c.vx_range, c.vy_range, c.wz_range)
        self.episode = 0
        self.reset()

    def _sims(self) -> list:
        return [self.sim] if self.ref is None else [self.sim, self.ref]

    def _reset_sim(self, i: int, command: np.ndarray | None) -> None:
        sim = self._sims()[i]
        sim.seed(np.arange(1), [self.seed])
        self.obs[i] = sim.reset()
        if command is not None:  # a live command outlasts the restart
            sim.set_command(np.arange(1), command)
            self.obs[i] = sim.observe(slice(None))
        self.fallen[i], self.hold[i] = False, 0

    def reset(self) -> None:
        """Restart the episode (both robots), with the same seed and the command in force."""
        command = self.command if self.episode else None
        n = len(self._sims())
        self.obs, self.fallen, self.hold = [None] * n, [False] * n, [0] * n
        for i in range(n):
            self._reset_sim(i, command)
        if self.loop is not None:
            self.loop.reset()
        self.steps = 0
        self.episode += 1
        self._update_qpos()

    def _update_qpos(self) -> None:
        self.qpos[: self.nq] = self.sim.qpos[0]
        if self.ref is not None:  # beside the policy's robot: its x, REFERENCE_OFFSET to the left
            ref = self.ref.qpos[0].copy()
            x, y = self.sim.qpos[0, 0], ref[1] + self.offset
            ground = self.terrain.height(np.array([x, ref[0]]), np.array([y, ref[1]]))
            ref[0], ref[1], ref[2] = x, y, ref[2] + ground[0] - ground[1]
            self.qpos[self.nq :] = ref

    def step(self) -> None:
        """One control step of each robot; a robot fallen ``FALL_HOLD_S`` s ago restarts (the
        policy's: the episode; the reference's: only the reference)."""
        from lorm.evaluation.runner import zero_policy

        for i, (sim, fn) in enumerate(zip(self._sims(), (self.policy, zero_policy), strict=False)):
            if self.fallen[i]:
                self.hold[i] += 1
                if self.hold[i] * CONTROL_DT < FALL_HOLD_S:
                    continue
                if i == 0:
                    self.reset()
                    return
                self._reset_sim(i, self.command)
                continue
            obs = self.obs[i] if i or self.loop is None else self.loop(self.obs[i])
            action = np.asarray(fn(obs), dtype=np.float64).reshape(1, -1)
            self.obs[i], _, terminated, _, _ = sim.step(action)
            self.fallen[i] = bool(terminated[0])
        self.steps += 1
        self._update_qpos()

    def set_command(self, command: tuple[float, float, float]) -> None:
        if not self.commanded:
            raise ValueError(f"the policy was trained for task {self.config.task}, not command")
        for i, sim in enumerate(self._sims()):
            sim.set_command(np.arange(1), command)
            self.obs[i] = sim.observe(slice(None))

    @property
    def command(self) -> np.ndarray | None:
        """The command in force in the policy's simulation (task "command"), else None."""
        return self.sim.command[0].copy() if self.commanded else None

    def status(self) -> dict:
        out = {
            "episode": self.episode, "step": self.steps, "time_s": self.steps * CONTROL_DT,
            "x_m": float(self.sim.qpos[0, 0]), "fallen": self.fallen[0],
        }  # fmt: skip
        if self.commanded:
            out["command"] = self.command.tolist()
        if self.ref is not None:
            out["reference_x_m"] = float(self.ref.qpos[0, 0])
            out["reference_fallen"] = self.fallen[1]
        return out


class RolloutScene:
    """A recorded rollout replayed row by row, in a loop (``FALL_HOLD_S`` s on its last row)."""

    commanded = False
    command_ranges = ()

    def __init__(self, rollout, terrain: TerrainConfig | None = None, servo: str = "webots"):
        self.rollout = rollout
        terrain = terrain or TerrainConfig(rollout.terrain)
        self.model, _ = display_model(terrain, servo)
        if rollout.qpos.shape[1] != self.model.nq:
            raise ValueError(
                f"the rollout's qpos has {rollout.qpos.shape[1]} values per row; the robot "
                f"model has {self.model.nq}"
            )
        self.qpos = np.zeros(self.model.nq)
        self.reset()

    def reset(self) -> None:
        self.row = 0
        self.hold = 0
        self.qpos[:] = self.rollout.qpos[0]

    def step(self) -> None:
        if self.row >= self.rollout.steps:
            self.hold += 1
            if self.hold * CONTROL_DT >= FALL_HOLD_S:
                self.reset()
            return
        self.row += 1
        self.qpos[:] = self.rollout.qpos[self.row]

    def set_command(self, command: tuple[float, float, float]) -> None:
        raise ValueError("a recorded rollout cannot take a new command")

    def status(self) -> dict:
        r = self.rollout
        out = {"policy": r.policy, "step": self.row, "steps": r.steps,
               "time_s": self.row * r.control_dt, "x_m": float(r.base_pos[self.row, 0])}  # fmt: skip
        if r.command is not None:
            out["command"] = r.command[self.row].tolist()
        return out


# --- messages between the page's controls and the simulation loop ------------------------------
@dataclasses.dataclass(frozen=True)
class CommandEvent(messages.Event):
    """The page asks for a new command (v_x, v_y, ω_z)."""

    command: tuple[float, float, float]


@dataclasses.dataclass(frozen=True)
class RestartEvent(messages.Event):
    """The page asks to restart the episode."""


@dataclasses.dataclass(frozen=True)
class StatusSnapshot(messages.Snapshot):
    """The simulation's status for the page (latest wins)."""

    status: dict


def _clamp(command, ranges) -> tuple[float, float, float]:
    return tuple(float(np.clip(v, lo, hi)) for v, (lo, hi) in zip(command, ranges, strict=True))


def _fmt(value) -> str:
    return f"{value:.2f}" if isinstance(value, float) else str(value)


class _Panel(plugin.ViewerPlugin):
    """Viewer side: the "lorm" window (status, command controls, keys), the tracking camera and
    the port the server bound."""

    def __init__(self, live: LiveViewer):
        self.live, self.scene = live, live.scene
        self.status: dict = {}
        self.command: list[float] | None = None  # as shown on the page
        self.seen: list[float] | None = None  # the last command the simulation reported

    @messages.handler
    def on_init(self, event: viewer_protocol.ViewerInitEvent) -> None:
        flags = LIGHT_RENDER_FLAGS if self.live.light else RENDER_FLAGS
        event.viewer.render_flags.flags = list(flags)
        self.live._bound(event.viewer.port)

    @messages.handler
    def on_model(self, event: messages.PostModelEvent) -> None:
        cam = self.viewer.camera
        cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        cam.trackbodyid = mujoco.mj_name2id(event.model, mujoco.mjtObj.mjOBJ_BODY, "torso")
        cam.distance, cam.azimuth, cam.elevation = 1.4, 120.0, -15.0

    @messages.handler
    def on_status(self, snapshot: StatusSnapshot) -> None:
        self.status = snapshot.status
        reported = self.status.get("command")
        if reported is not None and reported != self.seen:  # changed by the simulation side
            self.seen, self.command = list(reported), list(reported)

    def _send(self, command) -> None:
        self.command = list(_clamp(command, self.scene.command_ranges))
        self.viewer.send_to_sim(CommandEvent(command=tuple(self.command)))

    def _keys(self) -> None:
        if imgui.IsKeyPressed(imgui.Key.R, False):
            self.viewer.send_to_sim(RestartEvent())
        if not self.scene.commanded or self.command is None:
            return
        cmd = list(self.command)
        for key, axis, sign in ((imgui.Key.UpArrow, 0, 1), (imgui.Key.DownArrow, 0, -1),
                                (imgui.Key.A, 1, 1), (imgui.Key.D, 1, -1),
                                (imgui.Key.LeftArrow, 2, 1), (imgui.Key.RightArrow, 2, -1)):  # fmt: skip
            if imgui.IsKeyPressed(key):
                cmd[axis] = round(cmd[axis] + sign * KEY_STEPS[axis], 6)
        if imgui.IsKeyPressed(imgui.Key.Space, False):
            cmd = [0.0, 0.0, 0.0]
        if cmd != self.command:
            self._send(cmd)

    @messages.handler
    def on_gui(self, event: messages.BuildGuiEvent) -> None:
        del event
        self._keys()
        imgui.SetNextWindowPos(imgui.Vec2(10, 10), imgui.Cond.FirstUseEver)
        imgui.SetNextWindowBgAlpha(0.75)
        imgui.Begin(self.live.title)
        for key, value in self.status.items():
            if key != "command":
                imgui.Text(f"{key}: {_fmt(value)}")
        if self.scene.commanded and self.command is not None:
            imgui.Separator()
            cmd = list(self.command)
            labels = ("v_x [m/s]", "v_y [m/s]", "w_z [rad/s]")
            for axis, (label, (lo, hi)) in enumerate(
                zip(labels, self.scene.command_ranges, strict=True)
            ):
                changed, value = imgui.SliderFloat(label, cmd[axis], lo, hi, "%.2f")
                if changed:
                    cmd[axis] = value
            if imgui.Button("stop (space)"):
                cmd = [0.0, 0.0, 0.0]
            if cmd != self.command:
                self._send(cmd)
            imgui.Text("keys: up/down v_x, A/D v_y, left/right w_z")
        elif "command" in self.status:
            imgui.Text(f"command: {', '.join(_fmt(v) for v in self.status['command'])}")
        if imgui.Button("restart (R)"):
            self.viewer.send_to_sim(RestartEvent())
        imgui.End()


class _Inbox(plugin.SimPlugin):
    """Simulation side: hands the page's requests to the :class:`LiveViewer`."""

    def __init__(self, live: LiveViewer):
        self.live = live

    @messages.handler
    def on_command(self, event: CommandEvent) -> None:
        self.live.set_command(event.command)

    @messages.handler
    def on_restart(self, event: RestartEvent) -> None:
        del event
        self.live.restart()


class _HostWebViewer(web_viewer.WebViewer):
    """Studio's WebViewer listening on ``bind_host``: its ``__init__`` sets ``self._host`` to
    "::" (every interface) just before binding; this property keeps the one asked for."""

    bind_host = DEFAULT_HOST

    @property
    def _host(self) -> str:
        return self.bind_host

    @_host.setter
    def _host(self, value: str) -> None:
        pass


# --- the viewer --------------------------------------------------------------------------------
class LiveViewer:
    """Serve ``scene`` live in the browser: :meth:`start` returns the URL, :meth:`stop` ends it.

    ``port`` 0 takes the first free port from 8080 on. ``light`` turns off shadows, reflections,
    haze and post-processing (for software WebGL). ``realtime=False`` steps as fast as it can.
    Thread-safe: :meth:`set_command` and :meth:`restart` take effect before the next step.
    """

    def __init__(
        self, scene: Scene, *, host: str = DEFAULT_HOST, port: int = 0, realtime: bool = True,
        light: bool = False, title: str = "lorm view",
    ):  # fmt: skip
        self.scene, self.host, self.port, self.realtime = scene, host, port, realtime
        self.light, self.title = light, title
        self.frames = 0  # state frames handed to the viewer so far
        self._lock = threading.Lock()
        self._pending_command: tuple[float, float, float] | None = None
        self._pending_restart = False
        self._ready = threading.Event()
        self._stop = threading.Event()
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = None
        self._handle = None
        self._status: dict = {}

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        if self.host in ("0.0.0.0", "::"):
            host = "localhost"
        return f"http://{host}:{self.port}/"

    def _bound(self, port: int) -> None:
        self.port = port
        self._ready.set()

    def start(self, timeout: float = 60.0) -> str:
        """Start the web server and the simulation loop; returns the page's URL.

        Raises ``RuntimeError`` if the server cannot listen on ``host:port`` (the message says
        why) or does not come up within ``timeout`` s.
        """
        host = self.host
        bound = type("BoundWebViewer", (_HostWebViewer,), {"bind_host": host})
        config = viewer_protocol.ViewerConfig(gfx="web", http_port=self.port, title=self.title)

        def target(endpoint) -> None:
            viewer_protocol.run_viewer_loop(bound(config, endpoint, plugins=[_Panel(self)]))

        self._handle = launch_thread.launch_thread(target, sim_plugins=[_Inbox(self)])
        deadline = time.monotonic() + timeout
        while not self._ready.wait(0.05):
            if not self._handle.is_running():  # re-raises the viewer thread's error, if any
                raise RuntimeError(f"the web viewer stopped before serving {host}:{self.port}")
            if time.monotonic() > deadline:
                self._handle.close()
                raise RuntimeError(f"the web viewer did not start within {timeout:g} s")
        self._wait_listening(deadline)
        self._thread = threading.Thread(target=self._loop, name="lorm-view-sim", daemon=True)
        self._thread.start()
        return self.url

    def _wait_listening(self, deadline: float) -> None:
        """The server reports its port when bound, a moment before it accepts connections: wait
        until a connection to it succeeds, so the URL works when ``start`` returns."""
        import socket

        host = "127.0.0.1" if self.host in ("0.0.0.0", "") else self.host
        host = "::1" if host == "::" else host
        while True:
            try:
                with socket.create_connection((host, self.port), timeout=1.0):
                    return
            except OSError:
                if time.monotonic() > deadline:
                    self._handle.close()
                    raise RuntimeError(
                        f"the web viewer bound {self.host}:{self.port} but does not accept "
                        "connections"
                    ) from None
                time.sleep(0.05)

    def set_command(self, command: tuple[float, float, float]) -> None:
        """Hold ``command`` (v_x, v_y, ω_z), clamped to the policy's training ranges."""
        if not self.scene.commanded:
            raise ValueError("this scene takes no command (not a policy of task command)")
        with self._lock:
            self._pending_command = _clamp(command, self.scene.command_ranges)

    def restart(self) -> None:
        """Restart the episode (the rollout) from its first step."""
        with self._lock:
            self._pending_restart = True

    @property
    def status(self) -> dict:
        """The scene's status after the last step (copy)."""
        with self._lock:
            return dict(self._status)

    def _loop(self) -> None:
        handle, scene = self._handle, self.scene
        try:
            data = mujoco.MjData(scene.model)
            handle.set_model(scene.model, data=data)
            next_time = time.monotonic()
            while not self._stop.is_set() and handle.is_running():
                with self._lock:
                    command, self._pending_command = self._pending_command, None
                    restart, self._pending_restart = self._pending_restart, False
                if restart:
                    scene.reset()
                if command is not None:
                    scene.set_command(command)
                scene.step()
                data.qpos[:] = scene.qpos
                data.time += CONTROL_DT
                status = scene.status()
                with self._lock:
                    self._status = status
                handle.send_to_viewer(StatusSnapshot(status=status))
                handle.sync()
                self.frames += 1
                if self.realtime:
                    next_time += CONTROL_DT
                    lag = time.monotonic() - next_time
                    if lag > MAX_LAG_S:
                        next_time = time.monotonic()
                    elif lag < 0:
                        self._stop.wait(-lag)
        except BaseException as exc:  # noqa: BLE001 - reported by wait() / stop()
            self._error = exc
        finally:
            try:
                handle.close()
            except BaseException as exc:  # noqa: BLE001
                self._error = self._error or exc
            self._stop.set()

    def wait(self) -> None:
        """Block until the viewer stops (Ctrl-C stops it); re-raises an error of the loop."""
        try:
            while not self._stop.wait(0.2):
                pass
        except KeyboardInterrupt:  # stop, but not for longer than 5 s: Studio's threads may hang
            stopper = threading.Thread(target=self._stop_quietly, daemon=True)
            stopper.start()
            stopper.join(timeout=5)
            raise
        self.stop()

    def _stop_quietly(self) -> None:
        try:
            self.stop()
        except BaseException:  # noqa: BLE001 - on the way out after Ctrl-C
            pass

    def stop(self) -> None:
        """Stop the simulation loop and the web server (idempotent)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None
        if self._handle is not None:  # closed by the loop, unless it is stuck in a viewer call
            try:
                self._handle.close()
            except BaseException:  # noqa: BLE001 - closed already by the loop
                pass
        self._handle = None
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def __enter__(self) -> LiveViewer:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
