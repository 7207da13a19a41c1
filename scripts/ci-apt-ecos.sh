#!/usr/bin/env bash
# Debian packages of the Ecos tests: the ecos binaries and libecosc.so of the ecospy wheel link
# against oneTBB's runtime, libtbb.so.12 (tests/test_ecos.py).
exec bash "$(dirname "$0")/apt-ensure.sh" ci-apt-ecos libtbb12
