#!/bin/sh
# System packages of the reproduction page test (tests/test_reproduce.py):
# Debian's headless-capable Chromium, installed only when missing. Needs root (CI container).
set -eu
if command -v chromium >/dev/null 2>&1; then
    exit 0
fi
export DEBIAN_FRONTEND=noninteractive
apt-get -o DPkg::Lock::Timeout=900 update -qq
apt-get -o DPkg::Lock::Timeout=900 install -y -qq --no-install-recommends chromium
