"""The Darwin-OP's Dynamixel bus through ROBOTIS's ``dynamixel-sdk`` (extra ``lorm[robot]``):
open the port, power the servos through the CM-730, one bulk read and one sync write per control
step, every failure named by device (HARDWARE H1-H6).

| per step | instruction | what |
|---|---|---|
| read | BULK READ | the 20 present positions (2 bytes from address 36), the CM-730's gyro, accelerometer and voltage (13 bytes from address 38) |
| write | SYNC WRITE | D, I, P, reserved, goal position (6 bytes from address 26) of the 20 servos |

Outside the loop (``check``, power on, the start), pings, reads and writes take the SDK's own
timeout and are tried ``STARTUP_ATTEMPTS`` (3) times before a device counts as missing.

Timeouts: the SDK's own packet timeout is at least 34 ms (HARDWARE H6), longer than a control
step, so every read here sets its own: ``reply_timeout_s`` after the previous device's status
packet (plus the reply's wire time and the device's return delay). A device that fails in a step's
bulk read is asked again in a second bulk read of the devices not read yet (``retries`` per step):
a corrupt packet is so retried, a device that times out twice in one step is missing for that step.

Errors: :class:`PortError` (no such port, not a serial port, a baud rate the SDK does not offer),
:class:`NotADynamixelBus` (no CM-730 answers a ping), :class:`DeviceError` (a named device failed).
"""

from __future__ import annotations

import os
import select
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lorm.hardware import constants as hw
from lorm.hardware.constants import device_name

STARTUP_ATTEMPTS = 3  # pings, reads and writes outside the loop (check, power on) are retried
REPLY_TIMEOUT_S = 0.003  # per device in a step's bulk read, after the previous status packet
STEP_RETRIES = 2  # extra bulk reads per step for the devices not read yet
MAX_LATENCY_TIMER_MS = 2  # an FTDI latency timer above this costs a control step per read


class BusError(Exception):
    """A failure on the Dynamixel bus."""


class PortError(BusError):
    """The port cannot be used: no such device, not a serial port, an unsupported baud rate."""


class NotADynamixelBus(BusError):
    """Nothing on the port answers as a Darwin-OP's CM-730 (ID 200)."""


class DeviceError(BusError):
    """A device failed; ``dxl_id`` names it."""

    def __init__(self, dxl_id: int, what: str):
        super().__init__(f"{device_name(dxl_id)}: {what}")
        self.dxl_id = dxl_id
        self.what = what


def _sdk():
    try:
        import dynamixel_sdk
    except ImportError:
        raise PortError(
            "lorm robot needs ROBOTIS's dynamixel-sdk: pip install 'lorm[robot]'"
        ) from None
    return dynamixel_sdk


def _waiting_port_class(sdk):
    """The SDK's PortHandler, but a read that finds no bytes waits for them with select() (up to
    the packet's timeout) instead of polling in a loop: the SDK's reads keep a core busy while
    they wait (HARDWARE H6), which on a small robot computer, or beside a simulated robot on the
    same machine, takes the time the other side needs to answer."""

    class WaitingPortHandler(sdk.PortHandler):
        def readPort(self, length):
            if self.ser.in_waiting == 0:
                left_ms = self.packet_timeout - self.getTimeSinceStart()
                if left_ms > 0:
                    select.select([self.ser.fileno()], [], [], left_ms / 1e3)
            return self.ser.read(length)

    return WaitingPortHandler


def latency_timer_ms(port: str) -> int | None:
    """The FTDI USB adapter's latency timer [ms] of a ``/dev/ttyUSBn`` port (None where the port
    has none: a pseudo-terminal, another adapter)."""
    name = Path(os.path.realpath(port)).name
    path = Path("/sys/bus/usb-serial/devices") / name / "latency_timer"
    try:
        return int(path.read_text().strip())
    except (OSError, ValueError):
        return None


@dataclass
class BusCounters:
    """What went wrong on the bus so far (all runs of one :class:`Bus`)."""

    bulk_reads: int = 0
    retries: int = 0  # extra bulk reads
    timeouts: int = 0  # device replies that did not come
    corrupt: int = 0  # device replies with a wrong checksum or length
    sync_writes: int = 0

    def as_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass
