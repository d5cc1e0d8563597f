"""The robot runtime: a controller on the Darwin-OP's bus every 32 ms, with the safety stops.

Per step, on a monotonic clock with absolute deadlines (as the framework's loop, HARDWARE H7):
read (one bulk read) -> checks -> controller -> targets clamped to the joint ranges
(``lorm.robot.constants.JOINT_RANGES``) -> write (one sync write of goals and P gains) -> log ->
sleep until the next deadline.

| phase | what | length |
|---|---|---|
| start | power on (CM-730 address 24), read the pose, hold it, torque on, move to the controller's start pose | ``start_move_s`` (2 s), linear in joint space |
| run | the controller | ``seconds`` (None: until a stop) |
| stop | move from the last targets to :data:`SAFE_POSE` (a crouch), then torque off (``torque_off_at_stop``) or hold | ``stop_move_s`` (1 s) |

Stops (:class:`Stop`; ``fault`` stops exit non-zero):

| code | when | fault |
|---|---|---|
| ``seconds`` | the run phase lasted ``seconds`` | no |
| ``interrupted`` | SIGINT (Ctrl-C) or SIGTERM | no |
| ``tilt`` | the torso's tilt, estimated from the gyro and the accelerometer (:class:`lorm.hardware.imu.TiltEstimate`), passes ``tilt_limit_deg`` | yes |
| ``servo_silent`` | a device missed ``missing_steps`` (2) step reads in a row; the message names it | yes |
| ``servo_error`` | a servo reported overheating ``error_steps`` (3) steps in a row | yes |
| ``overrun`` | the step's work passed its deadline ``overrun_steps`` (5) steps in a row | yes |
| ``low_voltage`` | the CM-730's voltage stayed below ``min_voltage`` for ``voltage_hold_s`` (0.5 s) | yes |
| ``controller`` | the controller raised, or gave a non-finite target | yes |
| ``bus`` | the bus failed at start (a device missing, a write not answered) | yes |
"""

from __future__ import annotations

import signal
import threading
import time
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from lorm.hardware import constants as hw
from lorm.hardware.bus import Bus, BusError, StepRead
from lorm.hardware.constants import device_name
from lorm.hardware.imu import TiltEstimate, torso_from_board
from lorm.hardware.protocol import ERR_OVERHEAT
from lorm.robot.constants import CONTROL_DT, JOINT_INDEX, JOINT_NAMES, JOINT_RANGES
from lorm.sensors import angle_to_ticks, ticks_to_angle

RANGE_LOW = np.array([JOINT_RANGES[n][0] for n in JOINT_NAMES])
RANGE_HIGH = np.array([JOINT_RANGES[n][1] for n in JOINT_NAMES])

# A crouch the robot sits down in at a stop [rad]: knees bent, hips and ankles so that the soles
# stay flat (ankle = knee + hip pitch + 13°, the walking engine's hip-pitch offset, FACTS §4b);
# the other joints keep the start pose.
SAFE_LEGS = {"LegUpperR": -1.2, "LegUpperL": 1.2, "LegLowerR": 2.2, "LegLowerL": -2.2,
             "AnkleR": 1.227, "AnkleL": -1.227}  # fmt: skip


def safe_pose(start_pose: np.ndarray) -> np.ndarray:
    """The stop's pose: :data:`SAFE_LEGS` on ``start_pose``, within the joint ranges."""
    pose = np.array(start_pose, dtype=np.float64)
    for name, q in SAFE_LEGS.items():
        pose[JOINT_INDEX[name]] = q
    return np.clip(pose, RANGE_LOW, RANGE_HIGH)


class RobotController(Protocol):
    """What the runtime needs of a controller (``lorm.controller.Controller`` in its robot
    observation mode): ``observation == "robot"``; ``start_pose(command)`` -> (20,) [rad], the
    pose to stand in before the first step; ``reset()`` once at the start pose (the next
    ``step_raw`` starts its observer from the readings); ``step_raw(ticks, gyro_raw, accel_raw,
    command)`` -> (20,) joint targets [rad] every step (ticks in servo-ID order, IMU counts in
    torso axes, command v_x, v_y [m/s], ω_z [rad/s]). Optional: ``last_observation``,
    ``last_action`` (logged)."""

    observation: str

    def start_pose(self, command) -> np.ndarray: ...

    def reset(self) -> None: ...

    def step_raw(self, joint_ticks, gyro_raw, accel_raw, command) -> np.ndarray: ...


