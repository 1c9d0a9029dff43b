# The simulated HIRO board's MCU: hiro_hil_sim links libsimavr (Debian libsimavr-dev).
BUILD := build
CFLAGS := -O2 -std=gnu99 -Wall -Wextra -Werror $(shell pkg-config --cflags simavr 2>/dev/null || echo -I/usr/include/simavr)
LDLIBS := $(shell pkg-config --libs simavr 2>/dev/null || echo -lsimavr) -lelf -lm

.PHONY: all clean
all: $(BUILD)/hiro_hil_sim

$(BUILD)/hiro_hil_sim: hil_sim.c hil_profile.c hil_profile.h ../firmware/src/hiro_pins.h Makefile
	@mkdir -p $(BUILD)
	$(CC) $(CFLAGS) hil_sim.c hil_profile.c -o $@ $(LDLIBS)

clean:
	rm -rf $(BUILD)
