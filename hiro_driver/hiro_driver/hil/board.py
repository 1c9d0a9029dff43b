"""``SimulatedBoard``: the board's firmware in simulation behind the interface of
``hiro_driver.board.Board`` (what ``mcu_emulator`` drives), so that ``mcu_emulator --firmware
ELF`` serves the same pty and control socket with the real firmware in place of the model.

Bytes from the host go onto the simulated MCU's UART; what its UART sends comes back out.
The plant is the emulator's: 15 ``HandPlant`` joints (springs, deadband, limits, the wearer in
TEACH, injected jams) and the same ``PotentiometerModel``, whose readings are put on A0..A14 as
voltages.  The plant is driven by the motor duties read back from the PWM, direction and
standby pins, turned back into joint space by the tendon model of the MCP wires
(``pitch = (left + right) / 2``, ``roll = (left - right) / 2``, as `doc/protocol.md` states).

The fields the emulator's control socket reports are observed, not modelled: ``mode``,
``faults`` and ``hello_done`` from the STATE frames the firmware sends, ``history`` (and so
``pwm_log``, ``frames``, ``last_pwm``) from the frames on the wire to the board, and the
board's bad-frame counters from the firmware's own parser in the MCU's RAM.
"""

from __future__ import annotations

import struct
import time
from pathlib import Path

import numpy as np

from hiro_driver import protocol as proto
from hiro_driver.board import BoardHand, HandSetup
from hiro_driver.hil.mcu import AVCC_MV, F_CPU, SimulatedMcu, symbol_address
from hiro_driver.protocol import BoardMode, Fault
from hiro_msgs_py.joints import NUM_JOINTS

MAX_BACKLOG_S = 0.02
"""UART output older than this when the emulator collects it is dropped (a stalled link)."""
LOCKSTEP_MS = 5
"""The MCU runs at most this far (its time) past the plant's last step: one clock for both,
also when this process is descheduled on a busy host."""
SYNC_TIMEOUT_S = 0.5
"""How long a status read waits for a STATE acknowledging the last frame sent to the MCU."""
HOST_QUIET_S = 0.01
"""A status read waits only once the host has been silent this long (it stopped sending): a
host that streams commands must not have its STATE held up by the wait."""

PARSER_STATS_OFFSET = 2 * (proto.MAX_PAYLOAD + proto.OVERHEAD) + 2
"""``struct hiro_parser`` (the first member of ``struct hiro_board``): ``buf[142]``, ``start``,
``n``, then the four u32 stats (frames, crc_errors, length_errors, bytes_skipped)."""


class McuParser:
    """``parser.stats`` of the firmware, read from the simulated MCU's RAM on each access."""

    def __init__(self, mcu: SimulatedMcu) -> None:
        self._mcu = mcu
        board, _ = symbol_address(mcu.elf, "hiro_board")
        self._address = board + PARSER_STATS_OFFSET

    @property
    def stats(self) -> proto.ParserStats:
        return proto.ParserStats(*struct.unpack("<4I", self._mcu.read_memory(self._address, 16)))


def unmix(motor: np.ndarray) -> np.ndarray:
    """Motor duties ``(15,)`` (left, right, pip per finger; any scale) -> joint duties
    (roll, pitch, pip), the inverse of the firmware's mixing where no motor saturates."""
    out = np.empty(NUM_JOINTS)
    left, right = motor[0::3].astype(np.float64), motor[1::3].astype(np.float64)
    out[0::3] = (left - right) / 2.0
    out[1::3] = (left + right) / 2.0
    out[2::3] = motor[2::3]
    return out


