"""The host side of the board link (pure: threads, no rclpy).

``BoardLink`` owns a ``Transport`` and a reader thread that never touches the ROS executor:

* connect: open, flush, HELLO / HELLO_ACK handshake (version and joint count checked);
* read: parse every byte, keep the newest STATE (calibrated to radians, with a low-pass
  finite-difference velocity on the MCU clock), collect FAULT reports, measure the command ->
  state round trip from the board's ``ack_seq``;
* supervise: no valid STATE for ``link_timeout_s``, a read/write error or a board reset (the
  MCU clock runs backwards, or HELLO is no longer acknowledged) -> the link is reported lost
  (``on_lost(reason)``), closed, and reopened with exponential backoff; ``on_up()`` follows.
"""

from __future__ import annotations

import collections
import math
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from hiro_driver import protocol as proto
from hiro_driver.calibration import Calibration
from hiro_driver.errors import LinkError, ProtocolError
from hiro_driver.protocol import BoardMode, Fault, MsgType
from hiro_driver.realtime import set_thread_priority
from hiro_driver.transport import Transport, TransportTimeout
from hiro_msgs_py.joints import NUM_JOINTS


@dataclass(frozen=True)
class LinkConfig:
    link_timeout_s: float = 0.25
    handshake_timeout_s: float = 0.3
    reconnect_initial_s: float = 0.1
    reconnect_max_s: float = 2.0
    watchdog_ms: int = proto.DEFAULT_WATCHDOG_MS
    velocity_cutoff_hz: float = 15.0
    thread_priority: int = 0  # SCHED_FIFO priority of the reader thread; 0 = normal


@dataclass(frozen=True)
class JointReading:
    """The newest state: ``position``/``velocity`` ``(15,)`` rad, rad/s; ``host_time`` s
    (monotonic) when it arrived; the raw ``adc`` and the board's status and faults."""

    position: np.ndarray
    velocity: np.ndarray
    adc: np.ndarray
    host_time: float
    mcu_time_us: int
    board_mode: BoardMode
    faults: int
    count: int


@dataclass
class LinkStats:
    state_frames: int = 0
    other_frames: int = 0
    frames_sent: int = 0
    write_timeouts: int = 0
    reconnects: int = 0
    losses: int = 0
    board_resets: int = 0
    fault_reports: int = 0
    last_fault_text: str = ""
    last_loss_reason: str = ""
    round_trip_s: collections.deque[float] = field(default_factory=lambda: collections.deque(maxlen=4000))


