"""The HIRO board's serial wire protocol (pure).  ``doc/protocol.md`` is its specification.

Frame (all integers little-endian)::

    0xA5 0x5A | len u8 | type u8 | seq u8 | payload (len bytes) | crc u16

``crc`` is CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor) over
``len, type, seq, payload``.  A frame is 7 + len bytes.  ``FrameParser`` is a streaming parser:
feed it any bytes (garbage, fragments, several frames at once); it yields every valid frame once
and never raises.  On a bad CRC or an impossible length it skips one byte and hunts for the next
start marker, so it resynchronises after garbage without losing a following valid frame.
"""

from __future__ import annotations

import binascii
import enum
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Final

import numpy as np
import numpy.typing as npt

from hiro_driver.errors import ProtocolError
from hiro_msgs_py.joints import NUM_JOINTS

START: Final[bytes] = b"\xa5\x5a"
HEADER_LEN: Final[int] = 5  # start(2) len type seq
OVERHEAD: Final[int] = HEADER_LEN + 2  # + crc
MAX_PAYLOAD: Final[int] = 64
PROTOCOL_MAJOR: Final[int] = 1
PROTOCOL_MINOR: Final[int] = 0
DEFAULT_BAUD: Final[int] = 1_000_000
DUTY_SCALE: Final[int] = 10_000
"""A duty of 1.0 (100 % PWM) is sent as 10000; -1.0 as -10000."""
DEFAULT_WATCHDOG_MS: Final[int] = 100
BOARD_STATE_RATE_HZ: Final[float] = 500.0
"""The reference board's fixed STATE rate (the firmware's HIRO_STATE_PERIOD_US)."""


class MsgType(enum.IntEnum):
    # host -> board
    HELLO = 0x01
    SET_MODE = 0x02
    PWM = 0x03
    HEARTBEAT = 0x04
    CLEAR_FAULTS = 0x05
    # board -> host
    HELLO_ACK = 0x81
    STATE = 0x82
    FAULT = 0x83


class BoardMode(enum.IntEnum):
    """The board's own modes (POSITION and PWM both run the board in DRIVE)."""

    DISARMED = 0
    TEACH = 1
    DRIVE = 2


class Fault(enum.IntFlag):
    NONE = 0
    WATCHDOG = 0x0001  # no valid command for watchdog_ms while DRIVE: motors stopped
    RX_ERROR = 0x0002  # the board dropped a frame with a bad CRC / length
    MOTOR_STALL = 0x0004  # a motor draws current without moving
    RESET = 0x0008  # the board (re)booted since the last HELLO
    ADC = 0x0010  # a potentiometer reads at the rail (open / shorted)
    BAD_COMMAND = 0x0020  # a duty beyond +-DUTY_SCALE or an unknown mode was refused


STATUS_MODE_MASK: Final[int] = 0x03
STATUS_MOTORS_ON: Final[int] = 0x04
STATUS_HELLO_DONE: Final[int] = 0x08


def crc16(data: bytes | bytearray | memoryview) -> int:
    """CRC-16/CCITT-FALSE (``binascii.crc_hqx`` with init 0xFFFF; check value 0x29B1)."""
    return binascii.crc_hqx(data, 0xFFFF)


@dataclass(frozen=True)
class Frame:
    type: int
    seq: int
    payload: bytes = b""


def encode_frame(msg_type: int, seq: int, payload: bytes = b"") -> bytes:
    if not 0 <= int(msg_type) <= 0xFF:
        raise ProtocolError(f"message type must be a byte, got {msg_type}")
    if len(payload) > MAX_PAYLOAD:
        raise ProtocolError(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}")
    body = bytes((len(payload), int(msg_type), seq & 0xFF)) + bytes(payload)
    return START + body + struct.pack("<H", crc16(body))


@dataclass
class ParserStats:
    frames: int = 0
    crc_errors: int = 0
    length_errors: int = 0
    bytes_skipped: int = 0


@dataclass
class FrameParser:
    """Streaming frame parser: ``for frame in parser.feed(chunk): ...``.  Never raises."""

    stats: ParserStats = field(default_factory=ParserStats)
    _buf: bytearray = field(default_factory=bytearray)

    def feed(self, data: bytes | bytearray | memoryview) -> Iterator[Frame]:
        self._buf += data
        return iter(self._drain())

    def _drain(self) -> list[Frame]:
        buf = self._buf
        out: list[Frame] = []
        pos = 0
        n = len(buf)
        while True:
            start = buf.find(START, pos)
            if start < 0:
                # keep a trailing 0xA5 that may begin the next marker
                keep = n - 1 if n > pos and buf[n - 1] == START[0] else n
                self.stats.bytes_skipped += keep - pos
                pos = keep
                break
            self.stats.bytes_skipped += start - pos
            pos = start
            if n - pos < HEADER_LEN:
                break
            length = buf[pos + 2]
            if length > MAX_PAYLOAD:
                self.stats.length_errors += 1
                self.stats.bytes_skipped += 1
                pos += 1
                continue
            end = pos + HEADER_LEN + length + 2
            if end > n:
                break
            body = bytes(buf[pos + 2 : end - 2])
            (crc,) = struct.unpack_from("<H", buf, end - 2)
            if crc16(body) != crc:
                self.stats.crc_errors += 1
                self.stats.bytes_skipped += 1
                pos += 1
                continue
            lengths = PAYLOAD_LENGTHS.get(body[1])
            if lengths is None or not lengths[0] <= length <= lengths[1]:
                # unknown type, or a length that type never has: a corruption the CRC missed
                self.stats.length_errors += 1
                self.stats.bytes_skipped += 1
                pos += 1
                continue
            out.append(Frame(body[1], body[2], body[3:]))
            self.stats.frames += 1
            pos = end
        del buf[:pos]
        return out


