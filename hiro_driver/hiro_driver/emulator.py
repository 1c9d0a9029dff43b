"""``mcu_emulator``: the HIRO board on a pseudo-terminal.

Opens a pty, prints ``mcu_emulator: port <pty path>`` (and keeps ``--link PATH`` pointing at it),
then behaves like the board (``hiro_driver.board``): speaks the protocol, simulates the 15
plants and potentiometers, streams STATE at ``--state-rate`` Hz (0: as fast as the wire allows)
and limits its output to what ``--baud`` can carry (8N1).

Faults are injected on request, through the control socket (``--control PATH``, one JSON
object per line, one JSON answer per line; ``mcu_emulator --control PATH --ctl '<json>'`` sends
one and prints the answer) or at start-up with flags:

    {"cmd": "status"}                                  mode, faults, last PWM, counters, q
    {"cmd": "pwm_log", "since": T}                     [[t, max |duty|], ...] of PWM frames
    {"cmd": "frames", "last": N}                       [[t, type], ...] of the last N frames
    {"cmd": "drop", "rate": 0.01}                      drop each byte (both ways) with p
    {"cmd": "corrupt", "rate": 0.01}                   flip a random bit of each byte with p
    {"cmd": "stall", "seconds": 0.5}                   board stops talking and listening
    {"cmd": "disconnect", "seconds": 2.0}              pty closed; a new one after (link moved)
    {"cmd": "reset"}                                   board reboot (DISARMED, RESET fault)
    {"cmd": "jam", "joint": "index_pip"}               that motor stalls (-> MOTOR_STALL)
    {"cmd": "wearer", "positions": {"index_pip": 0.5}} the wearer holds joints (TEACH)

Times ``t`` are ``time.monotonic()`` seconds (CLOCK_MONOTONIC, the same in every process).
SIGUSR1 resets the board; SIGUSR2 disconnects for 2 s.

``--firmware ELF`` puts the board's real firmware (``hiro_driver/firmware``, on a simulated
ATmega2560: ``hiro_driver.hil``) in place of the Python model, behind the same pty and
control socket; the firmware then sets the STATE rate and the emulator forwards its output
every ``1 / FIRMWARE_POLL_HZ`` s.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import random
import select
import signal
import socket
import sys
import time
import tty
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hiro_driver import protocol as proto
from hiro_driver.board import Board, HandSetup
from hiro_driver.calibration import Calibration, default_calibration_path
from hiro_driver.realtime import set_thread_priority
from hiro_driver.sensor_model import SensorParams
from hiro_msgs_py.joints import JOINT_INDEX, JOINT_NAMES

if TYPE_CHECKING:
    from hiro_driver.hil.board import SimulatedBoard

FIRMWARE_POLL_HZ = 1000.0
"""With --firmware: how often the plant is stepped and the simulated MCU's output forwarded."""