class BoardLink:
    def __init__(
        self,
        transport: Transport,
        calibration: Calibration,
        config: LinkConfig | None = None,
        on_lost: Callable[[str], None] | None = None,
        on_up: Callable[[], None] | None = None,
    ) -> None:
        self.transport = transport
        self.calibration = calibration
        self.config = config or LinkConfig()
        self._on_lost = on_lost or (lambda reason: None)
        self._on_up = on_up or (lambda: None)
        self.parser = proto.FrameParser()
        self.stats = LinkStats()
        self.connected = False
        self.hello: proto.HelloAck | None = None
        self._reading: JointReading | None = None
        self._lock = threading.Lock()
        self._tx_seq = 0
        self._sent: dict[int, float] = {}
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._hello_event = threading.Event()
        self._last_state_time = 0.0
        self._prev: tuple[int, np.ndarray] | None = None
        self._velocity = np.zeros(NUM_JOINTS)
        self.fault_log: collections.deque[tuple[float, int, str]] = collections.deque(maxlen=50)

    # ------------------------------------------------------------ lifecycle
    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="hiro-board-link", daemon=True)
        self._thread.start()

    def stop(self, final_frames: bytes = b"") -> None:
        """Stop the reader; write ``final_frames`` (e.g. zero PWM + disarm) before closing."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if final_frames and self.transport.is_open:
            try:
                self.transport.write(final_frames)
                time.sleep(0.02)  # let the bytes leave the OS buffer before close
            except LinkError:
                pass
        self.transport.close()
        self.connected = False

    def latest(self) -> JointReading | None:
        """The newest reading, or None while not connected."""
        with self._lock:
            return self._reading if self.connected else None

    # ---------------------------------------------------------------- sends
    def frame(self, kind: MsgType, payload: bytes = b"") -> bytes:
        """Encode a frame with the next sequence number, remembering when it was built."""
        with self._lock:
            self._tx_seq = (self._tx_seq + 1) & 0xFF
            seq = self._tx_seq
            self._sent[seq] = time.monotonic()
        return proto.encode_frame(kind, seq, payload)

    def send(self, kind: MsgType, payload: bytes = b"") -> bool:
        """Send one frame; False (and the link marked lost) when not connected or it fails."""
        if not self.connected:
            return False
        data = self.frame(kind, payload)
        try:
            self.transport.write(data)
        except TransportTimeout:
            # the board is not reading (output buffer full): drop this frame; whether the link
            # is lost is decided by the state stream (link_timeout_s), not by one slow write
            self.stats.write_timeouts += 1
            return False
        except LinkError as err:
            self._lose(f"write failed: {err}")
            return False
        self.stats.frames_sent += 1
        return True

    def send_pwm(self, duties: npt.ArrayLike, max_duty: float) -> bool:
        d = np.asarray(duties, dtype=np.float64)
        if d.shape != (NUM_JOINTS,) or not np.all(np.isfinite(d)) or np.any(np.abs(d) > max_duty):
            raise ProtocolError(f"refusing to send duties {d.tolist()} (max {max_duty})")
        return self.send(MsgType.PWM, proto.pack_pwm(d))

    def send_mode(self, mode: BoardMode) -> bool:
        return self.send(MsgType.SET_MODE, proto.pack_mode(mode))

    # --------------------------------------------------------------- reader
    def _run(self) -> None:
        problem = set_thread_priority(self.config.thread_priority)
        if problem:
            print(f"hiro_driver.link: {problem}; reading at normal priority", file=sys.stderr)
        backoff = self.config.reconnect_initial_s
        first = True
        while not self._stop.is_set():
            try:
                self._connect()
            except LinkError as err:
                if first:
                    self._report_lost(f"cannot connect: {err}")
                    first = False
                self._stop.wait(backoff)
                backoff = min(backoff * 2.0, self.config.reconnect_max_s)
                continue
            if not first:
                self.stats.reconnects += 1
            first = False
            backoff = self.config.reconnect_initial_s
            # on_up first (the driver disarms there), then connected: whoever sees the link
            # connected, or a reading from it, sees it after on_up
            self._callback(self._on_up)
            self.connected = True
            try:
                self._read_until_lost()
            except Exception as err:  # noqa: BLE001 - a bug here must not end the link
                self._lose(f"internal error: {err!r}")
            if not self._stop.is_set():
                self.transport.close()  # on stop, stop() writes the final frames first

    def _connect(self) -> None:
        self.transport.close()
        self.transport.open()
        self.parser = proto.FrameParser()
        self._prev = None
        self._hello_event.clear()
        for _ in range(3):
            hello = proto.Hello(watchdog_ms=self.config.watchdog_ms)
            self.transport.write(self.frame(MsgType.HELLO, hello.pack()))
            deadline = time.monotonic() + self.config.handshake_timeout_s
            while time.monotonic() < deadline and not self._stop.is_set():
                self._consume(self.transport.read(4096, 0.02))
                if self._hello_event.is_set():
                    break
            if self._hello_event.is_set():
                break
        else:
            self.transport.close()
            raise LinkError(f"no HELLO_ACK from {self.transport.name}")
        ack = self.hello
        if ack is None or ack.major != proto.PROTOCOL_MAJOR or ack.num_joints != NUM_JOINTS:
            self.transport.close()
            raise LinkError(
                f"board speaks protocol {ack and (ack.major, ack.minor)} with "
                f"{ack and ack.num_joints} joints; this driver needs "
                f"{proto.PROTOCOL_MAJOR}.x with {NUM_JOINTS}"
            )
        self._last_state_time = time.monotonic()

    def _read_until_lost(self) -> None:
        while not self._stop.is_set():
            try:
                data = self.transport.read(4096, 0.02)
            except LinkError as err:
                self._lose(f"read failed: {err}")
                return
            reset = self._consume(data)
            if reset:
                self.stats.board_resets += 1
                self._lose("board reset")
                return
            if not self.connected:
                return  # a write failed in another thread
            if time.monotonic() - self._last_state_time > self.config.link_timeout_s:
                self._lose(f"no state for {self.config.link_timeout_s} s")
                return

    def _consume(self, data: bytes) -> bool:
        """Parse ``data``; returns True when the board reset under us."""
        if not data:
            return False
        now = time.monotonic()
        newest: proto.State | None = None
        reset = False
        for frame in self.parser.feed(data):
            try:
                if frame.type == MsgType.STATE:
                    st = proto.State.unpack(frame.payload)
                    self.stats.state_frames += 1
                    if self.connected and (
                        not st.status & proto.STATUS_HELLO_DONE
                        or (
                            self._prev is not None
                            and st.mcu_time_us < self._prev[0]
                            and self._prev[0] - st.mcu_time_us < 2**31
                        )
                    ):
                        reset = True
                    self._ack(st.ack_seq, now)
                    newest = st
                elif frame.type == MsgType.HELLO_ACK:
                    self.hello = proto.HelloAck.unpack(frame.payload)
                    self._hello_event.set()
                    self.stats.other_frames += 1
                elif frame.type == MsgType.FAULT:
                    rep = proto.FaultReport.unpack(frame.payload)
                    self.stats.fault_reports += 1
                    self.stats.last_fault_text = rep.text
                    self.fault_log.append((now, rep.faults, rep.text))
                else:
                    self.stats.other_frames += 1
            except ProtocolError:
                continue
        if newest is not None and not reset:
            self._publish_state(newest, now)
        return reset

    def _ack(self, seq: int, now: float) -> None:
        with self._lock:
            sent = self._sent.pop(seq, None)
            if len(self._sent) > 200:  # forget commands the board never acknowledged
                for k in list(self._sent)[:-50]:
                    del self._sent[k]
        if sent is not None:
            self.stats.round_trip_s.append(now - sent)

    def _publish_state(self, st: proto.State, now: float) -> None:
        adc = np.asarray(st.adc, dtype=np.float64)
        q = self.calibration.to_radians(adc)
        if self._prev is not None:
            dt = ((st.mcu_time_us - self._prev[0]) & 0xFFFFFFFF) * 1e-6
            if 0.0 < dt < 0.5:
                raw_v = (q - self._prev[1]) / dt
                alpha = 1.0 - math.exp(-2.0 * math.pi * self.config.velocity_cutoff_hz * dt)
                self._velocity = self._velocity + alpha * (raw_v - self._velocity)
        else:
            self._velocity = np.zeros(NUM_JOINTS)
        self._prev = (st.mcu_time_us, q)
        self._last_state_time = now
        with self._lock:
            count = self._reading.count + 1 if self._reading is not None else 1
            self._reading = JointReading(q, self._velocity.copy(), adc, now, st.mcu_time_us, st.mode, st.faults, count)

    def _lose(self, reason: str) -> None:
        if self.connected:
            self.connected = False
            self.stats.losses += 1
            self._report_lost(reason)

    def _report_lost(self, reason: str) -> None:
        self.stats.last_loss_reason = reason
        with self._lock:
            self._reading = None
        self._callback(self._on_lost, reason)

    @staticmethod
    def _callback(fn: Callable[..., None], *args: object) -> None:
        # a failing callback must never end the reader thread (and with it the link)
        try:
            fn(*args)
        except Exception as err:  # noqa: BLE001
            print(f"hiro_driver.link: callback {fn!r} raised {err!r}", file=sys.stderr)

    def describe_faults(self, faults: int) -> list[str]:
        return [f.name for f in Fault if f and faults & f and f.name]
