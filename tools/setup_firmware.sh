#!/usr/bin/env bash
# Installs the AVR toolchain and simulator (Debian packages) only when one of them is missing:
# avr-gcc/avr-libc build the firmware, simavr/libsimavr-dev/libelf-dev build the simulated
# board, avrdude flashes a real one.  Idempotent; needs root (or sudo) only when installing.
set -euo pipefail

missing=()
command -v avr-gcc >/dev/null || missing+=(gcc-avr)
[ -f /usr/lib/avr/include/avr/io.h ] || missing+=(avr-libc)
command -v simavr >/dev/null || missing+=(simavr)
[ -f /usr/include/simavr/sim_avr.h ] || missing+=(libsimavr-dev)
[ -f /usr/include/libelf.h ] || missing+=(libelf-dev)
command -v avrdude >/dev/null || missing+=(avrdude)
if [ ${#missing[@]} -eq 0 ]; then
    exit 0
fi
echo "setup_firmware: installing ${missing[*]}"
sudo_cmd=()
if [ "$(id -u)" -ne 0 ]; then
    command -v sudo >/dev/null || { echo "setup_firmware: need root to install ${missing[*]}" >&2; exit 1; }
    sudo_cmd=(sudo)
fi
"${sudo_cmd[@]}" apt-get update
DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y --no-install-recommends \
    gcc-avr avr-libc simavr libsimavr-dev libelf-dev avrdude
