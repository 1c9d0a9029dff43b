"""The driver without ROS (pure): board link + hand controller + the control thread.

``HandDriver`` runs the control loop in its own thread at ``control_rate_hz`` (absolute
deadlines, like firmware): read the newest state, ``HandController.update``, send one PWM frame
(zeros unless POSITION/PWM), and every ``1/publish_rate_hz`` hand the state to ``on_state``.
Command methods are thread-safe; they raise ``CommandRejected`` for bad input, which never
reaches the wire.  ``stop()`` sends zero PWM, DISARM and zero PWM again, then closes the port
(the final zero frame also stops the motors should the DISARM frame be lost).
"""

from __future__ import annotations

import collections
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from hiro_driver import protocol as proto
from hiro_driver.calibration import Calibration
from hiro_driver.controller import HandController, Mode
from hiro_driver.driver_config import DriverConfig
from hiro_driver.errors import CommandRejected
from hiro_driver.link import BoardLink, JointReading
from hiro_driver.protocol import BoardMode, MsgType
from hiro_driver.realtime import set_thread_priority
from hiro_driver.transport import Transport
from hiro_msgs_py.joints import NUM_JOINTS

_BOARD_MODE = {
    Mode.DISARMED: BoardMode.DISARMED,
    Mode.TEACH: BoardMode.TEACH,
    Mode.POSITION: BoardMode.DRIVE,
    Mode.PWM: BoardMode.DRIVE,
}


@dataclass
class Event:
    time: float
    level: str  # "info" | "warn" | "error"
    text: str


class HandDriver:
    def __init__(
        self,
        config: DriverConfig,
        transport: Transport,
        calibration: Calibration,
        on_state: Callable[[JointReading], None] | None = None,
        on_event: Callable[[Event], None] | None = None,
    ) -> None:
        self.config = config
        self.controller = HandController(config.controller_config(), config.limits())
        self.link = BoardLink(
            transport, calibration, config.link_config(), on_lost=self._link_lost, on_up=self._link_up
        )
        self.on_state = on_state or (lambda reading: None)
        self.on_event = on_event or (lambda event: None)
        self._lock = threading.RLock()  # controller access from ROS callbacks vs. the loop
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.periods: collections.deque[float] = collections.deque(maxlen=20000)
        self.published = 0
        self.last_duties = np.zeros(NUM_JOINTS)
        self._mode_sent_at = -1.0
        self._stopped = False

    # ------------------------------------------------------------ lifecycle
    def start(self) -> None:
        self.link.start()
        self._thread = threading.Thread(target=self._loop, name="hiro-control", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Zero PWM + disarm on the wire, then close the port.  Idempotent."""
        if self._stopped:
            return
        self._stopped = True
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        zero = proto.pack_pwm(np.zeros(NUM_JOINTS))
        final = (
            self.link.frame(MsgType.PWM, zero)
            + self.link.frame(MsgType.SET_MODE, proto.pack_mode(BoardMode.DISARMED))
            + self.link.frame(MsgType.PWM, zero)
        )
        self.link.stop(final_frames=final)

    # ------------------------------------------------------------- commands
    def set_mode(self, mode: int) -> Mode:
        """Switch mode (raises CommandRejected); the board follows within one control period."""
        with self._lock:
            reading = self.link.latest()
            if int(mode) != Mode.DISARMED and not self.link.connected:
                self.controller.rejected["no_link"] += 1
                raise CommandRejected("no_link", "the board is not connected")
            measured = None if reading is None else reading.position
            self.controller.set_mode(mode, time.monotonic(), measured)
            self._mode_sent_at = -1.0  # resend SET_MODE now
            self._emit("info", f"mode {self.controller.mode.name}")
            return self.controller.mode

    def set_joint_targets(self, positions: npt.ArrayLike, present: npt.ArrayLike) -> None:
        with self._lock:
            self.controller.set_joint_targets(positions, time.monotonic(), present)

    def step(self, steps: npt.ArrayLike) -> None:
        with self._lock:
            self.controller.step(steps, time.monotonic())

    def set_pwm(self, duties: npt.ArrayLike) -> None:
        with self._lock:
            self.controller.set_pwm(duties, time.monotonic())

    @property
    def mode(self) -> Mode:
        return self.controller.mode

    # ---------------------------------------------------------- link events
    def _link_lost(self, reason: str) -> None:
        with self._lock:
            self.controller.force_disarm(time.monotonic(), f"link lost: {reason}")
        self._emit("error", f"board link lost: {reason}; DISARMED, reconnecting")

    def _link_up(self) -> None:
        with self._lock:
            self.controller.force_disarm(time.monotonic(), "link (re)connected")
            self._mode_sent_at = -1.0
        hello = self.link.hello
        self._emit(
            "info",
            f"board connected on {self.link.transport.name} (protocol "
            f"{hello and hello.major}.{hello and hello.minor}); DISARMED",
        )

    def _emit(self, level: str, text: str) -> None:
        self.on_event(Event(time.monotonic(), level, text))

    # ----------------------------------------------------------------- loop
    def _loop(self) -> None:
        problem = set_thread_priority(self.config.thread_priority)
        if problem:
            self._emit("warn", f"{problem}; control loop at normal priority")
        period = 1.0 / self.config.control_rate_hz
        pub_period = 1.0 / self.config.publish_rate_hz
        max_duty = self.config.max_duty
        next_tick = time.monotonic()
        next_pub = next_tick
        last = None
        while not self._stop.is_set():
            now = time.monotonic()
            if last is not None:
                self.periods.append(now - last)
            last = now
            reading = self.link.latest()
            connected = self.link.connected
            with self._lock:
                if reading is not None and connected:
                    duties = self.controller.update(now, reading.position)
                else:
                    duties = np.zeros(NUM_JOINTS)
                mode = self.controller.mode
            duties = np.where(np.isfinite(duties), np.clip(duties, -max_duty, max_duty), 0.0)
            if connected:
                self._sync_board_mode(mode, reading, now)
                self.link.send_pwm(duties, max_duty)
                self.last_duties = duties
            if reading is not None and now >= next_pub:
                self.on_state(reading)
                self.published += 1
                next_pub += pub_period
                if next_pub < now - pub_period:  # long stall: do not burst to catch up
                    next_pub = now + pub_period
            next_tick += period
            delay = next_tick - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            elif delay < -0.1:
                next_tick = time.monotonic()

    def _sync_board_mode(self, mode: Mode, reading: JointReading | None, now: float) -> None:
        want = _BOARD_MODE[mode]
        on_board = None if reading is None else reading.board_mode
        if on_board != want and now - self._mode_sent_at > 0.1:
            self.link.send_mode(want)
            self._mode_sent_at = now
