#!/usr/bin/env bash
# The main job on built-in synthetic data, from a fresh Debian bookworm machine:
# install + build, pretrain on clean keypoint-level synthetic pairs
# (configs/synthetic_quick_pretrain.yaml), then on keypoint-level pairs as ambiguous as
# RootSIFT's (configs/synthetic_quick_sift_like.yaml), fine-tune on the synthetic renderer
# (configs/synthetic_quick.yaml), evaluate on held-out rendered test pairs beside SIFT +
# RANSAC on the same pairs, and print the table and where the curves are. About 11 to 16
# min on a 2-core AVX-512 machine once built (Zen 5), 22 or more without AVX-512, where
# training keeps the plain attention ops at these sizes (docs/RESULTS.md).
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
scripts/setup.sh

RUN=${SRPOSE_QUICKSTART_RUN:-runs/quickstart-$(date +%Y%m%d-%H%M%S)}
# Float sums depend on the thread count: docs/RESULTS.md's numbers are those of 2 threads.
THREADS=${SRPOSE_QUICKSTART_THREADS:-2}
CONFIG=configs/synthetic_quick.yaml
build/srpose train --config configs/synthetic_quick_pretrain.yaml --out "$RUN/pretrain" \
  --threads "$THREADS" "$@"
build/srpose train --config configs/synthetic_quick_sift_like.yaml --init "$RUN/pretrain/last.ckpt" \
  --out "$RUN/sift_like" --threads "$THREADS" "$@"
build/srpose train --config "$CONFIG" --init "$RUN/sift_like/last.ckpt" --out "$RUN/train" \
  --threads "$THREADS" "$@"
build/srpose eval --config "$CONFIG" --checkpoint "$RUN/train/best.ckpt" \
  --method srpose,sift-ransac --split test --qualitative 4 --threads "$THREADS" --out "$RUN/eval"

echo
echo "training curves:  $RUN/train/curves.png (keypoint stages: $RUN/{pretrain,sift_like}/curves.png)"
echo "metrics per step: $RUN/train/metrics.csv"
echo "evaluation:       $RUN/eval/summary.md (pictures in $RUN/eval)"
echo "quickstart took $(( $(date +%s) - start )) s"