# ------------------------------------------------------------------ payloads
@dataclass(frozen=True)
class Hello:
    """host -> board: protocol version and the firmware watchdog the host asks for."""

    major: int = PROTOCOL_MAJOR
    minor: int = PROTOCOL_MINOR
    watchdog_ms: int = DEFAULT_WATCHDOG_MS
    _FMT = "<BBH"

    def pack(self) -> bytes:
        return struct.pack(self._FMT, self.major, self.minor, self.watchdog_ms)

    @classmethod
    def unpack(cls, payload: bytes) -> Hello:
        return cls(*_unpack(cls._FMT, payload, "HELLO"))


@dataclass(frozen=True)
class HelloAck:
    """board -> host: its protocol version, joints, ADC bits, firmware version, watchdog."""

    major: int
    minor: int
    num_joints: int
    adc_bits: int
    firmware_version: int
    watchdog_ms: int
    _FMT = "<BBBBHH"

    def pack(self) -> bytes:
        return struct.pack(
            self._FMT, self.major, self.minor, self.num_joints, self.adc_bits, self.firmware_version, self.watchdog_ms
        )

    @classmethod
    def unpack(cls, payload: bytes) -> HelloAck:
        return cls(*_unpack(cls._FMT, payload, "HELLO_ACK"))


_STATE_FMT: Final = f"<IBHB{NUM_JOINTS}H"
STATE_PAYLOAD_LEN: Final[int] = struct.calcsize(_STATE_FMT)
STATE_FRAME_LEN: Final[int] = OVERHEAD + STATE_PAYLOAD_LEN


@dataclass(frozen=True)
class State:
    """board -> host, streamed: MCU time (us, wraps at 2^32), status, faults, the sequence
    number of the last valid host command (``ack_seq``) and the 15 raw ADC readings."""

    mcu_time_us: int
    status: int
    faults: int
    ack_seq: int
    adc: tuple[int, ...]

    @property
    def mode(self) -> BoardMode:
        m = self.status & STATUS_MODE_MASK
        return BoardMode(m) if m <= BoardMode.DRIVE else BoardMode.DISARMED

    def pack(self) -> bytes:
        return struct.pack(
            _STATE_FMT, self.mcu_time_us & 0xFFFFFFFF, self.status, self.faults, self.ack_seq & 0xFF, *self.adc
        )

    @classmethod
    def unpack(cls, payload: bytes) -> State:
        v = _unpack(_STATE_FMT, payload, "STATE")
        return cls(v[0], v[1], v[2], v[3], tuple(v[4:]))


_PWM_FMT: Final = f"<{NUM_JOINTS}h"


def pack_pwm(duties: npt.ArrayLike) -> bytes:
    """``(15,)`` duty in [-1, 1] -> payload.  Values outside are a ProtocolError (never clipped
    silently: the caller validates)."""
    d = np.asarray(duties, dtype=np.float64).reshape(-1)
    if d.shape != (NUM_JOINTS,) or not np.all(np.isfinite(d)) or np.any(np.abs(d) > 1.0):
        raise ProtocolError(f"PWM needs {NUM_JOINTS} finite duties in [-1, 1], got {d.tolist()}")
    return struct.pack(_PWM_FMT, *np.rint(d * DUTY_SCALE).astype(int).tolist())


def unpack_pwm(payload: bytes) -> np.ndarray:
    """Payload -> ``(15,)`` raw int values (DUTY_SCALE = 100 %); range is not checked here."""
    return np.array(_unpack(_PWM_FMT, payload, "PWM"), dtype=np.int64)


def pack_mode(mode: BoardMode) -> bytes:
    return bytes((int(mode),))


def unpack_mode(payload: bytes) -> int:
    return int(_unpack("<B", payload, "SET_MODE")[0])


@dataclass(frozen=True)
class FaultReport:
    """board -> host when a fault flag rises: all flags now set, and a short ASCII text."""

    faults: int
    text: str = ""

    def pack(self) -> bytes:
        return struct.pack("<H", self.faults) + self.text.encode("ascii", "replace")[:48]

    @classmethod
    def unpack(cls, payload: bytes) -> FaultReport:
        if len(payload) < 2:
            raise ProtocolError(f"FAULT payload of {len(payload)} bytes, need >= 2")
        return cls(struct.unpack_from("<H", payload)[0], payload[2:].decode("ascii", "replace"))


def _unpack(fmt: str, payload: bytes, what: str) -> tuple[int, ...]:
    size = struct.calcsize(fmt)
    if len(payload) != size:
        raise ProtocolError(f"{what} payload of {len(payload)} bytes, expected {size}")
    return struct.unpack(fmt, payload)


PAYLOAD_LENGTHS: Final[dict[int, tuple[int, int]]] = {
    MsgType.HELLO: (4, 4),
    MsgType.SET_MODE: (1, 1),
    MsgType.PWM: (2 * NUM_JOINTS, 2 * NUM_JOINTS),
    MsgType.HEARTBEAT: (0, 0),
    MsgType.CLEAR_FAULTS: (0, 0),
    MsgType.HELLO_ACK: (8, 8),
    MsgType.STATE: (STATE_PAYLOAD_LEN, STATE_PAYLOAD_LEN),
    MsgType.FAULT: (2, 50),
}
"""Allowed payload length (min, max) of every message type; anything else is not a frame."""


def wire_limit_frames_per_s(baud: int, frame_bytes: int = STATE_FRAME_LEN) -> float:
    """Frames per second a UART at ``baud`` (8N1: 10 bits a byte) can carry."""
    return baud / 10.0 / frame_bytes