class Emulator:
    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        cal_path = Path(args.calibration) if args.calibration else default_calibration_path()
        hand = HandSetup(Calibration.load(cal_path), sensor=SensorParams(noise_counts=args.noise), seed=args.seed)
        self.board: Board | SimulatedBoard
        if args.firmware:
            from hiro_driver.hil.board import SimulatedBoard

            self.board = SimulatedBoard(hand, time.monotonic(), elf=Path(args.firmware), speed=args.sim_speed)
        else:
            self.board = Board(hand, time.monotonic())
        self.rng = random.Random(args.seed)
        self.drop_rate = args.drop_rate
        self.corrupt_rate = args.corrupt_rate
        self.master: int | None = None
        self.slave: int | None = None
        self.port = ""
        self.stalled_until = 0.0
        self.reconnect_at: float | None = None
        self.byte_rate = args.baud / 10.0
        self.tx_credit = 0.0
        self.tx_time = time.monotonic()
        self.tx_dropped = 0
        self.state_sent = 0
        self.control: socket.socket | None = None
        self.clients: dict[socket.socket, bytearray] = {}
        self.running = True
        self.pending_signal: str | None = None

    # ----------------------------------------------------------------- pty
    def open_pty(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        self.master, self.slave = master, slave
        self.port = os.ttyname(slave)
        if self.args.link:
            tmp = f"{self.args.link}.tmp{os.getpid()}"
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
            os.symlink(self.port, tmp)
            os.replace(tmp, self.args.link)
        print(f"mcu_emulator: port {self.port}" + (f" link {self.args.link}" if self.args.link else ""), flush=True)

    def close_pty(self) -> None:
        for fd in (self.master, self.slave):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self.master = self.slave = None
        if self.args.link:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.args.link)
        print("mcu_emulator: disconnected", flush=True)

    # ---------------------------------------------------------------- bytes
    def _mangle(self, data: bytes) -> bytes:
        if not (self.drop_rate or self.corrupt_rate) or not data:
            return data
        out = bytearray()
        for b in data:
            if self.rng.random() < self.drop_rate:
                continue
            if self.rng.random() < self.corrupt_rate:
                b ^= 1 << self.rng.randrange(8)
            out.append(b)
        return bytes(out)

    def send(self, data: bytes, now: float) -> None:
        if self.master is None or not data:
            return
        data = self._mangle(data)
        try:
            os.write(self.master, data)
        except BlockingIOError:
            self.tx_dropped += len(data)  # nobody reads the port: the bytes are lost
        except OSError:
            pass

    def wire_credit(self, now: float) -> float:
        """Bytes the UART could have sent since the last call.  A real UART never loses wire
        time; this process may be descheduled for a few ms on a busy host, so up to 20 ms of
        wire time is caught up in a burst (beyond that the board is considered stalled)."""
        self.tx_credit = min(self.tx_credit + (now - self.tx_time) * self.byte_rate, 0.02 * self.byte_rate)
        self.tx_time = now
        return self.tx_credit

    # ----------------------------------------------------------------- loop
    def run(self) -> None:
        self.open_pty()
        if self.args.control:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.args.control)
            self.control = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            self.control.bind(self.args.control)
            self.control.listen(4)
            self.control.setblocking(False)
            print(f"mcu_emulator: control {self.args.control}", flush=True)
        print("mcu_emulator: ready", flush=True)
        rate = FIRMWARE_POLL_HZ if self.args.firmware else self.args.state_rate
        period = 1.0 / rate if rate > 0 else 0.0
        next_state = time.monotonic()
        while self.running:
            now = time.monotonic()
            self._handle_signal(now)
            if self.reconnect_at is not None and now >= self.reconnect_at:
                self.reconnect_at = None
                self.board.reset(now)  # a USB re-plug power-cycles the board
                self.open_pty()
            stalled = now < self.stalled_until
            if period:
                timeout = max(0.0, next_state - now)
            else:
                timeout = max(0.0, (proto.STATE_FRAME_LEN - self.tx_credit) / self.byte_rate)
            fds: list[Any] = [c for c in self.clients]
            if self.control is not None:
                fds.append(self.control)
            if self.master is not None and not stalled:
                fds.append(self.master)
            ready, _, _ = select.select(fds, [], [], min(timeout, 0.05))
            now = time.monotonic()
            for r in ready:
                # a control command handled just before may have closed or reopened the pty
                if isinstance(r, int):
                    if r == self.master:
                        self._read_host(now)
                elif r is self.control:
                    conn, _ = self.control.accept()
                    conn.setblocking(False)
                    self.clients[conn] = bytearray()
                elif r in self.clients:
                    self._read_client(r, now)
            if self.master is None or now < self.stalled_until:
                next_state = now
                continue
            if period:
                if now >= next_state:
                    self.board.advance(now)
                    self.send(self.board.state_frame(now) + self.board.take_fault_frames(), now)
                    self.state_sent += 1
                    next_state += period
                    if next_state < now - 0.05:
                        next_state = now
            else:
                while self.wire_credit(now) >= proto.STATE_FRAME_LEN:
                    self.tx_credit -= proto.STATE_FRAME_LEN
                    self.board.advance(now)
                    self.send(self.board.state_frame(now) + self.board.take_fault_frames(), now)
                    self.state_sent += 1
        self.close_pty()

    def _read_host(self, now: float) -> None:
        try:
            data = os.read(self.master, 4096)  # type: ignore[arg-type]
        except BlockingIOError:
            return
        except OSError:
            data = b""  # EIO: no process has the slave open; nothing to read
        if data:
            self.board.advance(now)
            self.send(self.board.receive(self._mangle(data), now), now)

    def _handle_signal(self, now: float) -> None:
        sig, self.pending_signal = self.pending_signal, None
        if sig == "reset":
            self.board.reset(now)
        elif sig == "disconnect":
            self.command({"cmd": "disconnect", "seconds": 2.0}, now)

    # -------------------------------------------------------------- control
    def _read_client(self, conn: socket.socket, now: float) -> None:
        try:
            chunk = conn.recv(65536)
        except OSError:
            chunk = b""
        if not chunk:
            self.clients.pop(conn, None)
            conn.close()
            return
        buf = self.clients[conn]
        buf += chunk
        while b"\n" in buf:
            line, _, rest = bytes(buf).partition(b"\n")
            buf[:] = rest
            try:
                answer = self.command(json.loads(line), now)
            except (ValueError, KeyError, TypeError) as err:
                answer = {"ok": False, "error": f"{type(err).__name__}: {err}"}
            conn.setblocking(True)
            conn.sendall(json.dumps(answer).encode() + b"\n")
            conn.setblocking(False)

    def command(self, req: dict[str, Any], now: float) -> dict[str, Any]:
        cmd = req["cmd"]
        b = self.board
        if cmd == "status":
            last = b.last_pwm()
            last_frame = b.history[-1] if b.history else None
            return {
                "ok": True,
                "port": self.port,
                "mode": b.mode.name,
                "faults": int(b.faults),
                "hello_done": b.hello_done,
                "connected": self.master is not None,
                "last_pwm": None if last is None else last.tolist(),
                "last_frame_type": None if last_frame is None else proto.MsgType(last_frame.type).name,
                "rx_counts": dict(b.rx_counts),
                "rx_crc_errors": b.parser.stats.crc_errors,
                "state_sent": self.state_sent,
                "tx_dropped": self.tx_dropped,
                "q": b.plant.q.tolist(),
                "time": now,
            }
        if cmd == "pwm_log":
            since = float(req.get("since", 0.0))
            return {
                "ok": True,
                "log": [
                    [r.time, float(np.max(np.abs(r.duty)))] for r in b.history if r.duty is not None and r.time >= since
                ],
            }
        if cmd == "frames":
            n = int(req.get("last", 20))
            return {"ok": True, "frames": [[r.time, proto.MsgType(r.type).name] for r in list(b.history)[-n:]]}
        if cmd == "drop":
            self.drop_rate = float(req["rate"])
        elif cmd == "corrupt":
            self.corrupt_rate = float(req["rate"])
        elif cmd == "stall":
            self.stalled_until = now + float(req["seconds"])
        elif cmd == "disconnect":
            self.close_pty()
            self.reconnect_at = now + float(req.get("seconds", 2.0))
        elif cmd == "reset":
            b.reset(now)
        elif cmd == "jam":
            b.plant.jammed[JOINT_INDEX[req["joint"]]] = bool(req.get("on", True))
        elif cmd == "wearer":
            w = np.full(len(JOINT_NAMES), np.nan)
            for name, value in req.get("positions", {}).items():
                w[JOINT_INDEX[name]] = float(value)
            b.wearer = w
        else:
            return {"ok": False, "error": f"unknown cmd {cmd!r}"}
        return {"ok": True}


