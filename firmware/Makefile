# Rig firmware (docs/firmware.md).
#   make            host build: rig-sim, plant-trace, the host tests
#   make test       build and run the host tests (last line: "N passed, N failed")
#   make cross      STM32F407 Discovery image (arm-none-eabi-gcc), sizes printed
#   make qemu       netduinoplus2 image with the simulated HAL (processor in the loop)
#   make qemu-hanging  the same image starting with both links hanging (for pendubot rig-check)
#   make run-qemu   boot it in qemu-system-arm, protocol UART on a pty
B ?= build
CC ?= cc
ARM_CC ?= arm-none-eabi-gcc
ARM_SIZE ?= arm-none-eabi-size
ARM_OBJCOPY ?= arm-none-eabi-objcopy
QEMU ?= qemu-system-arm

WARN := -Wall -Wextra -Werror -Wshadow -Wconversion -Wno-sign-conversion
# -ffp-contract=off: no fused multiply-add, so the C plant rounds like the Python plant.
# The host build is strict ISO C99; the board code needs GNU C (inline assembly, vector table ranges).
# The eq. 2.1 plant is the one of the plant block's C twin, in the Python package (one copy).
PLANT := ../pendubot_fmu/c/sim
HOST_CFLAGS := -std=c99 -pedantic $(WARN) -O2 -g -ffp-contract=off -Icore -Isim -I$(PLANT)
CORE := core/rig_proto.c core/rig_core.c
SIM := $(PLANT)/plant.c sim/sim_hal.c
SIM_H := $(PLANT)/*.h sim/*.h

.PHONY: all host test cross qemu qemu-hanging run-qemu clean
all: host

host: $(B)/host/rig-sim $(B)/host/plant-trace $(B)/host/test-rig

$(B)/host/rig-sim: host/rig_sim_main.c $(CORE) $(SIM) core/*.h $(SIM_H) | $(B)/host
	$(CC) $(HOST_CFLAGS) -o $@ host/rig_sim_main.c $(CORE) $(SIM) -lutil -lm

$(B)/host/plant-trace: host/plant_trace.c $(PLANT)/plant.c $(PLANT)/*.h | $(B)/host
	$(CC) $(HOST_CFLAGS) -o $@ host/plant_trace.c $(PLANT)/plant.c -lm

$(B)/host/test-rig: tests/*.c tests/*.h $(CORE) $(SIM) core/*.h $(SIM_H) | $(B)/host
	$(CC) $(HOST_CFLAGS) -Itests -o $@ tests/*.c $(CORE) $(SIM) -lcmocka -lm

test: $(B)/host/test-rig
	cd tests && ../$(B)/host/test-rig

$(B)/host $(B)/stm32f407 $(B)/netduinoplus2 $(B)/netduinoplus2-hanging:
	mkdir -p $@

clean:
	rm -rf $(B)

# ---- Cortex-M4 (STM32F4) ----
ARM_FLAGS := -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16
ARM_CFLAGS := -std=gnu99 $(WARN) -Os -g -ffunction-sections -fdata-sections -ffp-contract=off \
	$(ARM_FLAGS) -Icore -Isim -I$(PLANT) -Istm32f4
ARM_LDFLAGS := $(ARM_FLAGS) -T stm32f4/stm32f4.ld -nostartfiles --specs=nano.specs --specs=nosys.specs \
	-Wl,--gc-sections -Wl,--fatal-warnings
STM32 := stm32f4/startup.c stm32f4/uart.c stm32f4/clock.c

# The link must not pull in malloc (no dynamic memory): check the symbol table.
define check_no_heap
	@if arm-none-eabi-nm $(1) | grep -qwE 'malloc|_malloc_r|_sbrk'; then echo "$(1): dynamic memory linked in"; exit 1; fi
endef

cross: $(B)/stm32f407/rig-firmware.elf
$(B)/stm32f407/rig-firmware.elf: stm32f4/board_discovery.c $(STM32) $(CORE) core/*.h stm32f4/*.h stm32f4/stm32f4.ld | $(B)/stm32f407
	$(ARM_CC) $(ARM_CFLAGS) $(ARM_LDFLAGS) -Wl,-Map=$(B)/stm32f407/rig-firmware.map -o $@ stm32f4/board_discovery.c $(STM32) $(CORE)
	$(call check_no_heap,$@)
	$(ARM_OBJCOPY) -O binary $@ $(B)/stm32f407/rig-firmware.bin
	@$(ARM_SIZE) $@ | awk 'NR==2 {printf "STM32F407 Discovery: flash %d bytes (text %d + data %d), RAM %d bytes (data %d + bss %d, incl. 4096 stack)\n", $$1+$$2, $$1, $$2, $$2+$$3, $$2, $$3}'

qemu: $(B)/netduinoplus2/rig-pil.elf
$(B)/netduinoplus2/rig-pil.elf: stm32f4/board_qemu.c $(STM32) $(CORE) $(SIM) core/*.h $(SIM_H) stm32f4/*.h stm32f4/stm32f4.ld | $(B)/netduinoplus2
	$(ARM_CC) $(ARM_CFLAGS) $(ARM_LDFLAGS) -Wl,-Map=$(B)/netduinoplus2/rig-pil.map -o $@ stm32f4/board_qemu.c $(STM32) $(CORE) $(SIM) -lm
	$(call check_no_heap,$@)
	@$(ARM_SIZE) $@ | awk 'NR==2 {printf "netduinoplus2 (QEMU, simulated HAL): flash %d bytes, RAM %d bytes (incl. 4096 stack)\n", $$1+$$2, $$2+$$3}'

PI := 3.141592653589793
qemu-hanging: $(B)/netduinoplus2-hanging/rig-pil.elf
$(B)/netduinoplus2-hanging/rig-pil.elf: stm32f4/board_qemu.c $(STM32) $(CORE) $(SIM) core/*.h $(SIM_H) stm32f4/*.h stm32f4/stm32f4.ld | $(B)/netduinoplus2-hanging
	$(ARM_CC) $(ARM_CFLAGS) -DPHI0=$(PI) -DPSI0=$(PI) $(ARM_LDFLAGS) -o $@ stm32f4/board_qemu.c $(STM32) $(CORE) $(SIM) -lm
	$(call check_no_heap,$@)

# Protocol UART on a pty (QEMU prints "char device redirected to /dev/pts/N"), log UART to a file.
run-qemu: $(B)/netduinoplus2/rig-pil.elf
	$(QEMU) -M netduinoplus2 -nographic -monitor none -serial pty -serial file:$(B)/netduinoplus2/events.csv \
		-kernel $<