class SimulatedBoard(BoardHand):
    def __init__(self, hand: HandSetup, now: float, elf: Path | None = None, speed: float = 1.0) -> None:
        super().__init__(hand)
        self.mcu = SimulatedMcu(elf, speed)
        self.mcu.lockstep(LOCKSTEP_MS)
        self.parser = McuParser(self.mcu)
        self._out = bytearray()
        self.last_advance = now
        self._last_cycle = 0
        self.reset(now, power_cycle=False)
        self._put_adc()  # the MCU starts with its inputs connected

    # ------------------------------------------------------------ lifecycle
    def reset(self, now: float, power_cycle: bool = True) -> None:
        """A (re)boot of the MCU; what is known of it is forgotten until its next STATE."""
        if power_cycle:
            self.mcu.reset()
        self._mode = BoardMode.DISARMED
        self._faults = Fault.RESET
        self._hello_done = False
        self.last_state: proto.State | None = None
        self._last_seq: int | None = None
        self._last_rx = 0.0
        self._to_board = proto.FrameParser()
        self._from_board = proto.FrameParser()

    def close(self) -> None:
        self.mcu.close()

    # ---------------------------------------------------------------- input
    def receive(self, data: bytes, now: float) -> bytes:
        """Bytes from the host onto the MCU's RX line; its answers come with ``state_frame``."""
        for frame in self._to_board.feed(data):
            self.record(frame, now)
            self._last_seq = frame.seq
            self._last_rx = time.monotonic()
        self.mcu.uart_write(data)
        return b""

    # ------------------------------------------------------------- dynamics
    def joint_duties(self) -> np.ndarray:
        """Joint-space duties ``(15,)`` in [-1, 1] the pins drive now (0 with STBY low)."""
        out = self.mcu.outputs
        if not out.stby:
            return np.zeros(NUM_JOINTS)
        return unmix(out.duty) / proto.DUTY_SCALE

    def advance(self, now: float) -> None:
        """Integrates the plant with the duties on the pins over the MCU time that passed
        (its cycle counter: plant and firmware keep one clock even when the simulation runs
        behind the wall clock) and puts the potentiometer voltages on the ADC inputs."""
        cycle = self.mcu.cycle
        if cycle <= self._last_cycle:
            return
        dt = (cycle - self._last_cycle) / F_CPU
        self._last_cycle = cycle
        self.last_advance = now
        applied = self.joint_duties()
        wearer = self.wearer if not self.mcu.outputs.stby else None  # drivers off: TEACH
        self.plant.step(applied, dt, wearer)
        self._put_adc()

    def _put_adc(self) -> None:
        counts = self.pots.read_float(self.plant.q)  # 12-bit scale: 4 x the 10-bit ADC
        ten_bit = np.clip(counts / 4.0, 0.0, 1023.0)
        self.mcu.set_adc_mv((np.floor(ten_bit) + 0.5) * AVCC_MV / 1023.0)

    def state_frame(self, now: float) -> bytes:
        """What the MCU sent since the last call (STATE, HELLO_ACK, FAULT frames)."""
        self._pump()
        out, self._out = bytes(self._out), bytearray()
        return out

    def _pump(self) -> None:
        data = self.mcu.take_uart(MAX_BACKLOG_S)
        self._out += data
        for frame in self._from_board.feed(data):
            if frame.type == proto.MsgType.STATE:
                st = proto.State.unpack(frame.payload)
                self.last_state = st
                self._mode = st.mode
                self._faults = Fault(st.faults)
                self._hello_done = bool(st.status & proto.STATUS_HELLO_DONE)

    def _sync(self) -> None:
        """Waits (up to SYNC_TIMEOUT_S) for a STATE acknowledging the last frame sent: what is
        reported then includes the MCU's answer to it, as the model's does at once."""
        if time.monotonic() - self._last_rx < HOST_QUIET_S:
            return
        deadline = time.monotonic() + SYNC_TIMEOUT_S
        while self._last_seq is not None and time.monotonic() < deadline:
            self.advance(time.monotonic())  # the plant goes on (the MCU waits for it)
            self._pump()
            if self.last_state is not None and self.last_state.ack_seq == self._last_seq:
                return
            time.sleep(0.001)

    @property
    def mode(self) -> BoardMode:
        self._sync()
        return self._mode

    @property
    def faults(self) -> Fault:
        self._sync()
        return self._faults

    @property
    def hello_done(self) -> bool:
        self._sync()
        return self._hello_done

    def take_fault_frames(self) -> bytes:
        return b""  # the firmware sends its FAULT frames itself, within state_frame's bytes
