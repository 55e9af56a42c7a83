#!/usr/bin/env bash
# Installs the Debian 12 packages nidmpc builds against, only those that are missing.
# With --fuzz, also Debian's clang 14 and its sanitizer and libFuzzer runtimes (the fuzz step).
set -euo pipefail

packages=(build-essential make git libeigen3-dev libsundials-dev libgtest-dev libgmock-dev
          libbenchmark-dev
          # The MQTT broker the network tests and bench/network_fleet.py start on 127.0.0.1.
          mosquitto)
if [ "${1:-}" = "--fuzz" ]; then packages+=(clang-14 libclang-rt-14-dev); fi
# Cross compilers and qemu-user for the aarch64 and armhf builds of the test suite (on amd64;
# elsewhere those tests say they are skipped).
if [ "$(dpkg --print-architecture)" = "amd64" ]; then
  packages+=(g++-aarch64-linux-gnu g++-arm-linux-gnueabihf qemu-user)
else
  echo "setup-system: not amd64: the aarch64/armhf cross tests will be skipped"
fi
# A bare Debian python3 lacks venv and the headers that the bindings compile against.
if ! python3 -c 'import ensurepip, venv' >/dev/null 2>&1; then packages+=(python3-venv); fi
if ! python3 -c 'import os, sysconfig; raise SystemExit(not os.path.exists(os.path.join(sysconfig.get_paths()["include"], "Python.h")))' >/dev/null 2>&1; then
  packages+=(python3-dev)
fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "setup-system: all Debian packages present"
  exit 0
fi
sudo=""
if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi
echo "setup-system: installing ${missing[*]}"
$sudo apt-get update -qq
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
