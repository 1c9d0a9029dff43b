"""``SimulatedMcu``: a running ``hiro_hil_sim`` (the firmware's ``.elf`` on a simulated
ATmega2560) and its record stream (``hiro_driver/hil/hil_sim.c`` documents the records).

A reader thread takes the simulator's output as it comes: UART bytes (with the monotonic time
they arrived), the motor duties read back from the pins (with the MCU cycle), the cycle and
sleep counters, and answers to memory reads.  Pure Python around one child process."""

from __future__ import annotations

import collections
import os
import shutil
import struct
import subprocess
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from hiro_driver.errors import DriverError
from hiro_msgs_py.joints import NUM_JOINTS

F_CPU = 16_000_000
AVCC_MV = 5000
_OUT_FMT = f"<Q{NUM_JOINTS}hB"
_OUT_LEN = struct.calcsize(_OUT_FMT)


class McuError(DriverError):
    """The simulated MCU could not be started, died, or did not answer."""


def repo_root() -> Path:
    """The source tree this module runs from (src or the colcon build's symlinked copy)."""
    env = os.environ.get("HIRO_REPO_ROOT")
    if env:
        return Path(env)
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "hiro_driver" / "firmware" / "Makefile").exists():
            return parent
    raise McuError(f"cannot find the source tree above {here}; set HIRO_REPO_ROOT")


def firmware_elf() -> Path:
    return repo_root() / "hiro_driver" / "firmware" / "build" / "hiro_firmware.elf"


def simulator_binary() -> Path:
    return repo_root() / "hiro_driver" / "hil" / "build" / "hiro_hil_sim"


def symbol_address(elf: Path, name: str) -> tuple[int, int]:
    """(SRAM address, size) of a data symbol of the firmware (``avr-nm``)."""
    nm = shutil.which("avr-nm")
    if nm is None:
        raise McuError("avr-nm not found: run tools/setup_firmware.sh")
    out = subprocess.run([nm, "-S", str(elf)], check=True, capture_output=True, text=True).stdout
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[3] == name:
            return int(parts[0], 16) - 0x800000, int(parts[1], 16)
    raise McuError(f"symbol {name} not in {elf}")


def read_profile(path: Path) -> dict[int, int]:
    """The simulator's ``--profile`` output: awake cycles per instruction byte address."""
    out: dict[int, int] = {}
    for line in path.read_text().splitlines():
        address, cycles = line.split()
        out[int(address)] = int(cycles)
    return out


def function_table(elf: Path) -> list[tuple[int, int, str]]:
    """``(start, end, name)`` of the firmware's code symbols, by address (``avr-nm``)."""
    nm = shutil.which("avr-nm")
    if nm is None:
        raise McuError("avr-nm not found: run tools/setup_firmware.sh")
    out = subprocess.run([nm, "-n", "-S", str(elf)], check=True, capture_output=True, text=True).stdout
    table = []
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[2] in "tTwW":
            start = int(parts[0], 16)
            table.append((start, start + int(parts[1], 16), parts[3]))
    return table


def profile_by_function(elf: Path, profile: dict[int, int]) -> dict[str, int]:
    """Awake cycles per code symbol (``?`` for addresses outside every sized symbol)."""
    table = function_table(elf)
    out: collections.Counter[str] = collections.Counter()
    for address, cycles in profile.items():
        name = next((n for s, e, n in table if s <= address < e), "?")
        out[name] += cycles
    return dict(out)


@dataclass
class PinOutputs:
    """The 15 motor duties (motor order, +-10000) and STBY, as last read back from the pins."""

    cycle: int = 0
    duty: np.ndarray = field(default_factory=lambda: np.zeros(NUM_JOINTS, dtype=np.int64))
    stby: bool = False


