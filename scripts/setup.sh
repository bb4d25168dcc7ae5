#!/usr/bin/env bash
# Installs what magcal needs to build and test (Debian packages), only when something is missing,
# then configures and builds into build/ (arguments are passed to cmake's configure). Idempotent: a
# second run installs nothing.
#
# When another process (an unattended upgrade, another apt-get) holds the package lock, apt-get
# waits for it, up to 5 minutes, instead of failing at once: -o DPkg::Lock::Timeout=300 covers
# dpkg's lock, and an `apt-get update` that finds its package lists locked is retried every 5 s
# until the same deadline.
#
# ccache (installed here) is used as the compiler launcher when present, unless the arguments name
# a CMAKE_CXX_COMPILER_LAUNCHER; the build does not need it (CCACHE_DISABLE=1 turns it off).
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(cmake g++ make pkg-config ccache libeigen3-dev libcli11-dev nlohmann-json3-dev libfmt-dev
          libssl-dev libgtest-dev libgmock-dev libbenchmark-dev time bc clang libclang-rt-14-dev
          python3 chromium libncurses-dev libserialport-dev tmux pybind11-dev python3-pybind11
          python3-dev python3-numpy python3-dask python3-distributed python3-pytest gcc-arm-none-eabi
          libnewlib-arm-none-eabi libstdc++-arm-none-eabi-newlib qemu-system-arm)
apt_lock_timeout_s=300

# apt_get ARGS...: apt-get ARGS as root, waiting for the package lock (see above).
apt_get() {
  local deadline=$((SECONDS + apt_lock_timeout_s)) status errors
  errors=$(mktemp)
  while true; do
    status=0
    LC_ALL=C $SUDO env DEBIAN_FRONTEND=noninteractive \
      apt-get -o DPkg::Lock::Timeout="$apt_lock_timeout_s" "$@" 2> >(tee "$errors" >&2) || status=$?
    wait  # for tee
    if ((status == 0)); then break; fi
    if ! grep -q "Could not get lock" "$errors"; then rm -f "$errors"; return "$status"; fi
    if ((SECONDS >= deadline)); then
      echo "setup: the package lock was still held after $((apt_lock_timeout_s / 60)) minutes;" \
        "run ./scripts/setup.sh again once the other apt-get or dpkg has finished" >&2
      rm -f "$errors"
      return "$status"
    fi
    echo "setup: another process holds the package lock; waiting for it (until" \
      "$((apt_lock_timeout_s / 60)) minutes have passed)" >&2
    sleep 5
  done
  rm -f "$errors"
}

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]} (if another apt-get or dpkg holds the package lock, this" \
    "waits for it, up to $((apt_lock_timeout_s / 60)) minutes)"
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
  apt_get update -qq
  apt_get install -y -qq --no-install-recommends "${missing[@]}"
fi

launcher=()
if command -v ccache > /dev/null && [[ "$*" != *CMAKE_CXX_COMPILER_LAUNCHER* ]]; then
  launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
fi
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release "${launcher[@]}" "$@" > build-configure.log 2>&1 ||
  { cat build-configure.log; exit 1; }
cmake --build build -j2
