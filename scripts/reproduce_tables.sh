#!/usr/bin/env bash
# Converts the released checkpoints of CKPT_DIR, evaluates each on its dataset under
# DATA_ROOT and prints every paper table with the published numbers beside ours.
# Usage: scripts/reproduce_tables.sh DATA_ROOT CKPT_DIR [--out DIR] [--srpose PATH] [--limit N]
# (details: scripts/reproduce_tables.py; published numbers: scripts/paper_tables.json)
set -euo pipefail
exec /usr/bin/python3 "$(dirname "$0")/reproduce_tables.py" "$@"
