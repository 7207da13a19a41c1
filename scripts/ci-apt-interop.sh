#!/usr/bin/env bash
# Debian packages of the interoperability tests: gcc and the C library headers build the FMUs'
# loader shim (pendubot build), the C controller FMU of docs/byo_controller.md and the C host of
# tests/hosts/fmi2_host.c; valgrind checks that host's memory use with the FMUs loaded
# (tests/test_interop.py).
exec bash "$(dirname "$0")/apt-ensure.sh" ci-apt-interop gcc libc6-dev valgrind
