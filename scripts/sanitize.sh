#!/usr/bin/env bash
# Builds the parser, dataset, checkpoint and fuzz-corpus unit tests with clang, ASan and
# UBSan in build-san/ (shared with scripts/fuzz.sh) and runs them. LibTorch itself is not
# instrumented; see scripts/sanitizer_env.sh and docs/RELIABILITY.md.
# Usage: scripts/sanitize.sh [TEST_BINARY ...]   the parser tests below, or the binaries named
#        scripts/sanitize.sh --all                  every ctest test (the whole build; ~40 min on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/sanitizer_env.sh
if [ "${1:-}" = "--all" ]; then
  srpose_sanitized_tree build-san
  ninja -C build-san -j "${SRPOSE_JOBS:-2}"
  # Sanitized code runs several times slower: the per-test timeouts are scaled up.
  if ctest --test-dir build-san -j "${SRPOSE_JOBS:-2}" --timeout 3000 --output-on-failure \
      > build-san/ctest.log 2>&1; then
    echo "sanitize --all: $(grep -E 'tests passed' build-san/ctest.log)"
  else
    grep -E 'tests passed|Failed|\*\*\*' build-san/ctest.log | tail -n 40
    echo "sanitize --all: FAILED (build-san/ctest.log)"
    exit 1
  fi
  exit 0
fi
DEFAULT=(core_config_test core_npz_test core_zip_test core_pickle_check_test model_checkpoint_test fuzz_corpus_test
  datasets_colmap_test datasets_matterport_mapfree_test datasets_scannet_test
  datasets_megadepth_test datasets_object_loaders_test)
TESTS=("${@}")
[ $# -gt 0 ] || TESTS=("${DEFAULT[@]}")
srpose_sanitized_tree build-san
ninja -C build-san -j "${SRPOSE_JOBS:-2}" "${TESTS[@]}"
status=0
for t in "${TESTS[@]}"; do
  bin=$(find build-san/tests -name "$t" -type f -perm -u+x | head -n1)
  if "$bin" --gtest_brief=1 > "build-san/$t.log" 2>&1; then
    echo "sanitize $t: $(grep -o 'PASSED.*' "build-san/$t.log" | tail -n1)"
  else
    echo "sanitize $t: FAILED (build-san/$t.log)"
    tail -n 30 "build-san/$t.log"
    status=1
  fi
done
exit $status
