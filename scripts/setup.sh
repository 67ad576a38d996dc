#!/usr/bin/env bash
# Installs (idempotently) every Debian package srpose needs and builds it.
# Usage: scripts/setup.sh [--python] [--cuda] [extra cmake args...]
#   (no flag)  Debian's LibTorch 1.13 (CPU) into build/: the default build, and CI's.
#   --python   then `pip install .` into .venv/ (a venv over Debian's python3, which has numpy
#              and python3-torch): the srpose Python module, built in the same build folder,
#              so only the module compiles. Use it with .venv/bin/python, or activate .venv.
#   --cuda     LibTorch 2.11 with CUDA 13.0 from PyPI's torch wheel and the nvidia-* wheels
#              it links (pinned with hashes in scripts/cuda_wheels.txt), unpacked into
#              .deps/torch-2.11.0/, built into build-cuda/ against the CUDA toolkit at
#              $CUDA_HOME (default /usr/local/cuda); then runs the whole ctest suite on the CPU.
#              With --python its module goes into .venv-cuda/ (LibTorch 2.11: never beside
#              Debian's torch 1.13 in one process).
# SRPOSE_JOBS sets the build's parallel jobs (default: all cores).
set -euo pipefail
cd "$(dirname "$0")/.."

CUDA=0
PYTHON=0
while [ "${1:-}" = "--cuda" ] || [ "${1:-}" = "--python" ]; do
  [ "$1" = "--cuda" ] && CUDA=1
  [ "$1" = "--python" ] && PYTHON=1
  shift
done

# python3-torch: the tests check that Python reads srpose's checkpoints (and the reverse).
PACKAGES=(build-essential cmake ninja-build lld pkg-config git
  libtorch-dev libopencv-dev libeigen3-dev libyaml-cpp-dev libspdlog-dev libgtest-dev
  nlohmann-json3-dev libgloo-dev zlib1g-dev libopenblas0-pthread libtcmalloc-minimal4 python3 python3-torch python3-numpy python3-opencv
  pybind11-dev python3-dev python3-pytest)
[ "$CUDA" = 1 ] && PACKAGES+=(python3-pip unzip)
[ "$PYTHON" = 1 ] && PACKAGES+=(python3-venv python3-pip)

SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"

install_packages() {
  local missing=()
  for p in "${PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  [ ${#missing[@]} -eq 0 ] && return
  echo "setup: installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -q || echo "setup: apt-get update failed, trying the cached package lists"
  $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
}

# LibTorch must run on OpenBLAS, not Debian's reference BLAS (~8x slower products).
use_openblas() {
  command -v update-alternatives >/dev/null || return 0
  for alt in libblas.so.3-x86_64-linux-gnu liblapack.so.3-x86_64-linux-gnu; do
    target=$(update-alternatives --list "$alt" 2>/dev/null | grep openblas-pthread | head -n1 || true)
    if [ -n "$target" ]; then
      current=$(readlink -f "/etc/alternatives/$alt" 2>/dev/null || true)
      [ "$current" = "$(readlink -f "$target")" ] || $SUDO update-alternatives --set "$alt" "$target" >/dev/null
    fi
  done
}

install_packages
use_openblas
JOBS=${SRPOSE_JOBS:-$(nproc)}

# `pip install .` of the build folder $1 (pyproject.toml) into the venv $2 (.venv for build/,
# .venv-cuda for build-cuda/: the two modules hold different LibTorch versions under one
# name), which sees Debian's numpy, pytest and torch. Without build isolation scikit-build-core (pinned as in
# pyproject.toml) stays in one place, so it keeps the folder's CMake cache (an isolated
# build, in a new temporary environment each time, clears it: a full rebuild); CXX is the
# compiler the folder was configured with (scikit-build-core would set Python's).
pip_install() {
  local venv=$2
  [ -x "$venv/bin/python" ] || /usr/bin/python3 -m venv --system-site-packages "$venv"
  "$venv/bin/python" -m pip install -q --disable-pip-version-check scikit-build-core==0.10.7
  local cxx
  cxx=$(sed -n 's/^CMAKE_CXX_COMPILER:[A-Z]*=//p' "$1/CMakeCache.txt")
  CXX=${cxx:-c++} CMAKE_BUILD_PARALLEL_LEVEL=$JOBS "$venv/bin/python" -m pip install -q \
    --disable-pip-version-check --no-build-isolation . --config-settings=build-dir="$1"
  echo "setup: installed the srpose Python module into $venv ($("$venv/bin/python" -c \
    'import srpose; print(srpose.__version__, srpose.build_info()["libtorch_version"])'))"
}

if [ "$CUDA" = 0 ]; then
  cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release "$@"
  cmake --build build -j "$JOBS"
  echo "setup: built build/srpose"
  [ "$PYTHON" = 1 ] && pip_install build .venv
  exit 0
fi

CUDA_HOME=${CUDA_HOME:-/usr/local/cuda}

# Every srpose object must have compiled against the wheel's headers (none of Debian's
# LibTorch 1.13 in /usr/include, none of the wheel's fmt) and srpose must load the wheel's
# libraries, not Debian's of the same names.
check_cuda_build() {
  local mixed
  mixed=$(ninja -C build-cuda -t deps | grep -E '^ +/usr/include/(torch|ATen|c10|caffe2)/|/torch/include/fmt/' | sort -u | head -n 3 || true)
  [ -z "$mixed" ] || { echo "setup: build-cuda compiled against the wrong headers: $mixed" >&2; exit 1; }
  mixed=$(ldd build-cuda/srpose | grep -E 'lib(torch|c10)[a-z_]*\.so' | grep -v "$DEPS/" || true)
  [ -z "$mixed" ] || { echo "setup: build-cuda/srpose loads another LibTorch: $mixed" >&2; exit 1; }
}

[ -x "$CUDA_HOME/bin/nvcc" ] || { echo "setup: no nvcc at $CUDA_HOME/bin/nvcc (set CUDA_HOME)" >&2; exit 1; }
DEPS=$(scripts/torch_wheels.sh | tail -n 1)

# The CUDA libraries of the wheels first in the RUNPATH, so srpose loads the versions torch
# was built with rather than the toolkit's.
RPATH="$DEPS/torch/lib"
for d in "$DEPS"/nvidia/*/lib; do RPATH="$RPATH;$d"; done
cmake -S . -B build-cuda -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$DEPS/torch" \
  -DCUDAToolkit_ROOT="$CUDA_HOME" -DCMAKE_CUDA_COMPILER="$CUDA_HOME/bin/nvcc" \
  -DTORCH_CUDA_ARCH_LIST=9.0 -DCMAKE_BUILD_RPATH="$RPATH" -DSRPOSE_VENV="$PWD/.venv-cuda" \
  -DPython_EXECUTABLE=/usr/bin/python3 "$@"  # else Torch's own find takes pyenv's, first on PATH
cmake --build build-cuda -j "$JOBS"
check_cuda_build
[ "$PYTHON" = 1 ] && pip_install build-cuda .venv-cuda
echo "setup: built build-cuda/srpose; running the test suite on the CPU"
cd build-cuda
ctest --output-on-failure -j "${SRPOSE_TEST_JOBS:-2}" --timeout 1200