class StepRead:
    """One step's sensors. Raw register values: ``ticks`` (20,) in servo-ID order (the last good
    value where a servo was missing this step), ``gyro_board`` and ``accel_board`` (3,) counts of
    board channels X, Y, Z, ``voltage`` [V]. ``missing``: the IDs with no reply this step;
    ``errors``: ID -> the error byte of a status packet that had error bits set."""

    ticks: np.ndarray
    gyro_board: np.ndarray
    accel_board: np.ndarray
    voltage: float
    missing: tuple[int, ...] = ()
    errors: dict[int, int] = field(default_factory=dict)
    bulk_reads: int = 1
    bus_time_s: float = 0.0


class Bus:
    """The Darwin-OP's bus on ``port`` at ``baud``. ``open()`` raises :class:`PortError`,
    :class:`NotADynamixelBus`; the rest raise :class:`DeviceError`."""

    def __init__(
        self, port: str, baud: int = hw.BAUD_RATE, reply_timeout_s: float = REPLY_TIMEOUT_S,
        retries: int = STEP_RETRIES,
    ):  # fmt: skip
        self.port_name = port
        self.baud = baud
        self.reply_timeout_s = reply_timeout_s
        self.retries = retries
        self.counters = BusCounters()
        self.sdk = _sdk()
        self.port = None
        self.ph = self.sdk.PacketHandler(hw.PROTOCOL)
        self._ticks = np.full(len(hw.SERVO_IDS), hw.ENCODER_CENTRE, dtype=np.int64)
        self._cm730 = bytes(hw.CM730_READ_LENGTH)
        self._return_delay_s = {i: 0.0 for i in hw.DEVICE_IDS}
        self.given_up: set[int] = set()  # devices not read any more (missing in every step)

    # --- port ------------------------------------------------------------------------------------
    def open(self) -> None:
        """Open the port, refusing a missing path, a non-serial file and a baud rate the SDK does
        not offer (PortError); does not send anything."""
        if not os.path.exists(self.port_name):
            raise PortError(f"--port {self.port_name}: no such device")
        port = _waiting_port_class(self.sdk)(self.port_name)
        if port.getCFlagBaud(self.baud) <= 0:
            raise PortError(f"--baud {self.baud} is not a baud rate of the Dynamixel SDK; the "
                            f"Darwin-OP's CM-730 runs at {hw.BAUD_RATE}")  # fmt: skip
        try:
            port.baudrate = self.baud
            ok = port.openPort()
        except Exception as exc:  # pyserial: SerialException, OSError (ENOTTY, EACCES)
            msg = f"--port {self.port_name}: cannot open it as a serial port: {exc}"
            raise PortError(msg) from None
        if not ok:
            raise PortError(f"--port {self.port_name}: cannot open it at {self.baud} baud")
        self.port = port

    def close(self) -> None:
        if self.port is not None and self.port.is_open:
            self.port.closePort()
        self.port = None

    def __enter__(self) -> Bus:
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _check(self, dxl_id: int, result: int, error: int, what: str) -> None:
        if result != self.sdk.COMM_SUCCESS:
            raise DeviceError(dxl_id, f"{what}: {self.ph.getTxRxResult(result)}")
        if error:
            raise DeviceError(dxl_id, f"{what}: {self.ph.getRxPacketError(error)}")

    # --- startup ---------------------------------------------------------------------------------
    def ping(self, dxl_id: int) -> tuple[int | None, int]:
        """(model number, error byte) of ``dxl_id``, or (None, 0) if it does not answer
        ``STARTUP_ATTEMPTS`` pings."""
        for _ in range(STARTUP_ATTEMPTS):
            model, result, error = self.ph.ping(self.port, dxl_id)
            if result == self.sdk.COMM_SUCCESS:
                return model, error
        return None, 0

    def find_cm730(self) -> None:
        """Ping the CM-730, raising NotADynamixelBus if it does not answer as one."""
        model, _ = self.ping(hw.CM730_ID)
        if model is None:
            raise NotADynamixelBus(
                f"--port {self.port_name}: no CM-730 (ID {hw.CM730_ID}) answers a ping at "
                f"{self.baud} baud: not a Darwin-OP's Dynamixel bus, or the wrong --baud (the "
                f"CM-730 runs at {hw.BAUD_RATE})"
            )
        if model != hw.CM730_MODEL_NUMBER:
            raise NotADynamixelBus(
                f"--port {self.port_name}: ID {hw.CM730_ID} answers with model number {model}, "
                f"not the CM-730's {hw.CM730_MODEL_NUMBER}"
            )

    def read(self, dxl_id: int, address: int, length: int) -> bytes:
        """``length`` bytes from ``address`` of ``dxl_id`` (READ), or DeviceError."""
        for _ in range(STARTUP_ATTEMPTS):
            data, result, error = self.ph.readTxRx(self.port, dxl_id, address, length)
            if result == self.sdk.COMM_SUCCESS:
                break
        self._check(dxl_id, result, error, f"read of {length} bytes at address {address}")
        return bytes(data)

    def write1(self, dxl_id: int, address: int, value: int) -> None:
        """Write one byte (WRITE, with its status packet), or DeviceError."""
        for _ in range(STARTUP_ATTEMPTS):
            result, error = self.ph.write1ByteTxRx(self.port, dxl_id, address, value)
            if result == self.sdk.COMM_SUCCESS:
                break
        self._check(dxl_id, result, error, f"write of {value} to address {address}")

    def power_on(self, wait_s: float = hw.POWER_ON_WAIT_S) -> None:
        """Switch the servos' power on through the CM-730 (address 24 = 1), then wait."""
        self.write1(hw.CM730_ID, hw.CM730_POWER, 1)
        time.sleep(wait_s)

    def read_return_delays(self) -> dict[int, float]:
        """Each device's return delay [s] (address 5), kept for the step's reply timeouts."""
        for dxl_id in hw.DEVICE_IDS:
            value = self.read(dxl_id, hw.ADDR_RETURN_DELAY, 1)[0]
            self._return_delay_s[dxl_id] = value * hw.RETURN_DELAY_UNIT_S
        return dict(self._return_delay_s)

    # --- every step ------------------------------------------------------------------------------
    def sync_write(self, start: int, length: int, data: dict[int, list[int]]) -> None:
        """One SYNC WRITE to the broadcast ID (no status packets)."""
        group = self.sdk.GroupSyncWrite(self.port, self.ph, start, length)
        for dxl_id, values in data.items():
            group.addParam(dxl_id, list(values))
        try:
            result = group.txPacket()
        except OSError as exc:
            raise BusError(f"--port {self.port_name} failed: {exc}") from None
        self.counters.sync_writes += 1
        if result != self.sdk.COMM_SUCCESS:
            raise BusError(f"sync write failed: {self.ph.getTxRxResult(result)}")

    def set_torque(self, on: bool) -> None:
        """Torque enable (address 24) of all 20 servos in one sync write."""
        self.sync_write(hw.MX28_TORQUE_ENABLE, 1, {i: [int(on)] for i in hw.SERVO_IDS})

    def write_goals(self, ticks: np.ndarray, p_gain: int) -> None:
        """The 20 goal positions [ticks] and P gains in one sync write of D, I, P, reserved, goal
        from address 26 (as the framework writes them, HARDWARE H4); D = I = 0."""
        ticks = np.asarray(ticks, dtype=np.int64)
        data = {}
        for k, dxl_id in enumerate(hw.SERVO_IDS):
            t = int(ticks[k])
            data[dxl_id] = [0, 0, int(p_gain), 0, t & 0xFF, t >> 8]
        self.sync_write(hw.SYNC_WRITE_START, hw.SYNC_WRITE_LENGTH, data)

    def _request(self, dxl_id: int) -> tuple[int, int]:
        if dxl_id == hw.CM730_ID:
            return hw.CM730_READ_START, hw.CM730_READ_LENGTH
        return hw.SERVO_READ_START, hw.SERVO_READ_LENGTH

    def _bulk(self, ids: list[int]) -> dict[int, tuple[int, bytes | None, int]]:
        """One BULK READ of ``ids``: ID -> (SDK result, data, error byte), in request order; the
        devices after one that timed out are not waited for (the chain stalls, HARDWARE H5).

        The SDK's GroupBulkRead.txPacket() is broken on Protocol 1.0 from dynamixel-sdk 3.8.2
        to 4.1.0 (it passes a fourth argument that Protocol1PacketHandler.bulkReadTx does not
        take: TypeError, HARDWARE H6), so this builds the parameters with GroupBulkRead.makeParam,
        sends them with the handler's bulkReadTx and reads each reply with readRx."""
        group = self.sdk.GroupBulkRead(self.port, self.ph)
        for dxl_id in ids:
            group.addParam(dxl_id, *self._request(dxl_id))
        group.makeParam()
        result = self.ph.bulkReadTx(self.port, group.param, 3 * len(ids))
        self.counters.bulk_reads += 1
        if result != self.sdk.COMM_SUCCESS:
            raise BusError(f"bulk read could not be sent: {self.ph.getTxRxResult(result)}")
        request_time = (7 + 3 * len(ids)) * hw.BYTE_TIME_S
        out = {}
        for n, dxl_id in enumerate(ids):
            length = self._request(dxl_id)[1]
            wait = self.reply_timeout_s + (length + 6) * hw.BYTE_TIME_S
            wait += self._return_delay_s[dxl_id] + (request_time if n == 0 else 0.0)
            self.port.setPacketTimeoutMillis(wait * 1e3)
            data, result, error = self.ph.readRx(self.port, dxl_id, length)
            out[dxl_id] = (result, bytes(data) if result == self.sdk.COMM_SUCCESS else None, error)
            if result == self.sdk.COMM_RX_TIMEOUT:
                self.counters.timeouts += 1
                break
            if result != self.sdk.COMM_SUCCESS:
                self.counters.corrupt += 1
        return out

    def read_step(self) -> StepRead:
        """The step's bulk read, with up to ``retries`` more for the devices not read."""
        try:
            return self._read_step()
        except OSError as exc:  # pyserial's SerialException: the adapter went away
            raise BusError(f"--port {self.port_name} failed: {exc}") from None

    def _read_step(self) -> StepRead:
        start = time.perf_counter()
        pending = [i for i in hw.DEVICE_IDS if i not in self.given_up]
        timed_out: set[int] = set()
        missing: list[int] = []
        errors: dict[int, int] = {}
        reads = 0
        while pending and reads <= self.retries:
            if reads:
                self.counters.retries += 1
            replies = self._bulk(pending)
            reads += 1
            left = []
            for dxl_id in pending:
                result, data, error = replies.get(dxl_id, (None, None, 0))
                if data is not None:
                    if error:
                        errors[dxl_id] = error
                    self._store(dxl_id, data)
                elif result == self.sdk.COMM_RX_TIMEOUT and dxl_id in timed_out:
                    missing.append(dxl_id)  # silent twice this step
                else:
                    if result == self.sdk.COMM_RX_TIMEOUT:
                        timed_out.add(dxl_id)
                    left.append(dxl_id)
            pending = left
        missing.extend(pending)
        missing.extend(self.given_up)
        gyro, accel, voltage = self._imu()
        return StepRead(self._ticks.copy(), gyro, accel, voltage, tuple(sorted(missing)), errors,
                        reads, time.perf_counter() - start)  # fmt: skip

    def _store(self, dxl_id: int, data: bytes) -> None:
        if dxl_id == hw.CM730_ID:
            self._cm730 = data
        else:
            self._ticks[dxl_id - 1] = data[0] | (data[1] << 8)

    def _imu(self) -> tuple[np.ndarray, np.ndarray, float]:
        d = self._cm730
        base = hw.CM730_READ_START

        def word(address: int) -> int:
            i = address - base
            return d[i] | (d[i + 1] << 8)

        gyro = np.array([word(a) for a in hw.GYRO_ADDRESSES], dtype=np.int64)
        accel = np.array([word(a) for a in hw.ACCEL_ADDRESSES], dtype=np.int64)
        return gyro, accel, d[hw.CM730_VOLTAGE - base] * hw.VOLTAGE_UNIT

    def has_cm730_data(self) -> bool:
        """Whether the CM-730 has answered a step's bulk read yet."""
        return any(self._cm730)
