#!/bin/sh
# Open3D's wheel links against libusb-1.0; install it with apt when it is missing.
set -e
if ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then exit 0; fi
echo "tacit: installing system library libusb-1.0-0 (needed by open3d) ..."
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq libusb-1.0-0 >/dev/null
