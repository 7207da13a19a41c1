# Rig firmware (docs/firmware.md).
#   make            host build: rig-sim, plant-trace, the host tests
#   make test       build and run the host tests (last line: "N passed, N failed")
#   make cross      STM32F407 Discovery image (arm-none-eabi-gcc), sizes printed
#   make qemu       netduinoplus2 image with the simulated HAL (processor in the loop)
#   make run-qemu   boot it in qemu-system-arm, protocol UART on a pty
B ?= build
CC ?= cc
ARM_CC ?= arm-none-eabi-gcc
ARM_SIZE ?= arm-none-eabi-size
ARM_OBJCOPY ?= arm-none-eabi-objcopy
QEMU ?= qemu-system-arm

WARN := -Wall -Wextra -Werror -Wshadow -Wconversion -Wno-sign-conversion -pedantic
# -ffp-contract=off: no fused multiply-add, so the C plant rounds like the Python plant.
HOST_CFLAGS := -std=c99 $(WARN) -O2 -g -ffp-contract=off -Icore -Isim
CORE := core/rig_proto.c core/rig_core.c
SIM := sim/plant.c sim/sim_rig.c

.PHONY: all host test cross qemu run-qemu clean
all: host

host: $(B)/host/rig-sim $(B)/host/plant-trace $(B)/host/test-rig

$(B)/host/rig-sim: host/rig_sim.c $(CORE) $(SIM) core/*.h sim/*.h | $(B)/host
	$(CC) $(HOST_CFLAGS) -o $@ host/rig_sim.c $(CORE) $(SIM) -lutil -lm

$(B)/host/plant-trace: host/plant_trace.c sim/plant.c sim/plant.h | $(B)/host
	$(CC) $(HOST_CFLAGS) -o $@ host/plant_trace.c sim/plant.c -lm

$(B)/host/test-rig: tests/*.c tests/*.h $(CORE) $(SIM) core/*.h sim/*.h | $(B)/host
	$(CC) $(HOST_CFLAGS) -Itests -o $@ tests/*.c $(CORE) $(SIM) -lcmocka -lm

test: $(B)/host/test-rig
	cd tests && ../$(B)/host/test-rig

$(B)/host $(B)/stm32f407 $(B)/netduinoplus2:
	mkdir -p $@

clean:
	rm -rf $(B)
