"""The firmware's own C sources (hiro_driver/firmware/src: CRC, frame parser, board logic,
mixing) compiled for the host and checked against ``hiro_driver.protocol`` and the board model
on the same vectors, including the Python parser tests' random and corrupted streams."""

from __future__ import annotations

import ctypes
import functools
import struct
from collections.abc import Iterator

import numpy as np
import pytest
from hypothesis import given, settings
from test_protocol import frames_st, random_frames

from hiro_driver import protocol as proto
from hiro_driver.board import FIRMWARE_VERSION, Board, HandSetup
from hiro_driver.calibration import Calibration, default_calibration_path
from hiro_driver.hil.board import PARSER_STATS_OFFSET
from hiro_driver.hil.build import ensure_built
from hiro_driver.hil.mcu import repo_root
from hiro_driver.kernels import motor_commands
from hiro_driver.protocol import BoardMode, Fault, FrameParser, MsgType

N = 15


@functools.cache
def load_lib() -> ctypes.CDLL:
    ensure_built()
    so = ctypes.CDLL(str(repo_root() / "hiro_driver/firmware/build/libhiro_firmware_host.so"))
    so.hiro_crc16.restype = ctypes.c_uint16
    so.hiro_crc16.argtypes = [ctypes.c_char_p, ctypes.c_uint16]
    so.host_parse.restype = ctypes.c_size_t
    so.host_parse.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_size_t, ctypes.c_void_p, ctypes.c_size_t]
    so.host_take_tx.restype = ctypes.c_size_t
    so.host_take_tx.argtypes = [ctypes.c_void_p, ctypes.c_size_t]
    so.host_board_rx.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_size_t, ctypes.c_uint32]
    so.hiro_board_reset.argtypes = [ctypes.c_void_p, ctypes.c_uint32]
    so.hiro_board_tick.argtypes = [ctypes.c_void_p, ctypes.c_uint32]
    so.hiro_board_send_state.argtypes = [ctypes.c_void_p, ctypes.c_uint32]
    so.hiro_board_status.restype = ctypes.c_uint8
    so.hiro_board_status.argtypes = [ctypes.c_void_p]
    so.hiro_board_motor_duties.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    so.hiro_mix.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    so.host_board_set_adc.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    so.host_parser_size.restype = so.host_board_size.restype = ctypes.c_size_t
    return so


@pytest.fixture
def lib() -> ctypes.CDLL:
    return load_lib()


class CParser:
    def __init__(self, lib: ctypes.CDLL) -> None:
        self.lib = lib
        self.mem = ctypes.create_string_buffer(lib.host_parser_size())
        self.out = ctypes.create_string_buffer(1 << 20)

    def feed(self, data: bytes) -> Iterator[proto.Frame]:
        count = self.lib.host_parse(self.mem, data, len(data), self.out, len(self.out))
        raw, pos = self.out.raw, 0
        for _ in range(count):
            t, s, n = raw[pos], raw[pos + 1], raw[pos + 2]
            yield proto.Frame(t, s, raw[pos + 3 : pos + 3 + n])
            pos += 3 + n

    def stats(self) -> tuple[int, ...]:
        return struct.unpack_from("<4I", self.mem.raw, PARSER_STATS_OFFSET)


def py_stats(p: FrameParser) -> tuple[int, ...]:
    s = p.stats
    return (s.frames, s.crc_errors, s.length_errors, s.bytes_skipped)


def test_crc_matches(lib: ctypes.CDLL) -> None:
    assert lib.hiro_crc16(b"123456789", 9) == 0x29B1
    rng = np.random.default_rng(3)
    for n in (0, 1, 2, 45, 71, 300):
        data = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
        assert lib.hiro_crc16(data, n) == proto.crc16(data)


@settings(max_examples=100, deadline=None)
@given(frames_st)
def test_parser_round_trip(frames: list[proto.Frame]) -> None:
    c = CParser(load_lib())
    wire = b"".join(proto.encode_frame(f.type, f.seq, f.payload) for f in frames)
    assert list(c.feed(wire)) == frames


def _corrupt(rng: np.random.Generator, n_bytes: int) -> bytes:
    """Valid frames with replaced bytes, dropped bytes and garbage between them."""
    chunks, total = [], 0
    while total < n_bytes:
        f = random_frames(rng, 1)[0]
        wire = bytearray(proto.encode_frame(f.type, f.seq, f.payload))
        action = rng.random()
        if action < 0.4:
            for i in rng.choice(len(wire), int(rng.integers(1, 4)), replace=False):
                wire[i] = int(rng.integers(0, 256))
        elif action < 0.5:
            del wire[int(rng.integers(0, len(wire)))]
        if rng.random() < 0.2:
            wire += rng.integers(0, 256, int(rng.integers(1, 40)), dtype=np.uint8).tobytes()
        chunks.append(bytes(wire))
        total += len(wire)
    return b"".join(chunks)


