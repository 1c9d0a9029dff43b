# The HIRO board firmware (Arduino Mega 2560) with avr-gcc / avr-libc.
#   make -C hiro_driver/firmware        -> build/hiro_firmware.elf, .hex, the host library
#                                          (build/libhiro_firmware_host.so); prints avr-size
#   make -C hiro_driver/firmware flash PORT=/dev/ttyACM0
MCU := atmega2560
F_CPU := 16000000UL
BUILD := build
SRC := src/main.c src/hiro_board.c src/hiro_proto.c
HDR := $(wildcard src/*.h)
CFLAGS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -O2 -g -std=gnu99 -Wall -Wextra -Werror \
          -ffunction-sections -fdata-sections -flto
LDFLAGS := -mmcu=$(MCU) -Wl,--gc-sections -flto -O2 -g
PORT ?= /dev/ttyACM0

HOST_SRC := src/hiro_board.c src/hiro_proto.c host/host_shim.c

.PHONY: all host size flash clean
all: $(BUILD)/hiro_firmware.hex host size
host: $(BUILD)/libhiro_firmware_host.so

# the same portable sources for the host: the unit tests load it with ctypes
$(BUILD)/libhiro_firmware_host.so: $(HOST_SRC) $(HDR) Makefile
	@mkdir -p $(BUILD)
	$(CC) -std=c99 -O2 -Wall -Wextra -Werror -pedantic -shared -fPIC $(HOST_SRC) -o $@

$(BUILD)/hiro_firmware.elf: $(SRC) $(HDR) Makefile
	@mkdir -p $(BUILD)
	avr-gcc $(CFLAGS) $(SRC) $(LDFLAGS) -o $@

$(BUILD)/hiro_firmware.hex: $(BUILD)/hiro_firmware.elf
	avr-objcopy -O ihex -R .eeprom $< $@

size: $(BUILD)/hiro_firmware.elf
	avr-size --format=avr --mcu=$(MCU) $< 2>/dev/null || avr-size $<

flash: $(BUILD)/hiro_firmware.hex
	avrdude -c wiring -p m2560 -P $(PORT) -b 115200 -D -U flash:w:$<:i

clean:
	rm -rf $(BUILD)
