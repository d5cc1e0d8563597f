"""``lorm robot sim``: a simulated Darwin-OP on a pseudo-terminal, answering Dynamixel Protocol 1.0
as its CM-730 (ID 200) and twenty MX-28 servos (IDs 1-20) would, backed by the MuJoCo model
(:func:`lorm.robot.model.build_model`, the servo model of :mod:`lorm.robot.servo`) stepped in real
time. ``lorm robot run --port /dev/pts/N`` then runs exactly the code a robot would run.

| register | device | simulated by |
|---|---|---|
| 0-1 model number | both | 29 (MX-28), 0x7300 (CM-730) (HARDWARE H2, H4) |
| 5 return delay | both | ``--return-delay-us`` (MX-28; the CM-730's is 0) |
| 24 Dynamixel power | CM-730 | the servos answer only while it is 1 (HARDWARE H1) |
| 24 torque enable | MX-28 | 0: the joint's actuator is off (no gain, no damping) |
| 28 P gain | MX-28 | the actuator's kp = ``kp_for_p_gain(P)`` (HARDWARE H4); kv is the servo model's |
| 30 goal position | MX-28 | the actuator's target (ticks -> rad) |
| 36 present position | MX-28 | the joint angle (rad -> ticks) |
| 42 / 43 voltage, temperature | MX-28 | ``--voltage``, 35 °C |
| 38-49 gyro, accel | CM-730 | the model's ``gyro``/``accel`` sensors (site ``imu``, torso axes), their mean over the last 32 ms of physics steps (a low-pass filtered IMU, as :mod:`lorm.envs.robot_obs` models it), through the board-axis map (HARDWARE H3) |
| 50 voltage | CM-730 | ``--voltage`` (``--low-voltage-at``: ``--low-voltage``) |

Instructions: PING, READ, WRITE, SYNC WRITE, BULK READ (HARDWARE H5); a bad checksum is answered
with the checksum error bit, an unknown instruction with the instruction bit, a read past the
table with the range bit. Bulk read: the devices answer one after the other in the request's
order, a silent device stalls the rest. Wire time: a reply is done ``bytes × 10 µs`` (1 Mbps, 10
bits per byte) plus the device's return delay after the request's (or the previous reply's) last
byte; the replies to one instruction are written together when the last one is done. A port opened at another baud rate than 1,000,000 is not understood (its bytes are dropped).

Physics: the robot starts in the reference's phase-0 pose on plain ground, held still (an owner
holding it) until a servo's torque first goes on; from then the model's timestep is paced to the
wall clock (further than ``MAX_PHYSICS_LAG_S`` behind, it skips ahead, counted). ``--lockstep``
instead steps the physics by one control step (32 ms) at each sync write of goal positions, as
the env does: a walk through the bus that does not depend on the machine's load. The fault
options' times are seconds since the torque went on (of the simulation, in lockstep).

Faults: ``--missing ID`` (never answers), ``--silent-servo ID --after S`` (stops answering at S;
``--after-reads N`` instead: after answering N bulk reads, i.e. from the runtime's step N),
``--corrupt P`` (each status packet with odds P gets one byte flipped), ``--late P --late-ms MS``
(each status packet with odds P comes MS later), ``--push-at S`` (a forward push of
``--push-force`` N for ``--push-seconds`` on the torso: a fall), ``--low-voltage-at S``.

The first line of stdout is the device path (flushed). ``--state-out FILE`` writes, on exit
(SIGTERM, SIGINT or ``--seconds``), the registers, the packets received per instruction, the
wall-clock time the torso first tilted past 40° and the torso's path (rows of wall-clock time,
simulated time, x, y [m], yaw [rad], every 32 ms), as JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import select
import signal
import sys
import termios
import time
import tty
from collections import Counter, deque
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from lorm.hardware import constants as hw
from lorm.hardware import protocol as p1
from lorm.hardware.imu import board_from_torso
from lorm.robot.constants import CONTROL_DT
from lorm.sensors import accel_to_raw, angle_to_ticks, gyro_to_raw, ticks_to_angle

MAX_PHYSICS_LAG_S = 0.5  # [s] further behind the wall clock, the physics skips ahead (counted)
DRAIN_S = 0.1  # [s] at the stop, input is taken in until the line is quiet this long
IMU_WINDOW_S = 0.032  # [s] the IMU registers hold the sensors' mean over this (lorm.envs.robot_obs)
TRAJECTORY_DT = 0.032  # [s] of simulated time between two rows of the torso's path
TEMPERATURE_C = 35
WRITE_EARLY_S = 0.0005  # [s] a reply due this soon goes out now (a wake-up would cost more)


@dataclass(frozen=True)
class SimOptions:
    """The simulated robot's settings and faults (the module's docstring)."""

    servo: str = "webots"
    voltage: float = 12.0  # [V]
    return_delay_us: int = 0  # MX-28 register 5 × 2 µs
    missing: tuple[int, ...] = ()
    silent_servo: int | None = None
    silent_after: float = 0.0  # [s]
    silent_after_reads: int | None = None  # ... or after answering this many bulk reads
    corrupt: float = 0.0  # odds per status packet
    late: float = 0.0  # odds per status packet
    late_ms: float = 5.0
    push_at: float | None = None  # [s]
    push_force: float = 30.0  # [N], forward (torso +x)
    push_seconds: float = 0.3
    low_voltage_at: float | None = None
    low_voltage: float = 9.5  # [V]
    fall_tilt_deg: float = 40.0
    seed: int = 0
    state_out: str | None = None
    seconds: float | None = None  # serve this long (None: until SIGTERM / SIGINT)
    lockstep: bool = False  # each goal write steps the physics 32 ms (else: real time)
    baud: int = hw.BAUD_RATE
    devices: tuple[int, ...] = field(default=hw.DEVICE_IDS)

    def __post_init__(self):
        for dxl_id in (*self.missing, *(() if self.silent_servo is None else (self.silent_servo,))):
            if dxl_id not in hw.DEVICE_IDS:
                raise ValueError(f"device ID {dxl_id} is not on a Darwin-OP's bus; valid: 1-20 "
                                 f"(servos) and {hw.CM730_ID} (CM-730)")  # fmt: skip
        for name in ("corrupt", "late"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"--{name} {getattr(self, name)} must be odds in [0, 1]")
        if not 0 <= self.return_delay_us <= 508:
            raise ValueError(f"--return-delay-us {self.return_delay_us} must be in 0..508 "
                             "(register 5 × 2 µs, 0..254)")  # fmt: skip


class SimulatedRobot:
    """The register tables of the 21 devices on top of the MuJoCo model."""

    def __init__(self, options: SimOptions = SimOptions()):
        from lorm.reference.motion import load_reference
        from lorm.robot.model import RobotIndex, build_model
        from lorm.robot.servo import get_servo_model

        self.opt = options
        self.rng = np.random.default_rng(options.seed)
        self.servo = get_servo_model(options.servo)
        self.model, _ = build_model(servo=self.servo)
        self.data = mujoco.MjData(self.model)
        self.idx = RobotIndex(self.model)
        ref = load_reference(servo=options.servo)
        self.data.qpos[:] = ref.qpos[0]
        self.data.qvel[:] = 0.0
        mujoco.mj_forward(self.model, self.data)
        window = max(int(round(IMU_WINDOW_S / self.model.opt.timestep)), 1)
        self._imu_window: deque[np.ndarray] = deque(maxlen=window)
        self.gyro_slice = self.idx.sensor("gyro")
        self.accel_slice = self.idx.sensor("accel")
        self.started: float | None = None  # monotonic time of the first torque on
        self.started_wall: float | None = None
        self.tables: dict[int, bytearray] = {}
        for dxl_id in hw.SERVO_IDS:
            t = bytearray(hw.MX28_TABLE_SIZE)
            t[0:2] = hw.MX28_MODEL_NUMBER.to_bytes(2, "little")
            t[hw.ADDR_ID], t[hw.ADDR_BAUD] = dxl_id, 1
            t[hw.ADDR_RETURN_DELAY] = options.return_delay_us // 2
            t[hw.MX28_P_GAIN] = hw.MX28_FACTORY_P_GAIN
            t[hw.MX28_PRESENT_TEMPERATURE] = TEMPERATURE_C
            self.tables[dxl_id] = t
        cm = bytearray(hw.CM730_TABLE_SIZE)
        cm[0:2] = hw.CM730_MODEL_NUMBER.to_bytes(2, "little")
        cm[hw.ADDR_ID], cm[hw.ADDR_BAUD] = hw.CM730_ID, 1
        self.tables[hw.CM730_ID] = cm
        self._update_sensors()
        for dxl_id in hw.SERVO_IDS:  # goal = where it stands
            t = self.tables[dxl_id]
            t[hw.MX28_GOAL_POSITION : hw.MX28_GOAL_POSITION + 2] = t[36:38]
        self.steps = 0
        self.skipped_steps = 0
        self.packets: Counter = Counter()
        self.bytes_received = 0
        self.bytes_dropped_baud = 0
        self.fall_wall: float | None = None
        self.trajectory: list[list[float]] = []

    # --- time and faults -------------------------------------------------------------------------
    def since_start(self, now: float) -> float | None:
        """Seconds since the torque first went on: of the wall clock, or in lockstep of the
        simulation."""
        if self.started is None:
            return None
        return self.steps * self.model.opt.timestep if self.opt.lockstep else now - self.started

    def answers(self, dxl_id: int, now: float) -> bool:
        """Whether ``dxl_id`` is on the bus and answers now."""
        if dxl_id not in self.tables or dxl_id in self.opt.missing:
            return False
        if dxl_id == self.opt.silent_servo:
            t = self.since_start(now)
            reads = self.packets["BULK READ"]
            if self.opt.silent_after_reads is not None:
                if reads > self.opt.silent_after_reads:
                    return False
            elif t is not None and t >= self.opt.silent_after:
                return False
        if dxl_id != hw.CM730_ID and self.tables[hw.CM730_ID][hw.CM730_POWER] != 1:
            return False  # the servos have no power (HARDWARE H1)
        return True

    def voltage(self, now: float) -> float:
        t = self.since_start(now)
        if self.opt.low_voltage_at is not None and t is not None and t >= self.opt.low_voltage_at:
            return self.opt.low_voltage
        return self.opt.voltage

    # --- physics ---------------------------------------------------------------------------------
    def _apply_registers(self) -> None:
        m, d = self.model, self.data
        for k, dxl_id in enumerate(hw.SERVO_IDS):
            t = self.tables[dxl_id]
            on = t[hw.MX28_TORQUE_ENABLE] == 1
            kp = hw.kp_for_p_gain(t[hw.MX28_P_GAIN]) if on else 0.0
            kv = self.servo.kv if on else 0.0
            m.actuator_gainprm[k, 0] = kp
            m.actuator_biasprm[k, 1] = -kp
            m.actuator_biasprm[k, 2] = -kv
            goal = t[hw.MX28_GOAL_POSITION] | (t[hw.MX28_GOAL_POSITION + 1] << 8)
            d.ctrl[k] = float(ticks_to_angle(goal))

    def _update_sensors(self, now: float | None = None) -> None:
        d = self.data
        ticks = angle_to_ticks(d.qpos[self.idx.joint_qpos])
        volts = int(round(self.voltage(now or 0.0) / hw.VOLTAGE_UNIT))
        for k, dxl_id in enumerate(hw.SERVO_IDS):
            t = self.tables[dxl_id]
            t[hw.MX28_PRESENT_POSITION : hw.MX28_PRESENT_POSITION + 2] = int(ticks[k]).to_bytes(
                2, "little"
            )
            t[hw.MX28_PRESENT_VOLTAGE] = volts
        cm = self.tables[hw.CM730_ID]
        if self.started is None:  # held still: no rotation, the specific force is -gravity
            w = np.zeros(3)
            a = self.data.xmat[self.idx.torso].reshape(3, 3).T @ -self.model.opt.gravity
        elif self._imu_window:  # the mean over the last 32 ms, as a low-pass filtered IMU
            w, a = np.mean(self._imu_window, axis=0).reshape(2, 3)
        else:
            w, a = d.sensordata[self.gyro_slice], d.sensordata[self.accel_slice]
        gyro = board_from_torso("gyro", gyro_to_raw(w))
        accel = board_from_torso("accel", accel_to_raw(a))
        for addresses, values in ((hw.GYRO_ADDRESSES, gyro), (hw.ACCEL_ADDRESSES, accel)):
            for a, v in zip(addresses, values, strict=True):
                cm[a : a + 2] = int(v).to_bytes(2, "little")
        cm[hw.CM730_VOLTAGE] = volts

    def torso_tilt_deg(self) -> float:
        """The torso's true tilt from upright [deg] (its z axis against the world's)."""
        zz = self.data.xmat[self.idx.torso].reshape(3, 3)[2, 2]
        return float(np.degrees(np.arccos(np.clip(zz, -1.0, 1.0))))

    def _step(self, n: int) -> None:
        """``n`` physics steps, with the push, the IMU window, the path and the fall time."""
        dt = self.model.opt.timestep
        every = max(int(round(TRAJECTORY_DT / dt)), 1)
        for _ in range(n):
            t = self.steps * dt
            self._apply_registers()
            push = (
                self.opt.push_at is not None and 0 <= t - self.opt.push_at < self.opt.push_seconds
            )
            self.data.xfrc_applied[self.idx.torso, 0] = self.opt.push_force if push else 0.0
            mujoco.mj_step(self.model, self.data)
            self.steps += 1
            sd = self.data.sensordata
            self._imu_window.append(np.concatenate([sd[self.gyro_slice], sd[self.accel_slice]]))
            wall = time.time() if self.opt.lockstep else self.started_wall + t + dt
            if self.steps % every == 0:
                x, y = self.data.qpos[0:2]
                w, _, _, z = self.data.qpos[3:7]
                yaw = 2.0 * np.arctan2(z, w)
                self.trajectory.append([round(wall, 4), round(t + dt, 4), round(float(x), 5),
                                        round(float(y), 5), round(float(yaw), 5)])  # fmt: skip
            if self.fall_wall is None and self.torso_tilt_deg() > self.opt.fall_tilt_deg:
                self.fall_wall = wall

    def advance(self, now: float) -> float:
        """Step the physics up to ``now`` (real time); returns the time of the next step (inf
        while held, or in lockstep, where the goal writes step it)."""
        if self.started is None:
            return float("inf")
        if self.opt.lockstep:
            self._update_sensors(now)
            return float("inf")
        dt = self.model.opt.timestep
        due = int((now - self.started) / dt)
        if (due - self.steps) * dt > MAX_PHYSICS_LAG_S:
            self.skipped_steps += due - self.steps - 1
            self.steps = due - 1
        self._step(due - self.steps)
        self._update_sensors(now)
        return self.started + (self.steps + 1) * dt

    def _torque_written(self, now: float) -> None:
        if self.started is None and any(
            self.tables[i][hw.MX28_TORQUE_ENABLE] for i in hw.SERVO_IDS
        ):
            self.started = now
            self.started_wall = time.time()

    # --- packets ---------------------------------------------------------------------------------
    def _write(self, dxl_id: int, address: int, data: bytes, now: float) -> int:
        table = self.tables[dxl_id]
        if address + len(data) > len(table):
            return p1.ERR_RANGE
        table[address : address + len(data)] = data
        if dxl_id != hw.CM730_ID:
            self._torque_written(now)
        return 0

    def _read(self, dxl_id: int, address: int, length: int) -> tuple[int, bytes]:
        table = self.tables[dxl_id]
        if address + length > len(table):
            return p1.ERR_RANGE, b""
        return 0, bytes(table[address : address + length])

    def handle(self, packet: p1.Packet, now: float) -> list[bytes]:
        """The status packets ``packet`` gets, in the order they go on the wire."""
        self.packets[p1.INSTRUCTION_NAMES.get(packet.code, f"0x{packet.code:02X}")] += 1
        dxl_id, code, params = packet.dxl_id, packet.code, packet.params
        broadcast = dxl_id == hw.BROADCAST_ID
        if not packet.ok:
            if not broadcast and self.answers(dxl_id, now):
                return [p1.status_packet(dxl_id, p1.ERR_CHECKSUM)]
            return []
        if broadcast:
            if code == p1.SYNC_WRITE:
                try:
                    start, data = p1.parse_sync_write(params)
                except ValueError:
                    return []
                for target, values in data.items():
                    if self.answers(target, now):
                        self._write(target, start, values, now)
                goals = start <= hw.MX28_GOAL_POSITION < start + len(next(iter(data.values())))
                if self.opt.lockstep and self.started is not None and goals:
                    self._step(round(CONTROL_DT / self.model.opt.timestep))
                    self._update_sensors(now)
                return []
            if code == p1.BULK_READ:
                try:
                    requests = p1.parse_bulk_read(params)
                except ValueError:
                    return []
                replies = []
                for target, address, length in requests:
                    if not self.answers(target, now):
                        break  # the chain stalls at a silent device (HARDWARE H5)
                    error, data = self._read(target, address, length)
                    replies.append(p1.status_packet(target, error, data))
                return replies
            return []
        if not self.answers(dxl_id, now):
            return []
        if code == p1.PING:
            return [p1.status_packet(dxl_id, 0)]
        if code == p1.READ and len(params) == 2:
            error, data = self._read(dxl_id, params[0], params[1])
            return [p1.status_packet(dxl_id, error, data)]
        if code == p1.WRITE and len(params) >= 2:
            return [p1.status_packet(dxl_id, self._write(dxl_id, params[0], params[1:], now))]
        return [p1.status_packet(dxl_id, p1.ERR_INSTRUCTION)]

    def return_delay_s(self, dxl_id: int) -> float:
        return self.tables[dxl_id][hw.ADDR_RETURN_DELAY] * hw.RETURN_DELAY_UNIT_S

    def damage(self, reply: bytes) -> tuple[bytes, float]:
        """The fault options on one status packet: (bytes as sent, extra delay [s])."""
        extra = self.opt.late_ms * 1e-3 if self.rng.random() < self.opt.late else 0.0
        if self.rng.random() < self.opt.corrupt:
            b = bytearray(reply)
            i = int(self.rng.integers(2, len(b)))
            b[i] ^= 1 << int(self.rng.integers(0, 8))
            reply = bytes(b)
            self.packets["corrupted replies"] += 1
        return reply, extra

    def state(self) -> dict:
        """Registers, counters and the torso's path, for ``--state-out``."""
        servos = {}
        for dxl_id in hw.SERVO_IDS:
            t = self.tables[dxl_id]
            servos[str(dxl_id)] = {
                "torque_enable": t[hw.MX28_TORQUE_ENABLE], "p_gain": t[hw.MX28_P_GAIN],
                "goal_position": t[30] | (t[31] << 8), "present_position": t[36] | (t[37] << 8),
            }  # fmt: skip
        cm = self.tables[hw.CM730_ID]
        return {
            "servos": servos, "cm730": {"power": cm[hw.CM730_POWER], "voltage": cm[50] / 10},
            "packets": dict(self.packets), "bytes_received": self.bytes_received,
            "bytes_dropped_baud": self.bytes_dropped_baud, "physics_steps": self.steps,
            "skipped_steps": self.skipped_steps, "started_wall": self.started_wall,
            "fall_wall": self.fall_wall, "torso_tilt_deg": self.torso_tilt_deg(),
            "trajectory": self.trajectory,
        }  # fmt: skip


