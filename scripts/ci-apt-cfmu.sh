#!/usr/bin/env bash
# Debian packages of the C FMUs' portability tests: mingw-w64 cross-compiles the win64 /
# x86_64-windows binaries and the C host for Windows; wine runs that host on them; cmake is what
# fmpy's build_platform_binary rebuilds the binaries from sources/ with (tests/test_cfmu.py).
exec bash "$(dirname "$0")/apt-ensure.sh" ci-apt-cfmu gcc-mingw-w64-x86-64 wine cmake
