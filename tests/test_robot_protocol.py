"""lorm.hardware without a robot or a simulation: the Protocol 1.0 codec against packets worked out
by hand (docs/HARDWARE.md H5), the SDK's packets (through our bulk-read workaround) against the
codec, the IMU's board axes, the P gain, and the simulated robot's register answers."""

from __future__ import annotations

import os
import tty

import numpy as np
import pytest

pytest.importorskip("dynamixel_sdk")

from lorm.hardware import constants as hw  # noqa: E402
from lorm.hardware import protocol as p1  # noqa: E402
from lorm.hardware.imu import board_from_torso, tilt_deg, torso_from_board  # noqa: E402


# --- the codec, against bytes worked out by hand -----------------------------------------------
def test_ping_packet_is_the_emanual_example():
    # e-manual Protocol 1.0: PING of ID 1 is FF FF 01 02 01 FB, its status FF FF 01 02 00 FC.
    assert p1.instruction_packet(1, p1.PING) == bytes.fromhex("FFFF010201FB")
    assert p1.status_packet(1, 0) == bytes.fromhex("FFFF010200FC")


def test_read_packet_by_hand():
    # READ 1 byte at 0x2B (temperature) of ID 1: ~(01 + 04 + 02 + 2B + 01) = ~0x33 = 0xCC.
    assert p1.instruction_packet(1, p1.READ, [0x2B, 0x01]) == bytes.fromhex("FFFF0104022B01CC")
    # Its status with 0x20 (32 °C): ~(01 + 03 + 00 + 20) = ~0x24 = 0xDB.
    assert p1.status_packet(1, 0, [0x20]) == bytes.fromhex("FFFF01030020DB")


def test_sync_write_packet_by_hand():
    # Goal position (30, 2 bytes) of ID 1 = 0x0010 and ID 2 = 0x0220 to the broadcast ID:
    # params 1E 02 01 10 00 02 20 02, LEN 10, sum FE+0A+83+1E+02+01+10+00+02+20+02 = 0x1E0,
    # checksum ~0xE0 = 0x1F.
    params = p1.sync_write_params(30, 2, {1: [0x10, 0x00], 2: [0x20, 0x02]})
    assert params == bytes.fromhex("1E02011000022002")
    packet = p1.instruction_packet(hw.BROADCAST_ID, p1.SYNC_WRITE, params)
    assert packet == bytes.fromhex("FFFFFE0A831E020110000220021F")
    assert p1.parse_sync_write(params) == (30, {1: b"\x10\x00", 2: b"\x20\x02"})


def test_bulk_read_params_and_duplicates():
    params = p1.bulk_read_params([(1, 36, 2), (200, 38, 13)])
    assert params == bytes.fromhex("000201240DC826")
    # A later duplicate of an ID is ignored (HARDWARE H5).
    assert p1.parse_bulk_read(params + bytes((4, 1, 30))) == [(1, 36, 2), (200, 38, 13)]
    with pytest.raises(ValueError):
        p1.parse_bulk_read(bytes((1, 2, 1, 36)))  # must start with 0x00


def test_reader_splits_resyncs_and_flags_bad_checksums():
    good = p1.status_packet(3, p1.ERR_OVERHEAT, [1, 2])
    bad = bytearray(p1.status_packet(4, 0, [7]))
    bad[-1] ^= 0xFF
    stream = b"\x00\x13" + good + bytes(bad) + b"\xff"
    reader = p1.PacketReader()
    got = reader.feed(stream[:5]) + reader.feed(stream[5:])
    assert [(p.dxl_id, p.code, p.params, p.ok) for p in got] == [
        (3, p1.ERR_OVERHEAT, b"\x01\x02", True), (4, 0, b"\x07", False)]  # fmt: skip
    assert reader.dropped == 2
    assert p1.error_text(p1.ERR_OVERHEAT | p1.ERR_OVERLOAD) == "overheating, overload"


# --- the SDK's bytes, through the bus layer, against the codec ---------------------------------
@pytest.fixture
def pty_bus():
    from lorm.hardware.bus import Bus

    master, slave = os.openpty()
    tty.setraw(slave)
    bus = Bus(os.ttyname(slave), reply_timeout_s=0.001, retries=0)
    bus.open()
    yield bus, master
    bus.close()
    os.close(master)
    os.close(slave)


def _sent(master) -> list[p1.Packet]:
    import select

    data = b""
    while select.select([master], [], [], 0.05)[0]:
        data += os.read(master, 4096)
    return p1.PacketReader().feed(data)