class _Stopped(Exception):
    pass


def serve(robot: SimulatedRobot, out=sys.stdout) -> dict:
    """Serve ``robot`` on a new pseudo-terminal until SIGTERM, SIGINT or ``seconds``; prints the
    device path first. Returns the final state (also written to ``state_out``)."""
    master, slave = os.openpty()
    tty.setraw(slave)
    tty.setraw(master)
    path = os.ttyname(slave)
    print(path, file=out, flush=True)
    wanted_speed = getattr(termios, f"B{robot.opt.baud}", None)
    stop = {"flag": False}

    def on_signal(signum, frame):
        stop["flag"] = True

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    reader = p1.PacketReader()
    queue: deque[tuple[float, bytes]] = deque()
    end = None if robot.opt.seconds is None else time.monotonic() + robot.opt.seconds
    try:
        while not stop["flag"]:
            now = time.monotonic()
            if end is not None and now >= end:
                break
            next_step = robot.advance(now)
            wake = min(next_step, queue[0][0] if queue else now + 0.05, now + 0.05)
            try:
                ready, _, _ = select.select([master], [], [], max(wake - now, 0.0))
            except InterruptedError:
                continue
            now = time.monotonic()
            if ready:
                try:
                    data = os.read(master, 4096)
                except OSError:
                    data = b""
                robot.bytes_received += len(data)
                if data and termios.tcgetattr(slave)[4] != wanted_speed:
                    robot.bytes_dropped_baud += len(data)  # another baud rate: noise to us
                    data = b""
                if data:
                    robot.advance(now)
                    for packet in reader.feed(data):
                        # The replies to one instruction go out in one write, when the last of
                        # them has crossed the wire.
                        t = now if not queue else max(now, queue[-1][0])
                        t += (len(packet.params) + 6) * hw.BYTE_TIME_S
                        chain = bytearray()
                        for reply in robot.handle(packet, now):
                            t += robot.return_delay_s(reply[2]) + len(reply) * hw.BYTE_TIME_S
                            reply, extra = robot.damage(reply)
                            t += extra
                            chain += reply
                        if chain:
                            queue.append((t, bytes(chain)))
            while queue and queue[0][0] <= time.monotonic() + WRITE_EARLY_S:
                os.write(master, queue.popleft()[1])
        _drain(robot, master, reader)
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
        state = robot.state()
        if robot.opt.state_out:
            Path(robot.opt.state_out).write_text(json.dumps(state))
        os.close(master)
        os.close(slave)
    return state


