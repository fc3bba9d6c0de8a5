# firmware/: host library and unit tests, the Cortex-M3 (Arduino Due) image with its size
# report, and the unit tests on QEMU's mps2-an385 (Cortex-M3) through semihosting.
#   make -C firmware            host library, host tests, Cortex-M3 image + size check, QEMU tests
#   make -C firmware test       host unit tests only (what `make test` calls)
#   make -C firmware SCHEDULE=path/to/schedule.h   build with an exported format-2 header
CC ?= gcc
ARM_CC ?= arm-none-eabi-gcc
ARM_SIZE ?= arm-none-eabi-size
QEMU ?= qemu-system-arm
B := build
SCHEDULE ?= tests/schedule.h
WARN := -std=c11 -Wall -Wextra -Werror -pedantic
CORE := $(wildcard core/*.c)
HOSTSIM := host/link_sim.c host/streamer.c
TESTS := $(wildcard tests/*.c)
HDRS := $(wildcard core/*.h host/*.h tests/*.h due/*.h)
M3 := -mcpu=cortex-m3 -mthumb
SCHED_DIR := $(B)/schedule

.PHONY: all host test arm qemu-test clean
all: host test arm qemu-test

$(SCHED_DIR)/schedule.h: $(SCHEDULE)
	mkdir -p $(SCHED_DIR) && cp $(SCHEDULE) $@

$(B)/host/libtendril_fw.so: $(CORE) $(wildcard host/*.c) $(HDRS) $(SCHED_DIR)/schedule.h
	mkdir -p $(B)/host
	$(CC) $(WARN) -O2 -fPIC -shared -I$(SCHED_DIR) -Icore $(CORE) host/*.c -o $@ -lm

host: $(B)/host/libtendril_fw.so

$(B)/host/run_tests: $(CORE) $(HOSTSIM) $(TESTS) $(HDRS) due/hal_due.c
	mkdir -p $(B)/host
	$(CC) $(WARN) -O2 -Icore -Itests -Idue $(TESTS) $(CORE) $(HOSTSIM) due/hal_due.c -o $@ -lm

test: $(B)/host/run_tests
	./$(B)/host/run_tests | tee $(B)/host/test_output.txt
	grep -q ' 0 failed$$' $(B)/host/test_output.txt

$(B)/m3/tendril_due.elf: $(CORE) $(wildcard due/*.c) $(HDRS) due/sam3x8e.ld $(SCHED_DIR)/schedule.h
	mkdir -p $(B)/m3
	$(ARM_CC) $(WARN) $(M3) -Os -ffunction-sections -fdata-sections -I$(SCHED_DIR) -Icore -Idue -nostartfiles \
	  -T due/sam3x8e.ld -Wl,--gc-sections -Wl,--unresolved-symbols=ignore-all -Wl,-Map=$(B)/m3/tendril_due.map \
	  due/image_start.c due/hal_due.c due/tendril_due.c $(CORE) -o $@ -lm
	# the only symbols left to the Arduino core must be the ones arduino_api.h declares
	$(ARM_CC) $(M3) -Os -ffunction-sections -fdata-sections -I$(SCHED_DIR) -Icore -Idue -nostartfiles \
	  -T due/sam3x8e.ld -Wl,--gc-sections due/image_start.c due/hal_due.c due/tendril_due.c $(CORE) \
	  -o $(B)/m3/unresolved.elf -lm 2>&1 | grep -o "undefined reference to \`[A-Za-z_]*'" | sort -u \
	  | sed "s/undefined reference to \`//; s/'//" > $(B)/m3/unresolved.txt || true
	./size_check.sh $@ $(B)/m3/unresolved.txt

arm: $(B)/m3/tendril_due.elf

$(B)/m3/run_tests.elf: $(CORE) $(HOSTSIM) $(TESTS) $(HDRS) due/hal_due.c qemu/startup.c qemu/mps2_an385.ld
	mkdir -p $(B)/m3
	$(ARM_CC) $(WARN) $(M3) -O2 --specs=rdimon.specs -Icore -Itests -Idue -T qemu/mps2_an385.ld qemu/startup.c \
	  $(TESTS) $(CORE) $(HOSTSIM) due/hal_due.c -o $@ -lm

qemu-test: $(B)/m3/run_tests.elf
	timeout 120 $(QEMU) -M mps2-an385 -cpu cortex-m3 -nographic -monitor none -serial none \
	  -semihosting-config enable=on,target=native -kernel $< | tee $(B)/m3/test_output.txt
	grep -q ' 0 failed$$' $(B)/m3/test_output.txt

clean:
	rm -rf $(B)
