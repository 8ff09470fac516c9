#!/usr/bin/env bash
# Idempotent set-up on Debian 12: installs the apt packages crossid needs (only those that
# are missing), then configures and builds into build/ (Release, Ninja when present).
#   scripts/setup.sh [extra cmake args...]     (EXTRA_PACKAGES="..." installs more)
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(g++ cmake ninja-build pkg-config
  libeigen3-dev libceres-dev libboost-program-options-dev libfmt-dev libyaml-cpp-dev
  nlohmann-json3-dev libgtest-dev libgmock-dev libbenchmark-dev gnuplot-nox zlib1g-dev python3 python3-numpy
  python3-pythran libsqlite3-dev libssl-dev sqlite3
  ${EXTRA_PACKAGES:-})

missing=()
# npm installs the reports' plotting library (lib/report/web) at configure time; a machine may have
# Node.js and npm from elsewhere than Debian's packages.
command -v npm >/dev/null 2>&1 || missing+=(npm)
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}" >&2
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

GEN=()
command -v ninja >/dev/null && GEN=(-G Ninja)
BUILD_DIR=${BUILD_DIR:-build}
if [ ! -f "$BUILD_DIR/CMakeCache.txt" ]; then
  cmake -S . -B "$BUILD_DIR" "${GEN[@]}" -DCMAKE_BUILD_TYPE=Release "$@" >/dev/null
elif [ $# -gt 0 ]; then
  cmake -S . -B "$BUILD_DIR" "$@" >/dev/null  # new options for an existing build
fi
cmake --build "$BUILD_DIR" -j "${JOBS:-2}"