class SimulatedMcu:
    def __init__(
        self, elf: Path | None = None, speed: float = 1.0, binary: Path | None = None, profile: Path | None = None
    ) -> None:
        """``profile``: a file the simulator writes at exit, awake cycles per instruction
        address (``read_profile``)."""
        self.elf = elf or firmware_elf()
        binary = binary or simulator_binary()
        for path in (self.elf, binary):
            if not path.exists():
                raise McuError(f"{path} is missing: run `make firmware`")
        extra = ["--profile", str(profile)] if profile is not None else []
        self.proc = subprocess.Popen(
            [str(binary), "--speed", str(speed), *extra, str(self.elf)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            bufsize=0,
        )
        self._lock = threading.Lock()
        self._uart: collections.deque[tuple[float, bytes]] = collections.deque()
        self.outputs = PinOutputs()
        self.output_log: collections.deque[tuple[float, PinOutputs]] = collections.deque(maxlen=65536)
        self.cycle = 0
        self.sleep_cycles = 0
        self.rx_done_cycle = 0  # the MCU cycle every byte written so far was in its UART
        self.uart_bytes = 0
        self._mem_replies: collections.deque[bytes] = collections.deque()
        self._mem_event = threading.Condition(self._lock)
        self.error = ""
        self._reader = threading.Thread(target=self._read_loop, name="hil-mcu", daemon=True)
        self._reader.start()

    # ------------------------------------------------------------------ input
    def _write(self, data: bytes) -> None:
        if self.proc.stdin is None or self.proc.poll() is not None:
            raise McuError(f"the simulated MCU is not running ({self.error or 'exited'})")
        try:
            self.proc.stdin.write(data)
        except (BrokenPipeError, OSError) as err:
            raise McuError(f"the simulated MCU is gone: {err}") from err

    def uart_write(self, data: bytes) -> None:
        """Bytes onto the MCU's RX line (delivered at the wire rate, none lost)."""
        for i in range(0, len(data), 255):
            chunk = data[i : i + 255]
            self._write(b"u" + bytes((len(chunk),)) + chunk)

    def limit_rx(self, bytes_per_ms: int) -> None:
        """Deliver at most this many RX bytes per simulated millisecond (0: the wire rate)."""
        self._write(b"p" + struct.pack("<H", bytes_per_ms))

    def lockstep(self, lead_ms: int) -> None:
        """Let the MCU run at most ``lead_ms`` of its time past the last ``set_adc_mv`` (the
        plant's last step); 0: free-running."""
        self._write(b"l" + struct.pack("<H", lead_ms))

    def set_adc_mv(self, mv: npt.ArrayLike) -> None:
        """Millivolts (15,) on A0..A14 (0..AVCC_MV)."""
        v = np.clip(np.rint(np.asarray(mv, dtype=np.float64)), 0, AVCC_MV).astype(np.uint16)
        self._write(b"a" + v.astype("<u2").tobytes())

    def zero_profile(self) -> None:
        """Restarts the cycle profile (``profile=``) from here."""
        self._write(b"z")

    def reset(self) -> None:
        """Power-cycle the MCU."""
        self._write(b"r")

    def read_memory(self, address: int, size: int, timeout: float = 5.0) -> bytes:
        with self._lock:
            self._write(b"m" + struct.pack("<HB", address, size))
            deadline = time.monotonic() + timeout
            while not self._mem_replies:
                left = deadline - time.monotonic()
                if left <= 0 or self.proc.poll() is not None:
                    raise McuError(f"no answer to a memory read of {size} bytes at {address:#x}")
                self._mem_event.wait(left)
            return self._mem_replies.popleft()

    # ----------------------------------------------------------------- output
    def take_uart(self, max_age: float | None = None) -> bytes:
        """The bytes the MCU sent since the last call; with ``max_age``, only those that
        arrived within that many seconds (older ones are dropped, as a stalled link loses them)."""
        now = time.monotonic()
        with self._lock:
            chunks = list(self._uart)
            self._uart.clear()
        return b"".join(c for t, c in chunks if max_age is None or now - t <= max_age)

    def _read_loop(self) -> None:
        stream = self.proc.stdout
        assert stream is not None
        buf = bytearray()
        while True:
            chunk = stream.read1(65536) if hasattr(stream, "read1") else stream.read(65536)
            if not chunk:
                self.error = f"simulator exited with {self.proc.wait()}"
                with self._lock:
                    self._mem_event.notify_all()
                return
            buf += chunk
            self._parse(buf)

    def _parse(self, buf: bytearray) -> None:
        now = time.monotonic()
        pos = 0
        n = len(buf)
        with self._lock:
            while pos < n:
                tag = buf[pos]
                if tag == 0x75:  # 'u'
                    if n - pos < 2 or n - pos < 2 + buf[pos + 1]:
                        break
                    size = buf[pos + 1]
                    self._uart.append((now, bytes(buf[pos + 2 : pos + 2 + size])))
                    self.uart_bytes += size
                    pos += 2 + size
                elif tag == 0x6F:  # 'o'
                    if n - pos < 1 + _OUT_LEN:
                        break
                    v = struct.unpack_from(_OUT_FMT, buf, pos + 1)
                    self.outputs = PinOutputs(v[0], np.array(v[1 : 1 + NUM_JOINTS], dtype=np.int64), bool(v[-1]))
                    self.output_log.append((now, self.outputs))
                    pos += 1 + _OUT_LEN
                elif tag == 0x74:  # 't'
                    if n - pos < 17:
                        break
                    self.cycle, self.sleep_cycles = struct.unpack_from("<QQ", buf, pos + 1)
                    pos += 17
                elif tag == 0x72:  # 'r'
                    if n - pos < 9:
                        break
                    (self.rx_done_cycle,) = struct.unpack_from("<Q", buf, pos + 1)
                    pos += 9
                elif tag == 0x6D:  # 'm'
                    if n - pos < 2 or n - pos < 2 + buf[pos + 1]:
                        break
                    size = buf[pos + 1]
                    self._mem_replies.append(bytes(buf[pos + 2 : pos + 2 + size]))
                    self._mem_event.notify_all()
                    pos += 2 + size
                else:
                    self.error = f"bad record tag {tag:#x} from the simulator"
                    raise McuError(self.error)
        del buf[:pos]

    # -------------------------------------------------------------- lifecycle
    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self._write(b"q")
                self.proc.wait(2.0)
            except (McuError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait(2.0)
        if self.proc.stdin is not None:
            self.proc.stdin.close()
        self._reader.join(2.0)

    def __enter__(self) -> SimulatedMcu:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