def request(control_path: str, req: dict[str, Any], timeout: float = 5.0) -> dict[str, Any]:
    """Send one control request to a running emulator and return its answer."""
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        s.settimeout(timeout)
        s.connect(control_path)
        s.sendall(json.dumps(req).encode() + b"\n")
        buf = b""
        while not buf.endswith(b"\n"):
            chunk = s.recv(1 << 20)
            if not chunk:
                break
            buf += chunk
    return json.loads(buf)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="mcu_emulator", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--link", default="", help="keep a symlink at PATH to the current pty")
    p.add_argument("--control", default="", help="control socket path (JSON lines)")
    p.add_argument(
        "--ctl",
        default="",
        help="with --control: send this JSON (or a bare command name) to a running emulator, print answer",
    )
    p.add_argument(
        "--state-rate",
        type=float,
        default=1000.0,
        help="STATE frames per second (0: as fast as --baud allows; the reference "
        "firmware streams at protocol.BOARD_STATE_RATE_HZ)",
    )
    p.add_argument(
        "--firmware", default="", help="run this firmware .elf on a simulated ATmega2560 instead of the board model"
    )
    p.add_argument(
        "--sim-speed", type=float, default=1.0, help="with --firmware: simulated time per wall-clock time (0: unpaced)"
    )
    p.add_argument("--baud", type=int, default=proto.DEFAULT_BAUD)
    p.add_argument("--calibration", default="", help="pot mounting (default: installed file)")
    p.add_argument("--noise", type=float, default=1.0, help="pot noise, ADC counts RMS")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--drop-rate", type=float, default=0.0)
    p.add_argument("--corrupt-rate", type=float, default=0.0)
    p.add_argument(
        "--rt-priority",
        type=int,
        default=0,
        help="SCHED_FIFO priority (1..99), as a dedicated MCU would have; 0 = normal",
    )
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    if args.ctl:
        if not args.control:
            print("mcu_emulator: --ctl needs --control PATH", file=sys.stderr)
            return 2
        req = json.loads(args.ctl) if args.ctl.lstrip().startswith("{") else {"cmd": args.ctl}
        print(json.dumps(request(args.control, req)))
        return 0
    problem = set_thread_priority(args.rt_priority)
    if problem:
        print(f"mcu_emulator: {problem}; running at normal priority", flush=True)
    emu = Emulator(args)

    def on_signal(signum: int, _frame: Any) -> None:
        if signum in (signal.SIGINT, signal.SIGTERM):
            emu.running = False
        elif signum == signal.SIGUSR1:
            emu.pending_signal = "reset"
        elif signum == signal.SIGUSR2:
            emu.pending_signal = "disconnect"

    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGUSR1, signal.SIGUSR2):
        signal.signal(s, on_signal)
    try:
        emu.run()
    finally:
        close = getattr(emu.board, "close", None)
        if close is not None:
            close()
        if args.control:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(args.control)
    return 0


if __name__ == "__main__":
    sys.exit(main())
