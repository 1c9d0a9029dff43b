"""The firmware's .elf on the simulated ATmega2560 (hiro_driver.hil) fed 10^6 random bytes on
its UART: no frame accepted, no reset, no PWM change, and its bad-frame counters equal to what
the Python parser counts on the same bytes.  The driver's end-to-end suite runs against the
same simulated board (test_driver_e2e.py, backend "firmware")."""

from __future__ import annotations

import time

import numpy as np
import pytest

from hiro_driver import protocol as proto
from hiro_driver.hil.board import McuParser, unmix
from hiro_driver.hil.build import ensure_built
from hiro_driver.hil.mcu import F_CPU, SimulatedMcu, symbol_address
from hiro_driver.protocol import BoardMode, FrameParser, MsgType

pytestmark = pytest.mark.e2e


def wait_for(pred, timeout: float, what: str) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.01)


class StateLog:
    """The STATE frames the simulated MCU sent, parsed as they are collected (``drain``)."""

    def __init__(self, mcu: SimulatedMcu) -> None:
        self.mcu = mcu
        self.rx = FrameParser()
        self.states: list[proto.State] = []

    def drain(self) -> list[proto.State]:
        for f in self.rx.feed(self.mcu.take_uart()):
            if f.type == MsgType.STATE:
                self.states.append(proto.State.unpack(f.payload))
        return self.states


def driving(mcu: SimulatedMcu) -> StateLog:
    """Boots the MCU (pots at mid-scale) and arms it: HELLO with a host watchdog far beyond the
    tests (65.535 s of MCU time, seq 1), DRIVE (seq 2), acknowledged by a STATE."""
    log = StateLog(mcu)
    mcu.set_adc_mv(np.full(15, 2500.0))
    wait_for(lambda: bool(log.drain()), 20.0, "the first STATE (boot)")
    mcu.uart_write(proto.encode_frame(MsgType.HELLO, 1, proto.Hello(1, 0, 65535).pack()))
    mcu.uart_write(proto.encode_frame(MsgType.SET_MODE, 2, proto.pack_mode(BoardMode.DRIVE)))
    wait_for(lambda: log.drain()[-1].ack_seq == 2, 20.0, "HELLO and DRIVE")
    return log


def test_a_million_random_bytes_change_nothing() -> None:
    elf, _ = ensure_built()
    rng = np.random.default_rng(1234)
    noise = rng.integers(0, 256, 1_000_000, dtype=np.uint8).tobytes()
    expected = FrameParser()
    assert not list(expected.feed(noise))  # the bytes hold no valid frame by chance
    with SimulatedMcu(elf, speed=0.0) as mcu:
        log = driving(mcu)
        states, drain = log.states, log.drain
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
        # a continuous stream at the full wire rate (about 10 s of MCU time)
        rx_bytes = symbol_address(elf, "hiro_stats")[0]  # struct hiro_stats: rx_bytes first

        def taken() -> int:
            return int.from_bytes(mcu.read_memory(rx_bytes, 4), "little")

        taken_before = taken()
        mcu.uart_write(noise)
        wait_for(lambda: (drain(), taken() - taken_before >= len(noise))[1], 300.0, "the MCU to parse 10^6 bytes")
        after = parser.stats
        lost = mcu.read_memory(*symbol_address(elf, "hiro_rx_lost"))[0]
    drain()
    during = states[t0_state:]
    assert len(during) > 4500  # 500 Hz STATE all along (10 s)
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


BURST_FRAMES = 2000


def test_back_to_back_pwm_frames_at_the_full_wire_rate_lose_no_byte() -> None:
    """2000 PWM frames back to back at 1 Mbaud, each with other duties, 0.74 s of wire: every
    one accepted as the UART delivers it, none lost to the RX ring, the last one on the pins."""
    elf, _ = ensure_built()
    rng = np.random.default_rng(99)
    duties = rng.uniform(-0.19, 0.19, (BURST_FRAMES, 15))  # under the stall check's 20 %
    burst = b"".join(proto.encode_frame(MsgType.PWM, (10 + k) & 0xFF, proto.pack_pwm(d)) for k, d in enumerate(duties))
    last_seq = (10 + BURST_FRAMES - 1) & 0xFF
    with SimulatedMcu(elf, speed=1.0) as mcu:
        log = driving(mcu)
        states, drain = log.states, log.drain
        parser = McuParser(mcu)
        before = parser.stats
        mcu.uart_write(burst)
        wait_for(lambda: (drain(), parser.stats.frames - before.frames >= BURST_FRAMES)[1], 120.0, "the burst")
        after = parser.stats
        lost = mcu.read_memory(*symbol_address(elf, "hiro_rx_lost"))[0]
        wait_for(lambda: (drain(), states[-1].ack_seq == last_seq)[1], 5.0, "the STATE acknowledging the last frame")
        rx_done_cycle = mcu.rx_done_cycle
        final = mcu.outputs
    assert lost == 0, f"{lost} bytes lost to a full RX ring"
    assert after.frames - before.frames == BURST_FRAMES
    assert (after.crc_errors, after.length_errors) == (before.crc_errors, before.length_errors)
    # the firmware kept pace with the bytes as the UART delivered them, in MCU time: the last
    # frame's duties were on the pins within 2 ms of the burst's last byte reaching the UART
    # (when the host's writes keep the UART busy, the burst takes its wire time; a loaded host
    # that feeds the simulator late only moves that last byte later)
    assert 0 <= final.cycle - rx_done_cycle <= 2e-3 * F_CPU, (final.cycle, rx_done_cycle)
    np.testing.assert_allclose(unmix(final.duty) / 1e4, duties[-1], atol=0.004)  # the last frame on the pins
