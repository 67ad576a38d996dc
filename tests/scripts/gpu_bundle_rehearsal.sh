#!/usr/bin/env bash
# The GPU bundle's rehearsal on the CPU (issue 30; ctest Scripts.GpuBundleRehearsal): what
# scripts/gpu_bundle.sh made must run on a machine like the lent one, checked here before a
# GPU minute is spent. Skipped (exit 77) where there is no bundle: building it (static
# OpenCV, the CUDA LibTorch) takes about an hour on two cores, beyond CI's budget.
#   1. `readelf -d`: the binary needs only glibc, libstdc++ / libgcc, the torch and CUDA
#      libraries and what lib/ holds; its RUNPATH is $ORIGIN/lib.
#   2. What would travel (the tracked tree + the bundle) fits 60 MiB.
#   3. scripts/gpu_check.sh --device cpu --small --bundle runs the bundled binary with
#      LD_LIBRARY_PATH set to the torch libraries and lib/ only, and with Debian's OpenCV,
#      yaml-cpp, spdlog and fmt hidden (scripts/hide_system_libs.sh), which must stop the
#      default build's binary from starting (so the hiding is real).
# Usage: gpu_bundle_rehearsal.sh BUNDLE TORCH_LIB [DEFAULT_BUILD_SRPOSE]
set -uo pipefail
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
BUNDLE=$1 TORCH_LIB=$2 DEFAULT=${3:-}
if [[ ! -x $BUNDLE/srpose || ! -d $TORCH_LIB ]]; then
  echo "skipped: no GPU bundle at $BUNDLE or no torch libraries at $TORCH_LIB (scripts/gpu_bundle.sh makes both)"
  exit 77
fi
if ! unshare -m true 2> /dev/null; then
  echo "skipped: no private mount namespace here (unshare -m needs root): the hidden-library run cannot be rehearsed"
  exit 77
fi
fail() { echo "gpu_bundle_rehearsal: FAIL: $*"; exit 1; }
cd "$ROOT" || exit 1

# 1. What the binary needs.
readelf -d "$BUNDLE/srpose" > /tmp/rehearsal_readelf.$$ || fail "readelf -d $BUNDLE/srpose"
runpath=$(sed -n 's/.*(RUNPATH).*\[\(.*\)\]/\1/p' /tmp/rehearsal_readelf.$$)
[[ $runpath == '$ORIGIN/lib' ]] || fail "RUNPATH is '$runpath', not \$ORIGIN/lib"
nvidia=$(dirname "$(dirname "$TORCH_LIB")")/nvidia
for lib in $(sed -n 's/.*(NEEDED).*\[\(.*\)\]/\1/p' /tmp/rehearsal_readelf.$$); do
  case $lib in
    libc.so.6 | libm.so.6 | libdl.so.2 | libpthread.so.0 | librt.so.1 | ld-linux-x86-64.so.2 | libstdc++.so.6 | libgcc_s.so.1) continue ;;
  esac
  [[ -f $BUNDLE/lib/$lib || -f $TORCH_LIB/$lib ]] && continue
  compgen -G "$nvidia/*/lib/$lib" > /dev/null && continue
  fail "the bundled srpose needs $lib, which is neither system C/C++ runtime, torch/CUDA nor in $BUNDLE/lib"
done
rm -f /tmp/rehearsal_readelf.$$
echo "1. readelf -d: RUNPATH \$ORIGIN/lib; NEEDED: glibc, libstdc++/libgcc, torch/CUDA, lib/ ($(ls "$BUNDLE/lib" | tr '\n' ' '))"

# 2. The size of what travels.
tree=$(git ls-files -z | xargs -0 stat -c %s 2> /dev/null | awk '{ s += $1 } END { print s }')
bundle=$(du -sb "$BUNDLE" | cut -f1)
total=$((tree + bundle))
awk -v t="$tree" -v b="$bundle" 'BEGIN { printf "2. tracked tree %.1f MiB + bundle %.1f MiB = %.1f MiB (budget 60 MiB; the device tool carries 64)\n", t / 2^20, b / 2^20, (t + b) / 2^20 }'
((total <= 60 * 1048576)) || fail "tree + bundle is over 60 MiB"

# 3. The hiding is real: the default build's binary (Debian's OpenCV) cannot start under it.
if [[ -n $DEFAULT ]]; then
  if scripts/hide_system_libs.sh "$DEFAULT" --version > /dev/null 2>&1; then
    fail "$DEFAULT still starts with the system libraries hidden"
  fi
  echo "3. with the system libraries hidden, $DEFAULT does not start (as on the lent machine)"
fi
bash scripts/gpu_check.sh --device cpu --small --bundle "$BUNDLE" --torch-lib "$TORCH_LIB" \
  --hide-system-libs || fail "gpu_check.sh with the bundle: $? rows failed"
echo "gpu_bundle_rehearsal: passed"