@dataclass(frozen=True)
class RunOptions:
    """Settings of a run (see the module's tables)."""

    seconds: float | None = None
    tilt_limit_deg: float = 40.0  # [deg]; the env's fall limit is 45° (lorm.termination)
    min_voltage: float = 10.5  # [V], HARDWARE H8
    voltage_hold_s: float = 0.5  # [s]
    overrun_steps: int = 5
    missing_steps: int = 2
    error_steps: int = 3
    start_move_s: float = 2.0  # [s]
    stop_move_s: float = 1.0  # [s]
    torque_off_at_stop: bool = True
    period_s: float = CONTROL_DT  # [s], 32 ms
    p_gain: int = hw.MX28_FACTORY_P_GAIN  # MX-28 P register (hw.p_gain_for_kp of the model's kp)
    power_on_wait_s: float = hw.POWER_ON_WAIT_S

    def __post_init__(self):
        checks = {
            "seconds": self.seconds is None or self.seconds > 0,
            "tilt_limit_deg": 0 < self.tilt_limit_deg < 180,
            "min_voltage": self.min_voltage >= 0,
            "start_move_s": self.start_move_s >= 0,
            "stop_move_s": self.stop_move_s >= 0,
            "period_s": self.period_s > 0,
            "p_gain": 1 <= self.p_gain <= hw.MX28_GAIN_MAX,
        }
        for name, ok in checks.items():
            if not ok:
                raise ValueError(f"RunOptions.{name} = {getattr(self, name)!r} is out of range")


@dataclass
class Stop:
    """Why a run stopped: ``code`` (the module's table), one-line ``message``, ``fault``."""

    code: str
    message: str
    fault: bool
    step: int = -1

    @property
    def exit_code(self) -> int:
        return 1 if self.fault else 0


class Commands(Protocol):
    def __call__(self, t: float) -> np.ndarray: ...  # (3,) command at run time t [s]


def constant_command(command) -> Commands:
    c = np.asarray(command, dtype=np.float64)
    return lambda t: c


def schedule_command(rows) -> Commands:
    """Rows (t, v_x, v_y, ω_z), each holding from its t until the next (as ``lorm eval
    --command-schedule``); before the first row, the first row's command."""
    times = np.array([r[0] for r in rows], dtype=np.float64)
    values = np.array([r[1:] for r in rows], dtype=np.float64)

    def command(t: float) -> np.ndarray:
        return values[max(int(np.searchsorted(times, t, side="right")) - 1, 0)]

    return command


@dataclass
class _Watch:
    """Consecutive-step counters of the stop conditions."""

    missing: dict[int, int] = field(default_factory=dict)
    errors: dict[int, int] = field(default_factory=dict)
    overruns: int = 0
    low_voltage_s: float = 0.0
    tilt: TiltEstimate = field(default_factory=lambda: TiltEstimate(CONTROL_DT))