@pytest.mark.parametrize("kind", ["random", "corrupted"])
def test_parser_agrees_with_python_on_a_million_bytes(lib: ctypes.CDLL, kind: str) -> None:
    """The same 10^6 bytes through both parsers: the same frames and the same counters
    (frames, bad CRC, bad length, bytes skipped)."""
    rng = np.random.default_rng(1234)
    stream = rng.integers(0, 256, 1_000_000, dtype=np.uint8).tobytes() if kind == "random" else _corrupt(rng, 1_000_000)
    c, py = CParser(lib), FrameParser()
    got_c: list[proto.Frame] = []
    got_py: list[proto.Frame] = []
    for pos in range(0, len(stream), 4096):
        got_c += c.feed(stream[pos : pos + 4096])
        got_py += py.feed(stream[pos : pos + 4096])
    assert got_c == got_py
    assert c.stats() == py_stats(py)
    if kind == "random":
        assert not got_c and c.stats()[3] > 990_000
    else:
        assert len(got_c) > 5000 and c.stats()[1] > 1000


class CBoard:
    def __init__(self, lib: ctypes.CDLL, now_us: int = 0) -> None:
        self.lib = lib
        self.mem = ctypes.create_string_buffer(lib.host_board_size())
        lib.hiro_board_reset(self.mem, now_us)
        self.take()

    def rx(self, data: bytes, now_us: int) -> bytes:
        self.lib.host_board_rx(self.mem, data, len(data), now_us)
        return self.take()

    def take(self) -> bytes:
        buf = ctypes.create_string_buffer(1 << 16)
        n = self.lib.host_take_tx(buf, len(buf))
        return buf.raw[:n]

    def tick(self, now_us: int) -> bytes:
        self.lib.hiro_board_tick(self.mem, now_us)
        return self.take()

    def state(self, now_us: int) -> proto.State:
        self.lib.hiro_board_send_state(self.mem, now_us)
        (frame,) = [f for f in FrameParser().feed(self.take()) if f.type == MsgType.STATE]
        return proto.State.unpack(frame.payload)

    def motors(self) -> np.ndarray:
        out = (ctypes.c_int16 * N)()
        self.lib.hiro_board_motor_duties(self.mem, out)
        return np.array(out, dtype=np.int64)


def frames_of(data: bytes) -> list[proto.Frame]:
    return list(FrameParser().feed(data))


def test_board_answers_hello_as_the_model_does(lib: ctypes.CDLL) -> None:
    b = CBoard(lib)
    model = Board(HandSetup(Calibration.load(default_calibration_path()), seed=1), now=0.0)
    hello = proto.encode_frame(MsgType.HELLO, 7, proto.Hello(1, 0, 250).pack())
    assert b.rx(hello, 1000) == model.receive(hello, 0.001)
    ack = proto.HelloAck.unpack(frames_of(model.receive(hello, 0.002))[0].payload)
    assert ack.firmware_version == FIRMWARE_VERSION and ack.adc_bits == 12
    st = b.state(2000)
    assert st.ack_seq == 7 and st.faults == 0 and st.status & proto.STATUS_HELLO_DONE
    # another major version: answered, RESET stays, TEACH refused
    b2 = CBoard(lib)
    b2.rx(proto.encode_frame(MsgType.HELLO, 1, proto.Hello(2, 0, 100).pack()), 10)
    b2.rx(proto.encode_frame(MsgType.SET_MODE, 2, proto.pack_mode(BoardMode.TEACH)), 20)
    st2 = b2.state(30)
    assert st2.mode is BoardMode.DISARMED and st2.faults & Fault.RESET
    assert st2.faults & Fault.BAD_COMMAND


def _armed(lib: ctypes.CDLL) -> CBoard:
    b = CBoard(lib)
    b.rx(proto.encode_frame(MsgType.HELLO, 1, proto.Hello(1, 0, 100).pack()), 0)
    b.rx(proto.encode_frame(MsgType.SET_MODE, 2, proto.pack_mode(BoardMode.DRIVE)), 0)
    return b


