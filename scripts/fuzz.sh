#!/usr/bin/env bash
# Fuzzes every parser for a bounded time: scripts/fuzz.sh [SECONDS per target, default 60]
# [TARGET ...]. Builds build-san/ with clang, libFuzzer, ASan and UBSan (installs
# clang-14 and libclang-rt-14-dev when missing), starts each target from its seeds in
# tests/fuzz/corpus/<target>/ and grows that corpus in build-san/corpus/<target>/. A crash
# leaves build-san/crashes/<target>/crash-*: fix it, then keep the input as
# tests/fuzz/regressions/<target>/<name> so that ctest (fuzz_corpus_test) replays it.
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_PER_TARGET=${1:-60}
shift || true
source scripts/sanitizer_env.sh
srpose_sanitized_tree build-san
ALL=(npz feature_pair config checkpoint mapfree_poses mapfree_intrinsics colmap_text colmap_binary
  scannet_npz megadepth_json matterport_json ho3d_json linemod_json)
TARGETS=("$@")
[ $# -gt 0 ] || TARGETS=("${ALL[@]}")
ninja -C build-san -j "${SRPOSE_JOBS:-2}" "${TARGETS[@]/#/fuzz_}"
status=0
for t in "${TARGETS[@]}"; do
  mkdir -p "build-san/corpus/$t" "build-san/crashes/$t"
  log="build-san/fuzz_$t.log"
  if build-san/fuzz/fuzz_"$t" -max_total_time="$SECONDS_PER_TARGET" -rss_limit_mb=4096 \
      -timeout=20 -max_len=65536 -print_final_stats=1 \
      -artifact_prefix="build-san/crashes/$t/" "build-san/corpus/$t" "tests/fuzz/corpus/$t" \
      > "$log" 2>&1; then
    result=ok
  else
    result="CRASH (see $log and build-san/crashes/$t/)"
    status=1
  fi
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo "?")
  echo "fuzz $t: $runs executions in ${SECONDS_PER_TARGET}s: $result"
done
exit $status
