#!/usr/bin/env bash
# Installs, builds and runs the whole test suite (ctest).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cd build
ctest --output-on-failure -j "${SRPOSE_TEST_JOBS:-2}" --timeout 1200
