#!/usr/bin/env bash
# System libraries that wheels expect but a bare Debian image lacks: Open3D links libusb-1.0 and
# libgomp. Installs them only when missing (root on CI and dev machines).
set -euo pipefail
missing=()
ldconfig -p | grep -q "libusb-1.0.so.0" || missing+=(libusb-1.0-0)
ldconfig -p | grep -q "libgomp.so.1" || missing+=(libgomp1)
if [ ${#missing[@]} -gt 0 ]; then
  echo "installing system packages: ${missing[*]}"
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
fi
