#!/usr/bin/env bash
# Idempotent set-up on Debian 12: installs the apt packages crossid needs (only those that
# are missing), then configures and builds into build/ (Release, Ninja when present).
#   scripts/setup.sh [extra cmake args...]     (EXTRA_PACKAGES="..." installs more)
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(g++ cmake ninja-build pkg-config
  libeigen3-dev libceres-dev libboost-program-options-dev libfmt-dev libyaml-cpp-dev
  nlohmann-json3-dev libgtest-dev libgmock-dev libbenchmark-dev gnuplot-nox zlib1g-dev python3 python3-numpy
  python3-pythran libsqlite3-dev libssl-dev sqlite3 pybind11-dev python3-dev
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

# The Python module (docs/python.md), installed where Debian's python3 finds it: as root under the
# prefix (/usr/local/lib/python3.X/dist-packages), otherwise in the user's site-packages.
if [ -f "$BUILD_DIR/python/crossid/__init__.py" ] && [ "${CROSSID_INSTALL_PYTHON:-1}" = 1 ]; then
  if [ "$(id -u)" -eq 0 ]; then
    cmake --install "$BUILD_DIR" --component python >/dev/null
  else
    user_site=$(/usr/bin/python3 -m site --user-site)
    mkdir -p "$user_site"
    rm -rf "$user_site/crossid"
    cp -r "$BUILD_DIR/python/crossid" "$user_site/crossid"
  fi
  echo "setup: the Python module: $(cd / && /usr/bin/python3 -c 'import crossid, os; print(os.path.dirname(crossid.__file__))')" >&2
fi
