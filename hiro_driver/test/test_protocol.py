"""Property-based tests of the wire protocol (pure)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hiro_driver import protocol as proto
from hiro_driver.errors import ProtocolError
from hiro_driver.protocol import FrameParser, MsgType

N = 15


def test_crc_is_ccitt_false() -> None:
    assert proto.crc16(b"123456789") == 0x29B1


def _state(rng: np.random.Generator) -> bytes:
    return proto.State(
        int(rng.integers(0, 2**32)),
        int(rng.integers(0, 16)),
        int(rng.integers(0, 2**16)),
        int(rng.integers(0, 256)),
        tuple(int(v) for v in rng.integers(0, 4096, N)),
    ).pack()


def random_frames(rng: np.random.Generator, n: int) -> list[proto.Frame]:
    """Valid frames of every message type with random contents."""
    out = []
    for _ in range(n):
        kind = MsgType(int(rng.choice([t.value for t in MsgType])))
        if kind is MsgType.STATE:
            payload = _state(rng)
        elif kind is MsgType.PWM:
            payload = proto.pack_pwm(rng.uniform(-1, 1, N))
        elif kind is MsgType.HELLO:
            payload = proto.Hello(1, 0, int(rng.integers(10, 1000))).pack()
        elif kind is MsgType.HELLO_ACK:
            payload = proto.HelloAck(1, 0, 15, 12, 256, 100).pack()
        elif kind is MsgType.SET_MODE:
            payload = proto.pack_mode(proto.BoardMode(int(rng.integers(0, 3))))
        elif kind is MsgType.FAULT:
            payload = proto.FaultReport(int(rng.integers(0, 64)), "x" * int(rng.integers(0, 20))).pack()
        else:
            payload = b""
        out.append(proto.Frame(int(kind), int(rng.integers(0, 256)), payload))
    return out


frames_st = st.builds(
    lambda seed, n: random_frames(np.random.default_rng(seed), n), st.integers(0, 2**32 - 1), st.integers(1, 30)
)


@settings(max_examples=200, deadline=None)
@given(frames_st)
def test_round_trip(frames: list[proto.Frame]) -> None:
    wire = b"".join(proto.encode_frame(f.type, f.seq, f.payload) for f in frames)
    assert list(FrameParser().feed(wire)) == frames


@settings(max_examples=200, deadline=None)
@given(frames_st, st.lists(st.integers(1, 60), min_size=1, max_size=50))
def test_random_fragmentation(frames: list[proto.Frame], cuts: list[int]) -> None:
    wire = b"".join(proto.encode_frame(f.type, f.seq, f.payload) for f in frames)
    parser = FrameParser()
    got: list[proto.Frame] = []
    pos, k = 0, 0
    while pos < len(wire):
        size = cuts[k % len(cuts)]
        got += parser.feed(wire[pos : pos + size])
        pos += size
        k += 1
    assert got == frames


@settings(max_examples=100, deadline=None)
@given(frames_st, st.binary(max_size=200), st.binary(max_size=200))
def test_resync_after_garbage(frames: list[proto.Frame], before: bytes, between: bytes) -> None:
    # garbage that happens to be a whole valid frame would be a frame: keep it marker-free
    before, between = before.replace(b"\xa5", b"\x00"), between.replace(b"\xa5", b"\x00")
    wire = before + b"".join(proto.encode_frame(f.type, f.seq, f.payload) + between for f in frames)
    assert list(FrameParser().feed(wire)) == frames


def test_million_random_bytes_yield_no_frame_and_never_raise() -> None:
    rng = np.random.default_rng(1234)
    parser = FrameParser()
    accepted = 0
    for _ in range(100):
        accepted += len(list(parser.feed(rng.integers(0, 256, 10_000, dtype=np.uint8).tobytes())))
    assert accepted == 0
    assert parser.stats.bytes_skipped > 990_000


@pytest.mark.parametrize("seed", [1, 2])
def test_corrupted_stream_accepts_only_intact_frames(seed: int) -> None:
    """>10^6 bytes of valid frames hit by byte errors, inserted garbage and dropped bytes:
    every accepted frame is one that was sent intact, in order; not one corrupt frame."""
    rng = np.random.default_rng(seed)
    sent: list[proto.Frame] = []
    intact: list[proto.Frame] = []
    chunks: list[bytes] = []
    corrupted_bytes = 0
    total = 0
    while total < 1_100_000:
        frame = random_frames(rng, 1)[0]
        wire = bytearray(proto.encode_frame(frame.type, frame.seq, frame.payload))
        sent.append(frame)
        action = rng.random()
        if action < 0.4:  # one or more bytes replaced by random values
            for i in rng.choice(len(wire), int(rng.integers(1, 4)), replace=False):
                old = wire[i]
                while wire[i] == old:
                    wire[i] = int(rng.integers(0, 256))
                corrupted_bytes += 1
        elif action < 0.5:  # a byte dropped
            del wire[int(rng.integers(0, len(wire)))]
            corrupted_bytes += 1
        else:
            intact.append(frame)
        if rng.random() < 0.2:  # random garbage between frames
            g = rng.integers(0, 256, int(rng.integers(1, 40)), dtype=np.uint8).tobytes()
            wire += g
            corrupted_bytes += len(g)
        chunks.append(bytes(wire))
        total += len(wire)
    stream = b"".join(chunks)
    parser = FrameParser()
    got: list[proto.Frame] = []
    pos = 0
    while pos < len(stream):
        n = int(rng.integers(1, 4096))
        got += parser.feed(stream[pos : pos + n])
        pos += n
    # every accepted frame equals a frame that was sent, in sending order (a corrupted frame
    # can still be accepted with its content intact, e.g. when a dropped CRC byte happens to
    # equal the next frame's first byte -- that is not a corrupt frame)
    it = iter(sent)
    assert all(any(g == f for f in it) for g in got), "a corrupt or reordered frame was accepted"
    # and resync loses (almost) nothing: intact frames are all recovered
    assert len(got) >= 0.99 * len(intact)
    assert total > 1_000_000 and corrupted_bytes > 100_000


def test_payload_codecs() -> None:
    s = proto.State(123456, 0x0A, 0x0003, 9, tuple(range(N)))
    assert proto.State.unpack(s.pack()) == s and s.mode is proto.BoardMode.DRIVE
    d = np.linspace(-1, 1, N)
    np.testing.assert_array_equal(proto.unpack_pwm(proto.pack_pwm(d)), np.rint(d * proto.DUTY_SCALE))
    with pytest.raises(ProtocolError):
        proto.pack_pwm(np.full(N, 1.01))
    with pytest.raises(ProtocolError):
        proto.pack_pwm(np.full(N, np.nan))
    with pytest.raises(ProtocolError):
        proto.State.unpack(b"\x00" * 3)
    h = proto.HelloAck(1, 0, 15, 12, 256, 100)
    assert proto.HelloAck.unpack(h.pack()) == h
    assert proto.FaultReport.unpack(proto.FaultReport(5, "stall").pack()) == proto.FaultReport(5, "stall")
    with pytest.raises(ProtocolError):
        proto.encode_frame(MsgType.FAULT, 0, b"x" * 65)


def test_wire_limit() -> None:
    assert proto.STATE_FRAME_LEN == 45
    assert proto.wire_limit_frames_per_s(1_000_000) == pytest.approx(1e6 / 10 / 45)