def _drain(robot: SimulatedRobot, master: int, reader: p1.PacketReader) -> None:
    """Take in what was sent before the stop (a last torque-off write may still be in the
    pseudo-terminal's buffer when SIGTERM comes), without answering."""
    while select.select([master], [], [], DRAIN_S)[0]:
        try:
            data = os.read(master, 4096)
        except OSError:
            return
        if not data:
            return
        robot.bytes_received += len(data)
        for packet in reader.feed(data):
            robot.handle(packet, time.monotonic())


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``lorm robot sim``."""
    d = SimOptions()
    p.add_argument("--servo", default=d.servo, help="servo model of the simulation (default "
                   f"{d.servo}; see lorm.robot.servo)")  # fmt: skip
    p.add_argument(
        "--voltage", type=float, default=d.voltage, help="supply voltage [V] (default 12)"
    )
    p.add_argument(
        "--return-delay-us",
        type=int,
        default=d.return_delay_us,
        help="the MX-28s' return delay [µs] (register 5 × 2 µs; default 0, factory 500)",
    )
    p.add_argument(
        "--missing",
        type=int,
        action="append",
        default=[],
        metavar="ID",
        help="a device that is not on the bus (repeatable; default: none)",
    )
    p.add_argument(
        "--silent-servo",
        type=int,
        metavar="ID",
        help="a device that stops answering (default: none)",
    )
    p.add_argument(
        "--after",
        type=float,
        default=0.0,
        metavar="S",
        help="... S seconds after the torque first went on (default 0)",
    )
    p.add_argument(
        "--after-reads",
        type=int,
        metavar="N",
        help="... or after answering N bulk reads: from the runtime's step N, whatever the "
        "machine's speed (default: --after)",
    )
    p.add_argument(
        "--corrupt",
        type=float,
        default=0.0,
        metavar="P",
        help="odds of a status packet with a flipped bit (default 0)",
    )
    p.add_argument(
        "--late",
        type=float,
        default=0.0,
        metavar="P",
        help="odds of a status packet that comes --late-ms late (default 0)",
    )
    p.add_argument("--late-ms", type=float, default=d.late_ms, help="[ms] (default 5)")
    p.add_argument(
        "--push-at",
        type=float,
        metavar="S",
        help="push the torso forward at S s (default: no push)",
    )
    p.add_argument("--push-force", type=float, default=d.push_force, help="[N] (default 30)")
    p.add_argument("--push-seconds", type=float, default=d.push_seconds, help="[s] (default 0.3)")
    p.add_argument(
        "--low-voltage-at",
        type=float,
        metavar="S",
        help="the supply drops to --low-voltage at S s (default: never)",
    )
    p.add_argument("--low-voltage", type=float, default=d.low_voltage, help="[V] (default 9.5)")
    p.add_argument("--seed", type=int, default=d.seed, help="of the fault draws (default 0)")
    p.add_argument(
        "--seconds",
        type=float,
        help="serve this long, then exit (default: until SIGTERM or Ctrl-C)",
    )
    p.add_argument(
        "--lockstep",
        action="store_true",
        help="each sync write of goal positions steps the physics by 32 ms, instead of real "
        "time: a walk independent of the machine's load",
    )
    p.add_argument(
        "--state-out",
        metavar="FILE.json",
        help="write registers and counters as JSON on exit (default: none)",
    )


def options_from_args(args) -> SimOptions:
    return SimOptions(
        servo=args.servo, voltage=args.voltage, return_delay_us=args.return_delay_us,
        missing=tuple(args.missing), silent_servo=args.silent_servo, silent_after=args.after,
        silent_after_reads=args.after_reads,
        corrupt=args.corrupt, late=args.late, late_ms=args.late_ms, push_at=args.push_at,
        push_force=args.push_force, push_seconds=args.push_seconds,
        low_voltage_at=args.low_voltage_at, low_voltage=args.low_voltage, seed=args.seed,
        state_out=args.state_out, seconds=args.seconds, lockstep=args.lockstep,
    )  # fmt: skip