class Runtime:
    """One run of ``controller`` on ``bus`` (already open): :meth:`run` returns the :class:`Stop`.
    ``log`` (a :class:`lorm.hardware.runlog.RunLog` or None) gets every step."""

    def __init__(self, bus: Bus, controller: RobotController, commands: Commands,
                 options: RunOptions = RunOptions(), log=None):  # fmt: skip
        self.bus, self.controller, self.commands = bus, controller, commands
        self.opt, self.log = options, log
        self.watch = _Watch()
        self.step = 0
        self.targets = None
        self.torque_on = False
        self._signal: str | None = None
        self._pending_stop: Stop | None = None
        self._t0 = time.monotonic()
        self._last_start = None

    # --- signals ---------------------------------------------------------------------------------
    def _on_signal(self, signum, frame) -> None:
        self._signal = signal.Signals(signum).name

    def _install_signals(self):
        if threading.current_thread() is not threading.main_thread():
            return {}
        old = {}
        for s in (signal.SIGINT, signal.SIGTERM):
            old[s] = signal.signal(s, self._on_signal)
        return old

    # --- the run ---------------------------------------------------------------------------------
    def run(self) -> Stop:
        old = self._install_signals()
        try:
            stop = self._run()
        finally:
            for s, handler in old.items():
                signal.signal(s, handler)
        if self.log is not None:
            self.log.stop(stop, self.bus.counters.as_dict())
        return stop

    def _run(self) -> Stop:
        try:
            self.bus.power_on(self.opt.power_on_wait_s)
            self.bus.read_return_delays()
            first = self.bus.read_step()
            if first.missing:
                ids = ", ".join(device_name(i) for i in first.missing)
                return Stop("bus", f"no reply at start from {ids}", True, 0)
            pose0 = ticks_to_angle(first.ticks)
            self.bus.write_goals(first.ticks, self.opt.p_gain)  # hold where it stands
            self.bus.set_torque(True)
            self.torque_on = True
        except BusError as exc:
            return Stop("bus", f"at start: {exc}", True, 0)
        start_pose = self._start_pose()
        stop = self._move(pose0, start_pose, self.opt.start_move_s, "start")
        if stop is None:
            stop = self._walk()
        self._safe_stop(stop)
        return stop

    def _start_pose(self) -> np.ndarray:
        """The controller's start pose for the command at time 0, within the joint ranges."""
        pose = self.controller.start_pose(np.asarray(self.commands(0.0), dtype=np.float64))
        return np.clip(np.asarray(pose, dtype=np.float64), RANGE_LOW, RANGE_HIGH)

    def _interpolated(self, a, b, seconds):
        n = max(int(round(seconds / self.opt.period_s)), 1)
        for k in range(1, n + 1):
            yield a + (b - a) * (k / n)

    def _move(self, a, b, seconds, mode) -> Stop | None:
        for target in self._interpolated(a, b, seconds):
            read, stop = self._begin_step()
            if stop is not None:
                return stop
            self._end_step(read, mode, target)
        return None

    def _walk(self) -> Stop | None:
        read, stop = self._begin_step()
        if stop is not None:
            return stop
        try:
            self.controller.reset()
        except Exception as exc:
            return Stop("controller", f"controller reset failed: {exc}", True, self.step)
        t_run = time.monotonic()
        while True:
            t = time.monotonic() - t_run
            if self.opt.seconds is not None and t >= self.opt.seconds:
                return Stop("seconds", f"--seconds {self.opt.seconds:g} reached", False,
                            self.step)  # fmt: skip
            command = np.asarray(self.commands(t), dtype=np.float64)
            gyro = torso_from_board("gyro", read.gyro_board)
            accel = torso_from_board("accel", read.accel_board)
            try:
                raw = self.controller.step_raw(read.ticks, gyro, accel, command)
                raw = np.asarray(raw, dtype=np.float64).reshape(len(JOINT_NAMES))
            except Exception as exc:
                return Stop("controller", f"controller failed: {exc}", True, self.step)
            if not np.all(np.isfinite(raw)):
                bad = JOINT_NAMES[int(np.flatnonzero(~np.isfinite(raw))[0])]
                return Stop("controller", f"controller gave a non-finite target for {bad}", True,
                            self.step)  # fmt: skip
            self._end_step(read, "run", np.clip(raw, RANGE_LOW, RANGE_HIGH), command)
            read, stop = self._begin_step()
            if stop is not None:
                return stop

    # --- one step --------------------------------------------------------------------------------
    def _deadline(self) -> float:
        return self._t0 + self.step * self.opt.period_s

    def _wait_deadline(self) -> None:
        """Sleep until this step's deadline; more than a period late, the schedule restarts
        from now instead of running the missed steps back to back."""
        delay = self._deadline() - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        elif delay < -self.opt.period_s:
            self._t0 -= delay
        self._step_start = time.monotonic()

    def _begin_step(self) -> tuple[StepRead | None, Stop | None]:
        """Wait for the step's deadline, read and check. Returns (read, None) or (None, stop)."""
        if self.step == 0:
            self._t0 = time.monotonic()
        self._wait_deadline()
        if self._pending_stop is not None:
            return None, self._pending_stop
        if self._signal is not None:
            what = "Ctrl-C (SIGINT)" if self._signal == "SIGINT" else self._signal
            return None, Stop("interrupted", f"stopped by {what}", False, self.step)
        try:
            read = self.bus.read_step()
        except BusError as exc:
            return None, Stop("bus", str(exc), True, self.step)
        self._read = read
        return read, self._check(read)

    def _check(self, read: StepRead) -> Stop | None:
        w, opt = self.watch, self.opt
        for dxl_id in hw.DEVICE_IDS:
            w.missing[dxl_id] = w.missing.get(dxl_id, 0) + 1 if dxl_id in read.missing else 0
            if w.missing[dxl_id] >= opt.missing_steps:
                self.bus.given_up.add(dxl_id)  # the safe stop does not wait for it
                return Stop("servo_silent", f"{device_name(dxl_id)} stopped answering "
                            f"({w.missing[dxl_id]} step reads in a row without a reply)", True,
                            self.step)  # fmt: skip
        for dxl_id in hw.SERVO_IDS:
            hot = bool(read.errors.get(dxl_id, 0) & ERR_OVERHEAT)
            w.errors[dxl_id] = w.errors.get(dxl_id, 0) + 1 if hot else 0
            if w.errors[dxl_id] >= opt.error_steps:
                return Stop("servo_error", f"{device_name(dxl_id)} reports overheating", True,
                            self.step)  # fmt: skip
        if hw.CM730_ID not in read.missing or self.bus.has_cm730_data():
            gyro = torso_from_board("gyro", read.gyro_board)
            accel = torso_from_board("accel", read.accel_board)
            tilt = w.tilt.update(read.ticks, gyro, accel)
            self._tilt = tilt
            if tilt > opt.tilt_limit_deg:
                return Stop("tilt", f"torso tilted {tilt:.0f} deg, past --tilt-limit "
                            f"{opt.tilt_limit_deg:g} deg", True, self.step)  # fmt: skip
            if read.voltage < opt.min_voltage:
                w.low_voltage_s += opt.period_s
                if w.low_voltage_s >= opt.voltage_hold_s:
                    return Stop("low_voltage", f"battery at {read.voltage:.1f} V, below "
                                f"--min-voltage {opt.min_voltage:g} V", True,
                                self.step)  # fmt: skip
            else:
                w.low_voltage_s = 0.0
        return None

    def _end_step(self, read: StepRead, mode: str, target: np.ndarray, command=None) -> None:
        """Write the targets, log, count an overrun and advance the step."""
        self.targets = np.asarray(target, dtype=np.float64)
        ticks = angle_to_ticks(self.targets)
        t_write = time.monotonic()
        write_error = None
        try:
            self.bus.write_goals(ticks, self.opt.p_gain)
        except BusError as exc:
            write_error = str(exc)
        done = time.monotonic()
        work = done - self._step_start
        period = None if self._last_start is None else self._step_start - self._last_start
        self._last_start = self._step_start
        overrun = done > self._deadline() + self.opt.period_s
        self.watch.overruns = self.watch.overruns + 1 if overrun else 0
        if self.log is not None:
            self.log.step(
                step=self.step, mode=mode, t=self._step_start - self._t0, wall=time.time(),
                period_s=period, work_s=work, bus_s=read.bus_time_s, write_s=done - t_write,
                overrun=overrun, read=read, tilt_deg=getattr(self, "_tilt", None),
                command=command, controller=self.controller if mode == "run" else None,
                targets=self.targets, goal_ticks=ticks, counters=self.bus.counters.as_dict(),
                write_error=write_error,
            )  # fmt: skip
        self.step += 1
        if write_error is not None:
            self._pending_stop = Stop("bus", f"sync write failed: {write_error}", True, self.step)
        elif self.watch.overruns >= self.opt.overrun_steps:
            self._pending_stop = Stop(
                "overrun", f"the loop overran its {self.opt.period_s * 1e3:.0f} ms period "
                f"{self.watch.overruns} steps in a row (last step's work {work * 1e3:.1f} ms)",
                True, self.step)  # fmt: skip

    # --- the stop --------------------------------------------------------------------------------
    def _safe_stop(self, stop: Stop) -> None:
        """Move to the safe pose, then torque off (or hold); reads only for the log."""
        if not self.torque_on:
            return
        start = self.targets if self.targets is not None else ticks_to_angle(self.bus._ticks)
        pose = safe_pose(self._start_pose())
        for target in self._interpolated(start, pose, self.opt.stop_move_s):
            self._wait_deadline()
            try:
                read = self.bus.read_step()
            except BusError:
                read = None
            if read is None:
                read = StepRead(self.bus._ticks.copy(), np.zeros(3, int), np.zeros(3, int), 0.0)
            self._end_step(read, "stop", target)
        if self.opt.torque_off_at_stop:
            try:
                self.bus.set_torque(False)
                self.torque_on = False
            except BusError:
                pass
