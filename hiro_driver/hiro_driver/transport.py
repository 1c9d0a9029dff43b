"""Byte transports to the board behind one small interface (pure: no rclpy).

* ``SerialTransport`` -- pyserial: a real USB serial port, or the MCU emulator's pty.
* ``BoardTransport``  -- an in-process ``Board`` (no pty, no process): the fake of the same
  interface that unit tests and tools use.

The link layer (``hiro_driver.link``) sees only ``Transport``.
"""

from __future__ import annotations

import threading
import time
from typing import Protocol, runtime_checkable

from hiro_driver.board import Board, HandSetup
from hiro_driver.calibration import Calibration
from hiro_driver.errors import LinkError
from hiro_driver.plant import PlantParams
from hiro_driver.protocol import DEFAULT_BAUD
from hiro_driver.sensor_model import SensorParams


@runtime_checkable
class Transport(Protocol):
    """A byte pipe to the board.  ``read`` waits at most ``timeout`` s and may return b"".
    Every method raises ``LinkError`` when the link is gone."""

    name: str

    def open(self) -> None: ...

    def close(self) -> None: ...

    @property
    def is_open(self) -> bool: ...

    def read(self, max_bytes: int, timeout: float) -> bytes: ...

    def write(self, data: bytes) -> None: ...


class TransportTimeout(LinkError):
    """A write did not complete within its timeout (the other side is not reading)."""


class SerialTransport:
    """pyserial on ``port`` (``/dev/ttyACM0``, a pty path, or a symlink to one)."""

    def __init__(self, port: str, baud: int = DEFAULT_BAUD, write_timeout: float = 0.05) -> None:
        self.name = f"serial:{port}@{baud}"
        self.port = port
        self.baud = baud
        self.write_timeout = write_timeout
        self._serial = None  # serial.Serial
        self._write_lock = threading.Lock()

    def open(self) -> None:
        import serial

        try:
            s = serial.Serial(self.port, self.baud, timeout=0.0, write_timeout=self.write_timeout, exclusive=True)
            s.reset_input_buffer()
        except (serial.SerialException, OSError, ValueError) as err:
            raise LinkError(f"cannot open {self.port}: {err}") from err
        self._serial = s

    def close(self) -> None:
        s, self._serial = self._serial, None
        if s is not None:
            try:
                s.close()
            except (OSError, Exception):  # noqa: BLE001 - closing a dead port must not raise
                pass

    @property
    def is_open(self) -> bool:
        return self._serial is not None

    def read(self, max_bytes: int, timeout: float) -> bytes:
        import serial

        s = self._serial
        if s is None:
            raise LinkError(f"{self.port} is not open")
        try:
            if s.timeout != timeout:  # pyserial reconfigures the port on every change
                s.timeout = timeout
            first = s.read(1)
            if not first:
                return b""
            waiting = s.in_waiting
            rest = s.read(min(waiting, max_bytes - 1)) if waiting else b""
            return first + rest
        except (serial.SerialException, OSError, TypeError) as err:
            # TypeError: pyserial's read on a closed fd in another thread
            raise LinkError(f"read from {self.port} failed: {err}") from err

    def write(self, data: bytes) -> None:
        import serial

        s = self._serial
        if s is None:
            raise LinkError(f"{self.port} is not open")
        try:
            with self._write_lock:
                s.write(data)
        except serial.SerialTimeoutException as err:
            raise TransportTimeout(f"write to {self.port} timed out: {err}") from err
        except (serial.SerialException, OSError, TypeError) as err:
            raise LinkError(f"write to {self.port} failed: {err}") from err


class BoardTransport:
    """An in-process board on the wall clock; it streams STATE at ``state_rate_hz``."""

    def __init__(
        self,
        mounting: Calibration,
        state_rate_hz: float = 1000.0,
        plant: PlantParams | None = None,
        sensor: SensorParams | None = None,
        seed: int | None = 0,
    ) -> None:
        self.name = "board:in-process"
        self.board = Board(HandSetup(mounting, plant, sensor, seed), time.monotonic())
        self.period = 1.0 / state_rate_hz
        self._pending = bytearray()
        self._next_state = time.monotonic()
        self._open = False
        self._lock = threading.Lock()
        self.disconnected = False

    def open(self) -> None:
        if self.disconnected:
            raise LinkError("in-process board is disconnected")
        self._open = True
        self._pending.clear()

    def close(self) -> None:
        self._open = False

    @property
    def is_open(self) -> bool:
        return self._open

    def _pump(self, now: float) -> None:
        while self._next_state <= now:
            self.board.advance(self._next_state)
            self._pending += self.board.state_frame(self._next_state)
            self._pending += self.board.take_fault_frames()
            self._next_state += self.period
        if self._next_state < now - 0.1:  # fell far behind: skip, as a busy board would
            self._next_state = now

    def read(self, max_bytes: int, timeout: float) -> bytes:
        deadline = time.monotonic() + timeout
        while True:
            if not self._open or self.disconnected:
                raise LinkError("in-process board is not connected")
            with self._lock:
                self._pump(time.monotonic())
                if self._pending:
                    out = bytes(self._pending[:max_bytes])
                    del self._pending[:max_bytes]
                    return out
            now = time.monotonic()
            if now >= deadline:
                return b""
            time.sleep(max(0.0, min(self._next_state - now, deadline - now, 0.002)))

    def write(self, data: bytes) -> None:
        if not self._open or self.disconnected:
            raise LinkError("in-process board is not connected")
        with self._lock:
            now = time.monotonic()
            self.board.advance(now)
            self._pending += self.board.receive(data, now)
