#!/usr/bin/env bash
# Usage: bash scripts/apt-ensure.sh NAME PACKAGE [PACKAGE ...]
# Installs the Debian packages that are missing, for the tests of NAME (sourced by nothing: each
# scripts/ci-apt-*.sh calls it with its list). Nothing to do when every package is installed; as
# root it runs apt-get, otherwise sudo (non-interactively). When the packages cannot be installed
# (no root and no sudo, no package mirror, an apt error) it prints one line and exits 0: the tests
# that need them skip, naming what is missing, and the other tests run.
set -uo pipefail
name=$1
shift
missing=()
for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
if [ "$(id -u)" -eq 0 ]; then
    as_root=()
elif command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
    as_root=(sudo -n)
else
    echo "$name: cannot install ${missing[*]} (not root and no passwordless sudo): the tests that need them skip"
    exit 0
fi
echo "$name: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
if ! timeout 900 "${as_root[@]}" apt-get -o DPkg::Lock::Timeout=600 update -qq >/dev/null 2>&1 \
   || ! timeout 1800 "${as_root[@]}" apt-get -o DPkg::Lock::Timeout=600 install -y -qq --no-install-recommends \
        "${missing[@]}" >/dev/null 2>&1; then
    echo "$name: apt-get could not install ${missing[*]} (no package mirror or an apt error): the tests that need them skip"
fi
exit 0
