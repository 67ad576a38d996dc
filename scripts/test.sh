#!/usr/bin/env bash
# Installs, builds (the Python module too, into .venv) and runs the whole test suite (ctest).
# Usage: scripts/test.sh [--cpu-profile native|avx512|avx2] [ctest args...]
#   (no flag)      the suite on this CPU as it is, then the tests labelled "cpu" (kernels and
#                  refusals that depend on the CPU class) again under SRPOSE_CPU_PROFILE=avx2,
#                  so an AVX-512 or AMX machine also runs what an AVX2-only one does (skipped
#                  where the CPU has no AVX-512: there it is the same run).
#   --cpu-profile  the whole suite with every library capped at that class
#                  (src/srpose/core/cpu_profile.h).
set -euo pipefail
cd "$(dirname "$0")/.."

PROFILE=""
if [ "${1:-}" = "--cpu-profile" ]; then
  PROFILE=${2:?--cpu-profile needs native, avx512 or avx2}
  shift 2
  case "$PROFILE" in
    native | avx512 | avx2) ;;
    *) echo "test: error: --cpu-profile $PROFILE: expected native, avx512 or avx2" >&2; exit 2 ;;
  esac
fi

scripts/setup.sh --python  # the build, and `pip install .` into .venv (Python.Installed)
cd build
# srpose's thread and allocator policy (core/runtime.h: LibraryEnvironment), set here so
# that the ~400 test processes need no re-exec to get it (each would load LibTorch twice).
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-PASSIVE} OPENBLAS_THREAD_TIMEOUT=${OPENBLAS_THREAD_TIMEOUT:-4}
export TCMALLOC_LARGE_ALLOC_REPORT_THRESHOLD=${TCMALLOC_LARGE_ALLOC_REPORT_THRESHOLD:-1099511627776}
run_ctest() { ctest --output-on-failure -j "${SRPOSE_TEST_JOBS:-2}" --timeout 1200 "$@"; }

if [ -n "$PROFILE" ]; then
  SRPOSE_CPU_PROFILE=$PROFILE run_ctest "$@"
  exit 0
fi
run_ctest "$@"
if grep -qw avx512f /proc/cpuinfo; then
  echo "test: the CPU-sensitive tests again as an AVX2-only CPU (SRPOSE_CPU_PROFILE=avx2)"
  SRPOSE_CPU_PROFILE=avx2 run_ctest -L cpu "$@"
else
  echo "test: no AVX-512 on this CPU: the avx2 profile would rerun the same tests; skipped"
fi
