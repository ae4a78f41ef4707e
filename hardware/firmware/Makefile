# Firmware core: host unit tests and the host simulator (outputs in build/).
#   make test      build and run the C++ unit tests of the portable core
#   make host-sim  build build/host-sim, the core speaking the protocol over a pty/stdio
CXX ?= g++
CXXFLAGS ?= -std=c++17 -Wall -Wextra -Werror -O2
BUILD := build
CORE_DIR := vp_coils/src/vp_core
CORE_SRC := $(CORE_DIR)/protocol.cpp $(CORE_DIR)/core.cpp $(CORE_DIR)/config.cpp
CORE_HDR := $(CORE_DIR)/protocol.h $(CORE_DIR)/core.h

.PHONY: all test host-sim avr-bench clean

all: test host-sim

$(BUILD):
	mkdir -p $(BUILD)

$(BUILD)/test_core: tests/test_core.cpp tests/harness.h $(CORE_SRC) $(CORE_HDR) | $(BUILD)
	$(CXX) $(CXXFLAGS) -o $@ tests/test_core.cpp $(CORE_SRC) -lm

$(BUILD)/host-sim: host/host_sim.cpp $(CORE_SRC) $(CORE_HDR) | $(BUILD)
	$(CXX) $(CXXFLAGS) -o $@ host/host_sim.cpp $(CORE_SRC) -lm

test: $(BUILD)/test_core
	./$(BUILD)/test_core

host-sim: $(BUILD)/host-sim

clean:
	rm -rf $(BUILD)

# Optional (needs gcc-avr, avr-libc, simavr): cycle count of Core::tick() on an ATmega2560.
AVR_CXX ?= avr-g++
AVR_FLAGS := -mmcu=atmega2560 -DF_CPU=16000000UL -Os -std=gnu++11 -Wall -Wextra -Werror

$(BUILD)/avr_tick_bench.elf: bench/avr_tick_bench.cpp $(CORE_SRC) $(CORE_HDR) | $(BUILD)
	$(AVR_CXX) $(AVR_FLAGS) -o $@ bench/avr_tick_bench.cpp $(CORE_SRC) -lm -Wl,-u,vfprintf -lprintf_min

avr-bench: $(BUILD)/avr_tick_bench.elf
	avr-size $<
	timeout 60 simavr -m atmega2560 -f 16000000 $< 2>&1 | grep -v '^Loaded' | tail -n 5
