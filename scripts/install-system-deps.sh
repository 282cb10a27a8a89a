#!/bin/sh
# The system packages tacit needs, installed with apt when missing: libusb-1.0-0 (Open3D's wheel
# links against it) and chromium-driver (Chromium and its WebDriver, for the browser tests of
# the oracle page; the tests skip, saying why, without them).
set -e
PACKAGES=""
ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0' || PACKAGES="$PACKAGES libusb-1.0-0"
command -v chromedriver >/dev/null 2>&1 || PACKAGES="$PACKAGES chromium-driver"
[ -n "$PACKAGES" ] || exit 0
echo "tacit: installing system packages:$PACKAGES ..."
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
$SUDO apt-get update -qq
# shellcheck disable=SC2086 (one word per package)
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq $PACKAGES >/dev/null
