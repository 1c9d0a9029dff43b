"""The firmware's .elf on the simulated ATmega2560 (hiro_driver.hil) fed 10^6 random bytes on
its UART: no frame accepted, no reset, no PWM change, and its bad-frame counters equal to what
the Python parser counts on the same bytes.  The driver's end-to-end suite runs against the
same simulated board (test_driver_e2e.py, backend "firmware")."""

from __future__ import annotations

import time

import numpy as np
import pytest

from hiro_driver import protocol as proto
from hiro_driver.hil.board import McuParser
from hiro_driver.hil.build import ensure_built
from hiro_driver.hil.mcu import SimulatedMcu, symbol_address
from hiro_driver.protocol import BoardMode, FrameParser, MsgType

pytestmark = pytest.mark.e2e
RX_BYTES_PER_MS = 50


def wait_for(pred, timeout: float, what: str) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.01)


def test_a_million_random_bytes_change_nothing() -> None:
    elf, _ = ensure_built()
    rng = np.random.default_rng(1234)
    noise = rng.integers(0, 256, 1_000_000, dtype=np.uint8).tobytes()
    expected = FrameParser()
    assert not list(expected.feed(noise))  # the bytes hold no valid frame by chance
    states: list[proto.State] = []
    rx = FrameParser()

    def drain() -> None:
        for f in rx.feed(mcu.take_uart()):
            if f.type == MsgType.STATE:
                states.append(proto.State.unpack(f.payload))

    with SimulatedMcu(elf, speed=0.0) as mcu:
        mcu.set_adc_mv(np.full(15, 2500.0))
        wait_for(lambda: (drain(), bool(states))[1], 20.0, "the first STATE (boot)")
        # armed and driving, with a host watchdog far beyond the test (65.535 s of MCU time)
        mcu.uart_write(proto.encode_frame(MsgType.HELLO, 1, proto.Hello(1, 0, 65535).pack()))
        mcu.uart_write(proto.encode_frame(MsgType.SET_MODE, 2, proto.pack_mode(BoardMode.DRIVE)))
        duty = np.linspace(-0.19, 0.19, 15)  # under the stall check's 20 % (the pots stay put)
        mcu.uart_write(proto.encode_frame(MsgType.PWM, 3, proto.pack_pwm(duty)))

        def settled() -> bool:
            drain()
            return bool(states) and states[-1].ack_seq == 3 and mcu.outputs.stby

        wait_for(settled, 20.0, "the board to take HELLO, DRIVE and PWM")
        parser = McuParser(mcu)
        before = parser.stats
        outputs_before, n_outputs = mcu.outputs, len(mcu.output_log)
        t0_state = len(states)
        # a continuous stream at half the wire rate (50 bytes a ms: 20 s of MCU time); at
        # the full rate the firmware loses a few bytes (bench/bench_firmware.py measures it)
        mcu.limit_rx(RX_BYTES_PER_MS)
        sent_until = mcu.cycle + len(noise) // RX_BYTES_PER_MS * 16_000
        mcu.uart_write(noise)
        wait_for(lambda: (drain(), mcu.cycle > sent_until + 1_600_000)[1], 300.0, "the MCU to take 10^6 bytes")
        after = parser.stats
        lost = mcu.read_memory(*symbol_address(elf, "hiro_rx_lost"))[0]
    drain()
    during = states[t0_state:]
    assert len(during) > 9000  # 500 Hz STATE all along (20 s)
    assert after.frames == before.frames, "a frame was accepted from random bytes"
    assert after.crc_errors - before.crc_errors == expected.stats.crc_errors
    assert after.length_errors - before.length_errors == expected.stats.length_errors
    assert after.bytes_skipped - before.bytes_skipped == expected.stats.bytes_skipped
    assert expected.stats.bytes_skipped > 990_000
    assert lost == 0  # the firmware kept up with the wire: every byte reached its parser
    times = np.array([s.mcu_time_us for s in states], dtype=np.int64)
    assert np.all(np.diff(times) > 0), "mcu_time_us ran backwards: the MCU was reset"
    assert all(s.status & proto.STATUS_HELLO_DONE and s.mode is BoardMode.DRIVE and s.ack_seq == 3 for s in during)
    assert len(mcu.output_log) == n_outputs and mcu.outputs == outputs_before  # no PWM change
    np.testing.assert_allclose(
        outputs_before.duty[2::3], np.rint(duty[2::3] * 10_000), atol=40
    )  # the pip motors' duties are on the pins
