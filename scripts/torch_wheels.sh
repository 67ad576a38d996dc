#!/usr/bin/env bash
# LibTorch 2.11 for CUDA 13.0 from PyPI's torch wheel and the nvidia-* wheels it links
# (pinned with hashes in scripts/cuda_wheels.txt), unpacked into .deps/torch-2.11.0/: the
# LibTorch of `setup.sh --cuda` and of `gpu_bundle.sh`. Prints the unpacked folder on its
# last line (torch/ and nvidia/ beside each other as in site-packages, so the RUNPATH of
# torch/lib, $ORIGIN/../../nvidia/*/lib, finds the CUDA libraries).
set -euo pipefail
cd "$(dirname "$0")/.."

TORCH_VERSION=2.11.0
DEPS=$PWD/.deps/torch-$TORCH_VERSION
WHEELS=$PWD/.deps/wheels

# The exact files of scripts/cuda_wheels.txt (cp311 manylinux x86_64; any Python's torch
# wheel carries the same LibTorch), checked against their hashes.
fetch_wheels() {
  local platforms=()
  for tag in manylinux_2_28 manylinux_2_27 manylinux_2_25 manylinux_2_18 manylinux_2_17 \
    manylinux2014 manylinux_2_12 manylinux2010 manylinux_2_5 manylinux1; do
    platforms+=(--platform "${tag}_x86_64")
  done
  mkdir -p "$WHEELS"
  /usr/bin/python3 -m pip download -q --no-deps --only-binary=:all: --require-hashes \
    --python-version 3.11 --implementation cp "${platforms[@]}" -d "$WHEELS" \
    -r scripts/cuda_wheels.txt >&2
}

# Only the C++ parts. The wheel's bundled fmt headers (fmt 12) are left out: spdlog is
# Debian's, built against Debian's fmt 9, and every srpose file must see that one.
unpack_wheels() {
  local stamp=$DEPS/.complete
  if [ -f "$stamp" ] && cmp -s "$stamp" scripts/cuda_wheels.txt; then return; fi
  rm -rf "$DEPS" "$DEPS.tmp"
  mkdir -p "$DEPS.tmp"
  unzip -q -o "$WHEELS"/torch-"$TORCH_VERSION"-*.whl 'torch/lib/*' 'torch/include/*' \
    'torch/share/*' -x 'torch/include/fmt/*' -d "$DEPS.tmp"
  for w in "$WHEELS"/nvidia_*.whl; do
    unzip -q -o "$w" 'nvidia/*' -d "$DEPS.tmp"
  done
  cp scripts/cuda_wheels.txt "$DEPS.tmp/.complete"
  mv "$DEPS.tmp" "$DEPS"
}

if ! { [ -f "$DEPS/.complete" ] && cmp -s "$DEPS/.complete" scripts/cuda_wheels.txt; }; then
  fetch_wheels
  unpack_wheels
fi
echo "$DEPS"
