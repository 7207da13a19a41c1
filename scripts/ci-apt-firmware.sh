#!/usr/bin/env bash
# Debian packages of the firmware build and tests (firmware/, tests/test_firmware.py): host C
# compiler and make, cmocka for the host unit tests, the arm-none-eabi cross toolchain with newlib,
# and QEMU for the processor-in-the-loop run.
exec bash "$(dirname "$0")/apt-ensure.sh" ci-apt-firmware \
    gcc make libcmocka-dev gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm
