#!/usr/bin/env bash
# Installs (idempotently) every Debian package srpose needs and builds it into build/.
# Usage: scripts/setup.sh [extra cmake args...]
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(build-essential cmake ninja-build pkg-config git
  libtorch-dev libopencv-dev libeigen3-dev libyaml-cpp-dev libspdlog-dev libgtest-dev
  nlohmann-json3-dev libgloo-dev zlib1g-dev libopenblas0-pthread python3 python3-torch python3-numpy)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -q || echo "setup: apt-get update failed, trying the cached package lists"
  $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

# LibTorch must run on OpenBLAS, not Debian's reference BLAS (~8x slower products).
if command -v update-alternatives >/dev/null; then
  for alt in libblas.so.3-x86_64-linux-gnu liblapack.so.3-x86_64-linux-gnu; do
    target=$(update-alternatives --list "$alt" 2>/dev/null | grep openblas-pthread | head -n1 || true)
    if [ -n "$target" ]; then
      current=$(readlink -f "/etc/alternatives/$alt" 2>/dev/null || true)
      [ "$current" = "$(readlink -f "$target")" ] || ${SUDO:-} update-alternatives --set "$alt" "$target" >/dev/null
    fi
  done
fi

JOBS=${SRPOSE_JOBS:-$(nproc)}
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release "$@"
cmake --build build -j "$JOBS"
echo "setup: built build/srpose"
