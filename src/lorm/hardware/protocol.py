"""Dynamixel Protocol 1.0 packets, byte for byte (HARDWARE H5): what the simulated robot
(:mod:`lorm.hardware.sim`) parses and answers. The runtime itself sends and reads through ROBOTIS's
``dynamixel-sdk`` (:mod:`lorm.hardware.bus`); this codec is independent of it, so the tests can
check one against the other and against packets worked out by hand.

| packet | bytes |
|---|---|
| instruction | ``FF FF ID LEN INST P1..Pn CHK``, LEN = n + 2 |
| status | ``FF FF ID LEN ERR P1..Pn CHK``, LEN = n + 2 |
| checksum | ``~(ID + LEN + INST/ERR + sum(P)) & 0xFF`` |
"""

from __future__ import annotations

from dataclasses import dataclass

HEADER = b"\xff\xff"

# Instructions (HARDWARE H5).
PING = 0x01
READ = 0x02
WRITE = 0x03
SYNC_WRITE = 0x83
BULK_READ = 0x92
INSTRUCTION_NAMES = {PING: "PING", READ: "READ", WRITE: "WRITE", SYNC_WRITE: "SYNC WRITE",
                     BULK_READ: "BULK READ"}  # fmt: skip

# Error bits of a status packet (HARDWARE H5).
ERR_VOLTAGE = 0x01
ERR_ANGLE = 0x02
ERR_OVERHEAT = 0x04
ERR_RANGE = 0x08
ERR_CHECKSUM = 0x10
ERR_OVERLOAD = 0x20
ERR_INSTRUCTION = 0x40
ERROR_NAMES = {
    ERR_VOLTAGE: "input voltage", ERR_ANGLE: "angle limit", ERR_OVERHEAT: "overheating",
    ERR_RANGE: "range", ERR_CHECKSUM: "checksum", ERR_OVERLOAD: "overload",
    ERR_INSTRUCTION: "instruction",
}  # fmt: skip


def error_text(error: int) -> str:
    """The names of the bits set in a status packet's error byte ("overheating, overload")."""
    return ", ".join(name for bit, name in ERROR_NAMES.items() if error & bit) or "none"


def checksum(body: bytes | bytearray) -> int:
    """Protocol 1.0 checksum of ID, LEN, INST/ERR and the parameters: ``~sum & 0xFF``."""
    return ~sum(body) & 0xFF


def _packet(dxl_id: int, code: int, params: bytes | bytearray | list[int]) -> bytes:
    params = bytes(params)
    if not 0 <= dxl_id <= 254:
        raise ValueError(f"Dynamixel ID must be in 0..254; got {dxl_id}")
    if len(params) > 253:
        raise ValueError(f"a Protocol 1.0 packet holds at most 253 parameters; got {len(params)}")
    body = bytes((dxl_id, len(params) + 2, code)) + params
    return HEADER + body + bytes((checksum(body),))


def instruction_packet(dxl_id: int, instruction: int, params=b"") -> bytes:
    """``FF FF ID LEN INST P.. CHK``."""
    return _packet(dxl_id, instruction, params)


def status_packet(dxl_id: int, error: int, params=b"") -> bytes:
    """``FF FF ID LEN ERR P.. CHK``."""
    return _packet(dxl_id, error, params)


@dataclass(frozen=True)
class Packet:
    """One parsed packet: ``code`` is the instruction (instruction packets) or the error byte
    (status packets); ``ok`` is False when its checksum is wrong."""

    dxl_id: int
    code: int
    params: bytes
    ok: bool = True


class PacketReader:
    """Splits a byte stream into packets. ``feed(data)`` returns the complete packets so far;
    bytes before a header are dropped, a packet with a wrong checksum comes back with
    ``ok=False`` (a device answers it with the checksum error bit, or not at all)."""

    def __init__(self) -> None:
        self.buffer = bytearray()
        self.dropped = 0  # bytes thrown away while looking for a header

    def feed(self, data: bytes) -> list[Packet]:
        self.buffer.extend(data)
        packets = []
        while True:
            start = self.buffer.find(HEADER)
            if start < 0:
                keep = 1 if self.buffer.endswith(b"\xff") else 0
                self.dropped += len(self.buffer) - keep
                del self.buffer[: len(self.buffer) - keep]
                return packets
            if start:
                self.dropped += start
                del self.buffer[:start]
            # FF FF FF ...: the header is the last two of the run of FF (an ID is never 255).
            while len(self.buffer) > 2 and self.buffer[2] == 0xFF:
                self.dropped += 1
                del self.buffer[0]
            if len(self.buffer) < 4:
                return packets
            length = self.buffer[3]
            if length < 2:
                self.dropped += 2
                del self.buffer[:2]
                continue
            total = 4 + length
            if len(self.buffer) < total:
                return packets
            raw = bytes(self.buffer[:total])
            del self.buffer[:total]
            body = raw[2:-1]
            packets.append(Packet(raw[2], raw[4], raw[5:-1], checksum(body) == raw[-1]))


def sync_write_params(start: int, length: int, data: dict[int, bytes | list[int]]) -> bytes:
    """Parameters of a SYNC WRITE: start address, length per device, then ID and data per device."""
    out = bytearray((start, length))
    for dxl_id, values in data.items():
        values = bytes(values)
        if len(values) != length:
            raise ValueError(f"sync write of {length} bytes got {len(values)} for ID {dxl_id}")
        out += bytes((dxl_id,)) + values
    return bytes(out)


def parse_sync_write(params: bytes) -> tuple[int, dict[int, bytes]]:
    """(start address, {ID: data}) of a SYNC WRITE's parameters; ValueError if malformed."""
    if len(params) < 2 or params[1] == 0 or (len(params) - 2) % (params[1] + 1):
        raise ValueError("malformed SYNC WRITE parameters")
    start, length = params[0], params[1]
    step = length + 1
    return start, {params[i]: params[i + 1 : i + step] for i in range(2, len(params), step)}


def bulk_read_params(requests: list[tuple[int, int, int]]) -> bytes:
    """Parameters of a BULK READ: 0x00, then (length, ID, address) per ``(ID, address, length)``."""
    out = bytearray((0x00,))
    for dxl_id, address, length in requests:
        out += bytes((length, dxl_id, address))
    return bytes(out)


def parse_bulk_read(params: bytes) -> list[tuple[int, int, int]]:
    """``[(ID, address, length), ...]`` of a BULK READ's parameters, each ID once (a later
    duplicate is ignored, HARDWARE H5); ValueError if malformed."""
    if not params or params[0] != 0x00 or (len(params) - 1) % 3:
        raise ValueError("malformed BULK READ parameters")
    seen, out = set(), []
    for i in range(1, len(params), 3):
        length, dxl_id, address = params[i : i + 3]
        if dxl_id not in seen:
            seen.add(dxl_id)
            out.append((dxl_id, address, length))
    return out
