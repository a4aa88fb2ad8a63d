#!/usr/bin/env bash
# Builds the ViSP peer benchmark next to this script.
# Needs a C++ compiler, pkg-config and ViSP (Debian: apt-get install -y libvisp-dev).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
cxx="${CXX:-c++}"
# shellcheck disable=SC2046 # pkg-config prints several words on purpose
"$cxx" -std=c++17 -O2 -DNDEBUG -Wall -Wextra -o "$here/servo_peer" "$here/servo_peer.cpp" \
  -Wl,--as-needed $(pkg-config --cflags --libs visp)
echo "built $here/servo_peer"