def test_step_bulk_read_is_one_protocol1_bulk_read_of_all_21(pty_bus):
    # The SDK's GroupBulkRead.txPacket() raises TypeError on Protocol 1.0 (HARDWARE H6); the
    # workaround must still send one correct BULK READ: 20 positions, then the CM-730's block.
    bus, master = pty_bus
    read = bus.read_step()  # nobody answers: every device missing
    (packet,) = _sent(master)
    assert packet.ok and packet.dxl_id == hw.BROADCAST_ID and packet.code == p1.BULK_READ
    expected = [(i, 36, 2) for i in range(1, 21)] + [(200, 38, 13)]
    assert p1.parse_bulk_read(packet.params) == expected
    assert read.missing == (1,) or set(read.missing) == set(hw.DEVICE_IDS)


def test_step_write_is_one_sync_write_of_gains_and_goals(pty_bus):
    bus, master = pty_bus
    ticks = np.arange(20) * 100 + 100
    bus.write_goals(ticks, p_gain=251)
    (packet,) = _sent(master)
    assert packet.ok and packet.code == p1.SYNC_WRITE and packet.dxl_id == hw.BROADCAST_ID
    start, data = p1.parse_sync_write(packet.params)
    assert start == 26 and sorted(data) == list(range(1, 21))
    for k, dxl_id in enumerate(range(1, 21)):
        d, i, p, _, lo, hi = data[dxl_id]
        assert (d, i, p) == (0, 0, 251) and lo | hi << 8 == ticks[k]


def test_a_bulk_read_stalled_by_a_silent_device_is_retried_past_it():
    # Replies for 1..4 only: device 5 is silent, so 6..200 never answer in the first read; the
    # retry asks 5.. again (5 silent twice: missing) and then 6.., which answer.
    import threading

    from lorm.hardware.bus import Bus

    master, slave = os.openpty()
    tty.setraw(slave)
    bus = Bus(os.ttyname(slave), reply_timeout_s=0.02, retries=2)
    bus.open()
    requests = []

    def responder():
        reader = p1.PacketReader()
        while len(requests) < 3:
            for packet in reader.feed(os.read(master, 4096)):
                asked = p1.parse_bulk_read(packet.params)
                requests.append([a[0] for a in asked])
                out = b""
                for dxl_id, _, length in asked:
                    if dxl_id == 5:
                        break
                    out += p1.status_packet(dxl_id, 0, bytes([dxl_id, 8] + [0] * (length - 2)))
                os.write(master, out)

    t = threading.Thread(target=responder, daemon=True)
    t.start()
    read = bus.read_step()
    t.join(5)
    bus.close()
    os.close(master)
    os.close(slave)
    assert read.missing == (5,)
    assert requests[0] == list(hw.DEVICE_IDS)
    assert requests[1][0] == 5 and requests[2] == [i for i in hw.DEVICE_IDS if i > 5]
    assert read.ticks[0] == 1 | 8 << 8 and read.ticks[19] == 20 | 8 << 8
    assert bus.counters.retries == 2 and bus.counters.timeouts == 2


# --- IMU axes, P gain ----------------------------------------------------------------------------
def test_board_axes_follow_the_framework_fall_rule():
    from lorm.sensors import accel_to_raw

    upright = accel_to_raw([0.0, 0.0, 9.81])
    board = board_from_torso("accel", upright)
    assert board[1] == 512 and board[2] == upright[2]  # ACCEL_Y is fore-aft, ACCEL_Z up
    # Lying face down: gravity along the torso's -x, the framework's "fallen forward" ACCEL_Y < 390.
    forward = board_from_torso("accel", accel_to_raw([-9.81, 0.0, 0.0]))
    assert forward[1] < 390 and abs(tilt_deg([-9.81, 0.0, 0.0]) - 90) < 1
    back = board_from_torso("accel", accel_to_raw([9.81, 0.0, 0.0]))
    assert back[1] > 580
    # Gyro: board X, Y are the negated roll and pitch rates (the Webots mounting, 180° about z).
    assert list(board_from_torso("gyro", [600, 500, 530])) == [424, 524, 530]
    for sensor in ("gyro", "accel"):
        raw = np.array([100, 700, 512])
        assert list(torso_from_board(sensor, board_from_torso(sensor, raw))) == list(raw)


