#!/usr/bin/env bash
# Regenerates the pictures of docs/ that no run writes: the synthetic pairs of each task
# (docs/images/synthetic_pairs_<task>.png). Usage: scripts/make_docs_pictures.sh [build dir]
set -euo pipefail
cd "$(dirname "$0")/.."
SRPOSE=${1:-build}/srpose
for task in scene object mapfree; do
  "$SRPOSE" data --set data.name=synthetic --set data.synthetic.task=$task \
    --set data.synthetic.val_pairs=40 --set data.synthetic.pairs_per_scene=4 \
    --set data.synthetic.texture_bank=12 --split val --limit 3 \
    --grid docs/images/synthetic_pairs_$task.png
done
