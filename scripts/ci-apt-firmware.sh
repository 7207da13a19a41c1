#!/bin/sh
# Debian packages the firmware build and tests need (firmware/, tests/test_firmware.py):
# host C compiler and make, cmocka for the host unit tests, the arm-none-eabi cross
# toolchain with newlib, and QEMU for the processor-in-the-loop run.
# Installs only what is missing; one quiet apt-get update when something is.
set -eu
PACKAGES="gcc make libcmocka-dev gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm"
missing=""
for p in $PACKAGES; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
[ -z "$missing" ] && exit 0
SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
echo "ci-apt-firmware: installing$missing"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq $missing >/dev/null