def test_pwm_mixing_refusal_and_watchdog(lib: ctypes.CDLL) -> None:
    b = _armed(lib)
    rng = np.random.default_rng(5)
    for _ in range(200):  # mixing: the kernel's left/right formula, in integer duty units
        u = rng.uniform(-1, 1, N)
        b.rx(proto.encode_frame(MsgType.PWM, 3, proto.pack_pwm(u)), 1000)
        want = np.empty(N)
        motor_commands(np.rint(u * 10_000) / 10_000, np.stack((np.zeros(N), np.ones(N))), want)
        np.testing.assert_array_equal(b.motors(), np.rint(want * 10_000))
    before = b.motors()
    bad = np.zeros(N, dtype="<i2")
    bad[4] = 10_001
    out = b.rx(
        proto.encode_frame(MsgType.PWM, 4, b"".join(int(v).to_bytes(2, "little", signed=True) for v in bad)), 2000
    )
    (fault,) = frames_of(out)
    assert proto.FaultReport.unpack(fault.payload).faults & Fault.BAD_COMMAND
    np.testing.assert_array_equal(b.motors(), before)  # refused, not clipped
    assert b.state(2000).faults & Fault.BAD_COMMAND
    # watchdog: 100 ms after the last valid PWM the motors stop and WATCHDOG is raised once
    assert b.tick(100_999) == b"" and b.motors().any()
    (wd,) = frames_of(b.tick(101_001))
    report = proto.FaultReport.unpack(wd.payload)
    assert report.faults & Fault.WATCHDOG and report.text == "no command for 100 ms: motors off"
    assert not b.motors().any() and b.tick(200_000) == b""
    st = b.state(200_000)
    assert st.mode is BoardMode.DRIVE and not st.status & proto.STATUS_MOTORS_ON
    b.rx(proto.encode_frame(MsgType.CLEAR_FAULTS, 9), 200_001)
    assert b.state(200_002).faults == 0


def test_teach_applies_no_pwm_and_a_bad_frame_raises_rx_error(lib: ctypes.CDLL) -> None:
    b = _armed(lib)
    b.rx(proto.encode_frame(MsgType.SET_MODE, 3, proto.pack_mode(BoardMode.TEACH)), 10)
    b.rx(proto.encode_frame(MsgType.PWM, 4, proto.pack_pwm(np.full(N, 0.5))), 20)
    assert not b.motors().any() and b.state(30).mode is BoardMode.TEACH
    wire = bytearray(proto.encode_frame(MsgType.HEARTBEAT, 5))
    wire[-1] ^= 0xFF
    (fault,) = frames_of(b.rx(bytes(wire), 40))
    assert proto.FaultReport.unpack(fault.payload).faults & Fault.RX_ERROR


def test_stall_cuts_the_motors_and_disarms(lib: ctypes.CDLL) -> None:
    b = _armed(lib)
    adc = np.full(N, 2000, dtype=np.uint16)
    duty = np.zeros(N)
    duty[5] = 0.5
    for t in range(0, 400_000, 1000):  # PWM keeps coming, the pot does not move
        b.rx(proto.encode_frame(MsgType.PWM, 6, proto.pack_pwm(duty)), t)
        lib.host_board_set_adc(b.mem, adc.ctypes.data)
        out = b.tick(t)
        if out:
            break
    (fault,) = frames_of(out)
    assert proto.FaultReport.unpack(fault.payload).faults & Fault.MOTOR_STALL
    assert 300_000 < t < 320_000
    assert b.state(t).mode is BoardMode.DISARMED and not b.motors().any()


def test_readme_pin_table_is_the_header() -> None:
    """The README's pin map lists exactly the rows of src/hiro_pins.h."""
    import re

    fw = repo_root() / "hiro_driver" / "firmware"
    header = re.findall(
        r"X\((\d+), (\d), ([ABC]), ([A-L]), (\d), (\d+), ([A-L]), (\d), (\d+), "
        r"([A-L]), (\d), (\d+)\)",
        (fw / "src" / "hiro_pins.h").read_text(),
    )
    table = re.findall(
        r"^\| (\d+) `\w+` \| D(\d+) \(P([A-L])(\d)\) \| OC(\d)([ABC]) .*?\| "
        r"D(\d+) \(P([A-L])(\d)\) \| D(\d+) \(P([A-L])(\d)\) \|$",
        (fw / "README.md").read_text(),
        re.M,
    )
    assert len(header) == N
    assert [
        (m, pn, pp, pb, t, ch, n1, p1, b1, n2, p2, b2) for m, t, ch, pp, pb, pn, p1, b1, n1, p2, b2, n2 in header
    ] == table


def test_state_rate_is_the_protocols() -> None:
    """The firmware's STATE period is protocol.BOARD_STATE_RATE_HZ."""
    import re

    header = (repo_root() / "hiro_driver/firmware/src/hiro_pins.h").read_text()
    period_us = int(re.search(r"#define HIRO_STATE_PERIOD_US (\d+)UL", header)[1])  # type: ignore[index]
    assert 1e6 / period_us == proto.BOARD_STATE_RATE_HZ
