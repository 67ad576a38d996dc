#!/usr/bin/env bash
# Builds srpose against a CUDA LibTorch and prints the GPU bench table: the regressor at
# 1024 and 2048 keypoints per view (6 layers) in fp32 and bf16, sgemm 2048 and 8192, a
# training step at batch 32 x 1024 in fp32, tf32 and bf16, with and without
# trainer.recompute_layers. GPU memory is the CUDA caching allocator's peak per row.
# Usage: [LIBTORCH=/path/to/libtorch] scripts/bench_gpu.sh [build-dir]
# (default LIBTORCH: the LibTorch inside the python3 torch package, as on the lent GPUs).
set -euo pipefail
cd "$(dirname "$0")/.."
if [[ -z "${LIBTORCH:-}" ]]; then
  LIBTORCH=$(python3 -c 'import os, torch; print(os.path.dirname(torch.__file__))' 2>/dev/null) ||
    { echo "set LIBTORCH to an unpacked CUDA LibTorch (the folder holding share/cmake/Torch)" >&2; exit 2; }
fi
BUILD=${1:-build-gpu}
RUNS=${RUNS:-10}
cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=Release -DSRPOSE_BUILD_TESTS=OFF \
  -DCMAKE_PREFIX_PATH="$LIBTORCH"
cmake --build "$BUILD" --target srpose -j "$(nproc)"
BIN="$BUILD/srpose"
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader || true

OUT=$(mktemp)
trap 'rm -f "$OUT"' EXIT
# A row that fails (out of memory, say) is reported and the table goes on.
row() {
  local err
  if ! err=$("$BIN" bench --device cuda --runs "$RUNS" --json "$@" 2>&1 >>"$OUT"); then
    echo "FAILED $*: $(printf '%s\n' "$err" | tail -n 1)" >>"$OUT"
  fi
}
for p in fp32 bf16; do
  row --what regressor --keypoints 1024 --precision "$p"
  row --what regressor --keypoints 2048 --precision "$p"
  row --what regressor --keypoints 2048 --batch 8 --precision "$p"
done
row --what sgemm --size 2048
row --what sgemm --size 8192
for p in fp32 tf32 bf16; do
  row --what train-step --keypoints 1024 --batch 32 --runs 3 --precision "$p"
  row --what train-step --keypoints 1024 --batch 32 --runs 3 --precision "$p" \
    --set trainer.recompute_layers=true
done

python3 - "$OUT" <<'PY'
import json, sys
lines = [l for l in open(sys.argv[1]) if l.startswith("{") or l.startswith("FAILED")]
print(f"{'what':<14} {'prec':>5} {'kp/size':>8} {'batch':>5} {'median ms':>10} {'min ms':>9} "
      f"{'GFLOP/s':>9} {'pairs/s':>8} {'GPU MB':>8}")
for line in lines:
    if line.startswith("FAILED"):
        print(line.rstrip())
        continue
    r = json.loads(line)
    size = r.get("keypoints", r.get("size", ""))
    what = r["what"] + (" +rc" if r.get("recompute_layers") else "")
    print(f"{what:<14} {r.get('precision', ''):>5} {size:>8} {r.get('batch', ''):>5} "
          f"{r['median_ms']:>10.2f} {r['min_ms']:>9.2f} {r['gflops']:>9.1f} "
          f"{r.get('pairs_per_s', 0):>8.3f} {r.get('gpu_peak_mb', 0):>8.0f}")
PY
