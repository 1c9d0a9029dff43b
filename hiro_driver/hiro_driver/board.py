"""A model of the HIRO board's firmware (pure): what ``doc/protocol.md`` asks of it.

``Board`` speaks the protocol, drives 15 ``HandPlant`` joints and samples their
potentiometers.  The MCU emulator (a pty) and the in-process ``BoardTransport`` both run it::

    board = Board(HandSetup(calibration), now=t0)
    replies = board.receive(data, now)      # bytes from the host -> bytes to send back
    board.advance(now)                      # integrate the plants, run the watchdog
    frame = board.state_frame(now)          # one STATE frame

Firmware duties modelled: start DISARMED with the RESET fault set; apply PWM only in DRIVE and
only after HELLO; stop the motors (and raise WATCHDOG) when no valid PWM/HEARTBEAT arrived for
``watchdog_ms``; refuse out-of-range duties (BAD_COMMAND); report every new fault in a FAULT
frame; cut the motors and disarm on a motor stall.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass

import numpy as np

from hiro_driver import protocol as proto
from hiro_driver.calibration import Calibration
from hiro_driver.plant import HandPlant, PlantParams
from hiro_driver.protocol import BoardMode, Fault, MsgType
from hiro_driver.sensor_model import PotentiometerModel, SensorParams
from hiro_msgs_py.joints import NUM_JOINTS

FIRMWARE_VERSION = 0x0100
STALL_DUTY = 0.2
STALL_TIME_S = 0.3


@dataclass
class ReceivedFrame:
    """A valid frame the board received: its arrival time (s, the caller's clock) and type;
    ``duty`` is the ``(15,)`` duty of a PWM frame (None otherwise)."""

    time: float
    type: int
    duty: np.ndarray | None = None


@dataclass(frozen=True)
class HandSetup:
    """The hand a board drives: the potentiometers' ``mounting`` (calibration), the joints'
    ``plant`` and ``sensor`` parameters (None: the defaults), the noise ``seed`` (None: from
    the OS) and how many received frames the log keeps (``history``)."""

    mounting: Calibration
    plant: PlantParams | None = None
    sensor: SensorParams | None = None
    seed: int | None = None
    history: int = 8192


class BoardHand:
    """What every board the emulator serves has besides its firmware: the 15 ``HandPlant``
    joints and their potentiometers (``wearer``: the TEACH targets, NaN = none), and the
    log of the valid frames it received (``history``, ``rx_counts``, ``last_pwm``) that the
    emulator's control socket reports.  ``Board`` (the model) and
    ``hil.board.SimulatedBoard`` (the real firmware in simavr) both build on it."""

    def __init__(self, hand: HandSetup) -> None:
        self.plant = HandPlant(hand.plant)
        self.pots = PotentiometerModel(hand.mounting, hand.sensor, hand.seed)
        self.history: collections.deque[ReceivedFrame] = collections.deque(maxlen=hand.history)
        self.rx_counts: collections.Counter[str] = collections.Counter()
        self.wearer = np.full(NUM_JOINTS, np.nan)

    def record(self, frame: proto.Frame, now: float) -> ReceivedFrame | None:
        """Logs a received frame (a PWM frame with its duty, also one the board refuses);
        None for a type the protocol does not know, which is not logged."""
        try:
            kind = MsgType(frame.type)
        except ValueError:
            return None
        self.rx_counts[kind.name] += 1
        record = ReceivedFrame(now, frame.type)
        if kind is MsgType.PWM:  # FrameParser passes only PWM payloads of the right length
            record.duty = proto.unpack_pwm(frame.payload) / proto.DUTY_SCALE
        self.history.append(record)
        return record

    def last_pwm(self) -> np.ndarray | None:
        for rec in reversed(self.history):
            if rec.duty is not None:
                return rec.duty
        return None


class Board(BoardHand):
    def __init__(self, hand: HandSetup, now: float) -> None:
        super().__init__(hand)
        self.parser = proto.FrameParser()
        self.reset(now)

    # ------------------------------------------------------------ lifecycle
    def reset(self, now: float) -> None:
        """A (re)boot: disarmed, no HELLO yet, RESET flagged, MCU clock from 0."""
        self.boot_time = now
        self.mode = BoardMode.DISARMED
        self.faults = Fault.RESET
        self.hello_done = False
        self.watchdog_ms = proto.DEFAULT_WATCHDOG_MS
        self.duty = np.zeros(NUM_JOINTS)
        self.last_command = now
        self.ack_seq = 0
        self.tx_seq = 0
        self.last_advance = now
        self._stall_time = np.zeros(NUM_JOINTS)
        self._pending_faults: list[bytes] = []
        self.parser = proto.FrameParser()

    # ---------------------------------------------------------------- input
    def receive(self, data: bytes, now: float) -> bytes:
        """Feed bytes from the host; returns the bytes the board answers with at once."""
        out = bytearray()
        crc_before = self.parser.stats.crc_errors + self.parser.stats.length_errors
        for frame in self.parser.feed(data):
            out += self._handle(frame, now)
        if self.parser.stats.crc_errors + self.parser.stats.length_errors > crc_before:
            self._raise_fault(Fault.RX_ERROR, "frame with bad CRC or length dropped")
        out += self.take_fault_frames()
        return bytes(out)

    def _handle(self, frame: proto.Frame, now: float) -> bytes:
        if self.record(frame, now) is None:
            return b""
        kind = MsgType(frame.type)
        self.ack_seq = frame.seq
        if kind is MsgType.HELLO:
            hello = proto.Hello.unpack(frame.payload)
            if hello.major == proto.PROTOCOL_MAJOR:
                self.hello_done = True
                self.watchdog_ms = max(10, hello.watchdog_ms)
                self.faults &= ~Fault.RESET
            ack = proto.HelloAck(
                proto.PROTOCOL_MAJOR,
                proto.PROTOCOL_MINOR,
                NUM_JOINTS,
                self.pots.params.adc_bits,
                FIRMWARE_VERSION,
                self.watchdog_ms,
            )
            return self._frame(MsgType.HELLO_ACK, ack.pack())
        if kind is MsgType.SET_MODE:
            mode = proto.unpack_mode(frame.payload)
            if mode > BoardMode.DRIVE or (mode != BoardMode.DISARMED and not self.hello_done):
                self._raise_fault(Fault.BAD_COMMAND, f"mode {mode} refused")
                return b""
            self.mode = BoardMode(mode)
            self.duty = np.zeros(NUM_JOINTS)
            self.last_command = now
            return b""
        if kind is MsgType.PWM:
            raw = proto.unpack_pwm(frame.payload)
            if np.any(np.abs(raw) > proto.DUTY_SCALE):
                self._raise_fault(Fault.BAD_COMMAND, "duty beyond 100 % refused")
                return b""
            self.last_command = now
            if self.mode is BoardMode.DRIVE:
                self.duty = raw / proto.DUTY_SCALE
            return b""
        if kind is MsgType.HEARTBEAT:
            self.last_command = now
            return b""
        if kind is MsgType.CLEAR_FAULTS:
            self.faults &= Fault.RESET if not self.hello_done else Fault.NONE
            return b""
        return b""

    # ------------------------------------------------------------- dynamics
    def advance(self, now: float) -> None:
        """Integrate the plants to ``now`` and run the firmware watchdog and stall check."""
        if now <= self.last_advance:
            return
        dt = now - self.last_advance
        self.last_advance = now
        if self.mode is BoardMode.DRIVE and self.duty.any() and now - self.last_command > self.watchdog_ms / 1000.0:
            self.duty = np.zeros(NUM_JOINTS)
            self._raise_fault(Fault.WATCHDOG, f"no command for {self.watchdog_ms} ms: motors off")
        applied = self.duty if self.mode is BoardMode.DRIVE else np.zeros(NUM_JOINTS)
        wearer = self.wearer if self.mode is not BoardMode.DRIVE else None
        self.plant.step(applied, dt, wearer)
        pushing = self.plant.jammed & (np.abs(applied) > STALL_DUTY)
        self._stall_time = np.where(pushing, self._stall_time + dt, 0.0)
        if np.any(self._stall_time > STALL_TIME_S):
            self.mode = BoardMode.DISARMED
            self.duty = np.zeros(NUM_JOINTS)
            self._stall_time[:] = 0.0
            self._raise_fault(Fault.MOTOR_STALL, "motor stalled: motors off, disarmed")

    def status(self) -> int:
        s = int(self.mode)
        if self.mode is BoardMode.DRIVE and self.duty.any():
            s |= proto.STATUS_MOTORS_ON
        if self.hello_done:
            s |= proto.STATUS_HELLO_DONE
        return s

    def state_frame(self, now: float) -> bytes:
        adc = self.pots.read(self.plant.q)
        state = proto.State(
            int((now - self.boot_time) * 1e6), self.status(), int(self.faults), self.ack_seq, tuple(int(a) for a in adc)
        )
        return self._frame(MsgType.STATE, state.pack())

    # -------------------------------------------------------------- helpers
    def _frame(self, kind: MsgType, payload: bytes) -> bytes:
        self.tx_seq = (self.tx_seq + 1) & 0xFF
        return proto.encode_frame(kind, self.tx_seq, payload)

    def _raise_fault(self, flag: Fault, text: str) -> None:
        if not self.faults & flag:
            self.faults |= flag
            self._pending_faults.append(self._frame(MsgType.FAULT, proto.FaultReport(int(self.faults), text).pack()))

    def take_fault_frames(self) -> bytes:
        out = b"".join(self._pending_faults)
        self._pending_faults.clear()
        return out
