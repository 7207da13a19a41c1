#!/usr/bin/env bash
# Debian packages of the reproduction page test (tests/test_reproduce.py): a headless Chromium
# that renders the page to a screenshot.
exec bash "$(dirname "$0")/apt-ensure.sh" ci-apt-repro chromium
