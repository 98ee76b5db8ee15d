# Shared by tools/setup, tools/test, tools/demo and tools/bench: the Debian 12
# packages thermocell needs, installed only when missing, and the CMake build.
# shellcheck shell=bash

THERMOCELL_ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)

# libusb-1.0-0-dev: aravis-0.8.pc names libusb-1.0 as a requirement. assimp-utils:
# an independent reader that the export tests open our PLY, VRML and glTF files with.
# mbpoll: an independent Modbus client that the PLC server tests talk to.
# libocct-*: OpenCASCADE, for STEP and IGES parts (and the tests' CAD files).
# libjs-three: three.js r111, which the live page loads from the daemon (no CDN).
# chromium: the browser tests (headless, driven over the DevTools protocol) and the
# daemon's report.pdf, with fonts-dejavu-core (the page's font: without recommends,
# Chromium brings none); poppler-utils: the tests read that PDF back.
# python3: tools/pod-refit, the independent refit of a POD study.
THERMOCELL_PACKAGES=(
  cmake ninja-build g++ pkg-config
  libboost-dev libboost-system-dev libeigen3-dev libopencv-dev
  libspdlog-dev libyaml-cpp-dev libpugixml-dev nlohmann-json3-dev libcli11-dev
  libaravis-dev libusb-1.0-0-dev libmodbus-dev libsystemd-dev
  libocct-data-exchange-dev libocct-modeling-algorithms-dev
  libmosquitto-dev libjs-three
  catch2
  assimp-utils mbpoll mosquitto chromium fonts-dejavu-core poppler-utils python3
)

say() { printf '%s\n' "$*" >&2; }

# install_missing_packages [PACKAGE...]: the given ones, or THERMOCELL_PACKAGES.
install_missing_packages() {
  local wanted=("$@")
  [ ${#wanted[@]} -eq 0 ] && wanted=("${THERMOCELL_PACKAGES[@]}")
  local missing=()
  for package in "${wanted[@]}"; do
    dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed" || missing+=("$package")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  say "thermocell: installing missing Debian packages: ${missing[*]}"
  local sudo=()
  if [ "$(id -u)" -ne 0 ]; then
    command -v sudo >/dev/null || { say "thermocell: need root or sudo to install: ${missing[*]}"; exit 1; }
    sudo=(sudo)
  fi
  "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -qq
  "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}"
}

# build PRESET [extra cmake arguments...]
build() {
  local preset=$1
  shift
  cmake -S "$THERMOCELL_ROOT" --preset "$preset" "$@" >&2
  cmake --build --preset "$preset" -j "$(nproc)" >&2
}

build_dir() { echo "$THERMOCELL_ROOT/build/$1"; }
