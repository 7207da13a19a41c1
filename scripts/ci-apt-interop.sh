#!/usr/bin/env bash
# System packages for the interoperability work (issue 14): gcc and the C library headers build the
# FMUs' loader shim (pendubot build), the C controller FMU of docs/byo_controller.md and the C host
# of tests/hosts/fmi2_host.c; valgrind checks that host's memory use with our FMUs loaded
# (tests/test_interop.py). Installs only what is missing.
set -euo pipefail
missing=()
if ! command -v gcc >/dev/null || ! echo '#include <dlfcn.h>' | gcc -E - >/dev/null 2>&1; then
    missing+=(gcc libc6-dev)
fi
command -v valgrind >/dev/null || missing+=(valgrind)
if [ ${#missing[@]} -gt 0 ]; then
    apt-get update
    apt-get install -y --no-install-recommends "${missing[@]}"
fi