def test_p_gain_matches_the_model_kp():
    # 8 × 50 N·m/rad × 2π/4096 rad × 1023 / 2.5 N·m = 251.1 (HARDWARE H4).
    assert hw.p_gain_for_kp(50.0) == 251
    assert hw.p_gain_for_kp(20.0) == 100
    assert abs(hw.kp_for_p_gain(32) - 6.37) < 0.01
    assert hw.p_gain_for_kp(1e6) == hw.MX28_GAIN_MAX
    with pytest.raises(ValueError):
        hw.p_gain_for_kp(0.0)


# --- the simulated robot's registers, without the pseudo-terminal --------------------------------
def test_simulated_devices_answer_as_a_darwin_op():
    from lorm.hardware.sim import SimOptions, SimulatedRobot

    robot = SimulatedRobot(SimOptions(missing=(7,)))

    def ask(dxl_id, code, params=b"", now=0.0):
        replies = robot.handle(p1.Packet(dxl_id, code, bytes(params)), now)
        return [p1.PacketReader().feed(r)[0] for r in replies]

    (cm,) = ask(200, p1.READ, [0, 2])
    assert cm.params == bytes((0x00, 0x73)) and cm.code == 0
    assert ask(1, p1.PING) == []  # no servo power yet (HARDWARE H1)
    assert ask(200, p1.WRITE, [24, 1])[0].code == 0
    assert ask(1, p1.READ, [0, 2])[0].params == bytes((29, 0))
    assert ask(7, p1.PING) == []  # missing
    assert ask(1, p1.READ, [70, 10])[0].code == p1.ERR_RANGE
    assert ask(1, 0x55)[0].code == p1.ERR_INSTRUCTION
    assert robot.handle(p1.Packet(1, p1.PING, b"", ok=False), 0.0)[0][4] == p1.ERR_CHECKSUM
    # The bulk read chain stops at the missing servo 7.
    replies = robot.handle(p1.Packet(254, p1.BULK_READ, p1.bulk_read_params(
        [(i, 36, 2) for i in range(1, 21)] + [(200, 38, 13)])), 0.0)  # fmt: skip
    assert [r[2] for r in replies] == [1, 2, 3, 4, 5, 6]
    # Torque on starts the physics; the goal register drives the actuator with kp from P.
    robot.handle(p1.Packet(254, p1.SYNC_WRITE, p1.sync_write_params(
        28, 1, {i: [251] for i in range(1, 21)})), 0.0)  # fmt: skip
    assert robot.started is None
    robot.handle(p1.Packet(254, p1.SYNC_WRITE, p1.sync_write_params(
        24, 1, {i: [1] for i in range(1, 21)})), 1.0)  # fmt: skip
    assert robot.started == 1.0
    robot.advance(1.1)
    assert robot.steps == 25
    assert abs(robot.model.actuator_gainprm[0, 0] - hw.kp_for_p_gain(251)) < 1e-9
    # Standing: the accelerometer registers read about +1 g on ACCEL_Z (board), in counts.
    t = robot.tables[200]
    accel_z = t[48] | t[49] << 8
    assert 600 < accel_z < 680


def test_tilt_estimate_follows_the_gyro_when_the_accelerometer_lags():
    from lorm.hardware.imu import TiltEstimate
    from lorm.sensors import accel_to_raw, gyro_to_raw

    est = TiltEstimate(0.032, horizon=8)
    ticks = np.full(20, 2048)
    upright = accel_to_raw([0.0, 0.0, 9.81])
    assert est.update(ticks, gyro_to_raw([0, 0, 0]), upright) < 1.0
    # Pitching at 2 rad/s while the accelerometer still reads upright (a fall's acceleration):
    # after 8 steps the torso has turned 8 × 0.064 rad = 29°; the filter alone says about 19°.
    for _ in range(8):
        tilt = est.update(ticks, gyro_to_raw([0.0, 2.0, 0.0]), upright)
    assert abs(tilt - np.degrees(8 * 0.032 * 2.0)) < 2.0
    assert np.degrees(np.arccos(est.filter.up[0][2])) < tilt - 5.0


def test_a_command_schedule_holds_each_row_until_the_next():
    from lorm.hardware.loop import schedule_command

    cmd = schedule_command([(0.0, 0.1, 0.0, 0.0), (2.0, 0.3, 0.0, 0.2)])
    assert list(cmd(0.0)) == [0.1, 0.0, 0.0] and list(cmd(1.99)) == [0.1, 0.0, 0.0]
    assert list(cmd(2.0)) == [0.3, 0.0, 0.2] and list(cmd(100.0)) == [0.3, 0.0, 0.2]
