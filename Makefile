# marg-firmware: firmware for an Arduino Uno + MPU9250 + SSD1306, its simulated board and tests.
#
#   make            firmware ELF/HEX (avr-gcc -Os), prints flash and static RAM use
#   make flash PORT=/dev/ttyACM0
#   make sim        run the firmware on the simulated board, terminal = Serial Monitor
#   make test       every host unit test and simulated-board test; ends "N passed, N failed"
#   make bench      measured figures (cycles, bus time, sizes)

FW_VERSION := 0.1.0
BUILD      := build
AVR_DIR    := $(BUILD)/avr
HOST_DIR   := $(BUILD)/host
SIM_DIR    := $(BUILD)/sim

PORT       ?= /dev/ttyACM0
FLASH_MAX  := 32256
SRAM_MAX   := 1536

WARN := -std=c99 -Wall -Wextra -Wshadow -Wundef -Wstrict-prototypes -Wmissing-prototypes \
        -Wdouble-promotion -Wcast-align -Wwrite-strings -Werror

CORE_SRC := $(wildcard src/*.c)
FW_SRC   := $(wildcard firmware/*.c)
SIM_SRC  := $(wildcard sim/*.c)
TEST_SRC := $(wildcard test/test_*.c)
FAKE_SRC := $(wildcard test/fakes/*.c)

# ---------------------------------------------------------------- AVR firmware
AVR_CC      := avr-gcc
# -flto and -mcall-prologues: 11 % less flash than -Os alone (measured on this code base);
# AVR_TUNE: another 0.3 % (112 bytes, measured on the firmware with the filter), and the last
# three another 112 bytes (measured on the whole firmware; each alone 30-60)
AVR_TUNE    := -mstrict-X -fno-move-loop-invariants -fno-split-wide-types -fno-ipa-sra \
               -fno-early-inlining -fno-tree-loop-ivcanon -fno-tree-dominator-opts
AVR_CFLAGS  := -mmcu=atmega328p -DF_CPU=16000000UL -DFW_VERSION=\"$(FW_VERSION)\" -Os -flto \
               -mcall-prologues $(AVR_TUNE) -ffunction-sections -fdata-sections -fshort-enums \
               $(WARN) \
               -Iinclude -Ifirmware \
               -isystem /usr/include/simavr
AVR_LDFLAGS := -mmcu=atmega328p -Os -flto -ffunction-sections -mcall-prologues $(AVR_TUNE) -mrelax \
               -Wl,--gc-sections \
               -Wl,--undefined=_mmcu,--section-start=.mmcu=0x910000 -lm
AVR_OBJ     := $(patsubst %.c,$(AVR_DIR)/%.o,$(CORE_SRC) $(FW_SRC))
ELF         := $(AVR_DIR)/marg.elf
HEX         := $(AVR_DIR)/marg.hex

.PHONY: all firmware flash sim test bench fuzz host sim-build hang-build deps-build deps-sim deps-fuzz clean size

all: firmware

firmware: deps-build
	@$(MAKE) --no-print-directory $(HEX) size

# Two links: the first (in the compiler's order) tells tools/link_order.py every function's size
# and every call and jump between them; the second places the functions in the order it finds,
# where most calls and jumps reach their target in the 2-byte relative form (README "Size").
LINK_SEARCH := $(BUILD)/host/link_order_search

$(LINK_SEARCH): tools/link_order_search.c
	@mkdir -p $(dir $@)
	gcc -std=c99 -O2 -Wall -Wextra -Werror $< -o $@ -lm

# $(call ordered_link,dir,objects,elf): the two links, their files in dir
define ordered_link
	$(AVR_CC) $(AVR_LDFLAGS) $(2) -o $(1)/first.elf -Wl,-Map=$(1)/first.map,--verbose -lm \
	    > $(1)/first.ld
	python3 tools/link_order.py --search $(LINK_SEARCH) $(1)/first.map $(1)/first.elf \
	    $(1)/first.ld $(1)/marg.ld
	$(AVR_CC) $(AVR_LDFLAGS) -Wl,-T,$(1)/marg.ld $(2) -o $(3) -lm
endef

# $(call avr_build,dir,defines): every source compiled with the defines into dir, and
# dir/marg.elf from them by the two links. Three builds: the image that is flashed, the hang
# test's and the one make bench profiles.
define avr_build
$(1)/%.o: %.c $$(wildcard include/*.h firmware/*.h src/*.h)
	@mkdir -p $$(dir $$@)
	$$(AVR_CC) $$(AVR_CFLAGS) $(2) -c $$< -o $$@

$(1)/marg.elf: $$(patsubst %.c,$(1)/%.o,$$(CORE_SRC) $$(FW_SRC)) tools/link_order.py $$(LINK_SEARCH)
	$$(call ordered_link,$(1),$$(filter %.o,$$^),$$@)
endef

$(eval $(call avr_build,$(AVR_DIR),))

$(HEX): $(ELF)
	avr-objcopy -O ihex -R .eeprom -R .mmcu $< $@

# A test build with a deliberate hang (test/scripts/test_sim_wdt.sh): the same sources with
# MARG_TEST_HANG, whose extra command `hang` (`hang cli`: with interrupts off) never returns, so
# that the watchdog must reset the chip. The normal image does not contain it.
HANG_DIR    := $(BUILD)/avr-hang
HANG_ELF    := $(HANG_DIR)/marg.elf
$(eval $(call avr_build,$(HANG_DIR),-DMARG_TEST_HANG))

# The build that make bench profiles: the same sources with MARG_PROFILE, which turns on the
# cycle markers of include/profile.h (an OUT instruction each, not in the image that is
# flashed; make bench prints the two sizes).
PROF_DIR    := $(BUILD)/avr-prof
PROF_ELF    := $(PROF_DIR)/marg.elf
$(eval $(call avr_build,$(PROF_DIR),-DMARG_PROFILE))

hang-build: deps-build
	@$(MAKE) --no-print-directory $(HANG_ELF)

size: $(ELF)
	@tools/size_check.sh $(ELF) $(FLASH_MAX) $(SRAM_MAX)

flash: $(HEX)
	avrdude -c arduino -p m328p -b 115200 -P $(PORT) -D -U flash:w:$(HEX):i

# ---------------------------------------------------------------- host build of the core
HOST_CC     := gcc
HOST_CFLAGS := $(WARN) -g -O1 -Iinclude -Itest -Itest/fakes -Isim -DFW_VERSION=\"$(FW_VERSION)\" \
               -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
HOST_LDLIBS := -fsanitize=address,undefined -lm
HOST_CORE   := $(patsubst %.c,$(HOST_DIR)/%.o,$(CORE_SRC))
HOST_FAKES  := $(patsubst %.c,$(HOST_DIR)/%.o,$(FAKE_SRC))
HOST_TESTS  := $(filter-out $(HOST_DIR)/test_sim_hub,$(patsubst test/%.c,$(HOST_DIR)/%,$(TEST_SRC)))

$(HOST_DIR)/%.o: %.c $(wildcard include/*.h src/*.h test/*.h test/fakes/*.h)
	@mkdir -p $(dir $@)
	$(HOST_CC) $(HOST_CFLAGS) -c $< -o $@

$(HOST_DIR)/test_%: $(HOST_DIR)/test/test_%.o $(HOST_DIR)/test/unit.o $(HOST_CORE) $(HOST_FAKES)
	$(HOST_CC) $^ -o $@ $(HOST_LDLIBS)

# the device model's core has no simavr dependency: it is unit-tested on the host too
$(HOST_DIR)/test_sim_model: $(HOST_DIR)/test/test_sim_model.o $(HOST_DIR)/test/unit.o \
                            $(HOST_DIR)/sim/mpu9250_model.o
	$(HOST_CC) $^ -o $@ $(HOST_LDLIBS)

$(HOST_DIR)/sim/mpu9250_model.o: sim/mpu9250_model.c sim/mpu9250_model.h
	@mkdir -p $(dir $@)
	$(HOST_CC) $(HOST_CFLAGS) -Isim -c $< -o $@

# the fault schedules' draw and judgement (no simavr either)
$(HOST_DIR)/test_fault_sched: $(HOST_DIR)/test/test_fault_sched.o $(HOST_DIR)/test/unit.o \
                              $(HOST_DIR)/sim/fault_sched.o
	$(HOST_CC) $^ -o $@ $(HOST_LDLIBS)

$(HOST_DIR)/sim/fault_sched.o: sim/fault_sched.c sim/fault_sched.h
	@mkdir -p $(dir $@)
	$(HOST_CC) $(HOST_CFLAGS) -Isim -c $< -o $@

# the bus hub's faults with the device model on a bare simavr core (no firmware): built with
# the simulator (it needs libsimavr), run by make test like the other host tests
SIMHUB_DIR    := $(HOST_DIR)/simhub
SIMHUB_CFLAGS  = $(SIM_CFLAGS) -Itest -fsanitize=address,undefined -fno-sanitize-recover=all \
                 -fno-omit-frame-pointer
SIMHUB_TEST   := $(HOST_DIR)/test_sim_hub

$(SIMHUB_DIR)/%.o: %.c $(wildcard sim/*.h test/*.h)
	@mkdir -p $(dir $@)
	$(SIM_CC) $(SIMHUB_CFLAGS) -c $< -o $@

$(SIMHUB_TEST): $(SIMHUB_DIR)/test/test_sim_hub.o $(SIMHUB_DIR)/test/unit.o \
                $(SIMHUB_DIR)/sim/bus_hub.o $(SIMHUB_DIR)/sim/mpu9250_part.o \
                $(SIMHUB_DIR)/sim/mpu9250_model.o
	$(SIM_CC) $^ -o $@ -fsanitize=address,undefined -lsimavr -lm -lpthread

# ---- marg-magfit: host command line of the magnetometer ellipsoid fit (src/mag_fit.c on CSV files)
$(HOST_DIR)/marg-magfit: $(HOST_DIR)/tools/marg_magfit.o $(HOST_DIR)/src/mag_fit.o $(HOST_DIR)/src/fvm.o
	$(HOST_CC) $^ -o $@ $(HOST_LDLIBS)
# ---- end marg-magfit

# ---- marg-replay: host replay of the attitude filter (src/fusion.c) on CSV files, BROAD RMSE
$(HOST_DIR)/marg-replay: $(HOST_DIR)/tools/marg_replay.o $(HOST_DIR)/src/fusion.o $(HOST_DIR)/src/fvm.o \
                         $(HOST_DIR)/src/sensor_angles.o
	$(HOST_CC) $^ -o $@ $(HOST_LDLIBS)
# ---- end marg-replay

host: $(HOST_TESTS)

# ---------------------------------------------------------------- simulated board
SIM_CC      := gcc
SIM_CFLAGS  := $(WARN) -std=gnu99 -Wno-strict-prototypes -g -O2 -Isim \
               -I/usr/include/simavr -I/usr/include/simavr/parts -Wno-missing-field-initializers
SIM_LDLIBS  := -lsimavrparts -lsimavr -lpng -lutil -lm -lpthread
SIM_OBJ     := $(patsubst %.c,$(SIM_DIR)/%.o,$(SIM_SRC))
SIM_BIN     := $(SIM_DIR)/marg-sim

$(SIM_DIR)/%.o: %.c $(wildcard sim/*.h)
	@mkdir -p $(dir $@)
	$(SIM_CC) $(SIM_CFLAGS) -c $< -o $@

$(SIM_BIN): $(SIM_OBJ)
	$(SIM_CC) $^ -o $@ $(SIM_LDLIBS)

sim-build: $(SIM_BIN) $(SIMHUB_TEST)

SCENARIO ?= sim/scenarios/default.scn
sim: deps-sim
	@$(MAKE) --no-print-directory firmware sim-build
	$(SIM_BIN) --interactive --scenario $(SCENARIO) --png $(BUILD)/oled.png --png-every 1 \
	    --eeprom $(BUILD)/sim.eeprom $(SIMFLAGS) $(ELF)

# ---------------------------------------------------------------- tests and figures
deps-build:
	@tools/deps.sh build
deps-sim:
	@tools/deps.sh sim

deps-fuzz:
	@tools/deps.sh fuzz

test: deps-sim deps-fuzz
	@$(MAKE) --no-print-directory firmware host sim-build $(HOST_DIR)/marg-magfit \
	    $(HOST_DIR)/marg-replay $(FUZZ_BIN) $(HANG_ELF)
	@tools/run_tests.sh $(HOST_DIR) $(SIM_BIN) $(ELF)

# ---------------------------------------------------------------- fuzzing
# libFuzzer (Debian's clang) with the address and undefined-behaviour sanitizers over the
# application's serial input and samples (test/fuzz/fuzz_serial.c). make fuzz: FUZZ_RUNS
# executions (10 million); make test runs a short one (test/scripts/test_fuzz.sh).
FUZZ_DIR   := $(BUILD)/fuzz
FUZZ_BIN   := $(FUZZ_DIR)/fuzz_serial
FUZZ_RUNS  ?= 10000000
FUZZ_FLAGS := -std=c99 -g -O1 -Iinclude -DFW_VERSION=\"$(FW_VERSION)\" \
              -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all

$(FUZZ_BIN): test/fuzz/fuzz_serial.c $(CORE_SRC) $(wildcard include/*.h)
	@mkdir -p $(dir $@)
	clang $(FUZZ_FLAGS) $(CORE_SRC) test/fuzz/fuzz_serial.c -o $@ -lm

fuzz: deps-fuzz
	@$(MAKE) --no-print-directory $(FUZZ_BIN)
	@tools/fuzz.sh $(FUZZ_BIN) $(FUZZ_RUNS) $(FUZZ_DIR)

# the fusion filter alone in a small AVR program: its calls timed without the firmware around
FUSION_BENCH := $(AVR_DIR)/fusion_bench.elf
$(FUSION_BENCH): bench/fusion_bench.c src/fusion.c include/fusion.h src/sensor_angles.c \
                 src/fvm.c include/fvm.h include/profile.h
	$(AVR_CC) $(AVR_CFLAGS) -DMARG_PROFILE $(AVR_LDFLAGS) bench/fusion_bench.c src/fusion.c src/fvm.c src/sensor_angles.c \
	    -o $@ -lm

bench: deps-sim
	@$(MAKE) --no-print-directory firmware sim-build $(PROF_ELF) $(FUSION_BENCH)
	@tools/bench.sh $(SIM_BIN) $(ELF) $(PROF_ELF) $(FUSION_BENCH)

clean:
	rm -rf $(BUILD)
