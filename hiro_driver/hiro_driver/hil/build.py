"""Builds the firmware and the simulated MCU when their sources changed (``make``), for the
tests and the bench; ``make firmware`` at the top level does the same and installs the
toolchain first (``tools/setup_firmware.sh``)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

from hiro_driver.hil.mcu import McuError, firmware_elf, repo_root, simulator_binary


def ensure_built() -> tuple[Path, Path]:
    """``(firmware .elf, hiro_hil_sim)``, rebuilt if stale.  McuError with the build output
    when the toolchain is missing or the build fails."""
    missing = [t for t in ("avr-gcc", "avr-nm", "cc") if shutil.which(t) is None]
    if missing:
        raise McuError(
            f"{', '.join(missing)} not found: run `make firmware` (it installs the "
            "AVR toolchain and simavr with tools/setup_firmware.sh)"
        )
    root = repo_root()
    for sub in ("hiro_driver/firmware", "hiro_driver/hil"):
        done = subprocess.run(["make", "-s", "-C", str(root / sub)], capture_output=True, text=True, check=False)
        if done.returncode != 0:
            raise McuError(f"building {sub} failed:\n{done.stdout}{done.stderr}")
    return firmware_elf(), simulator_binary()
