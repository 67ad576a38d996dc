#!/usr/bin/env bash
# Prints every table of the paper with ours beside it: the released checkpoints of CKPT_DIR
# evaluated on their datasets under DATA_ROOT, the sweeps' ablation and detector runs, our
# configs' hyper-parameters; "not run here: <what is missing>" where ours is absent.
# Usage: scripts/reproduce_tables.sh [DATA_ROOT [CKPT_DIR]] [--out DIR] [--sweeps DIR]
#                                    [--srpose PATH] [--limit N]
# (details: scripts/reproduce_tables.py; the paper's numbers: scripts/paper_tables.json)
set -euo pipefail
exec /usr/bin/python3 "$(dirname "$0")/reproduce_tables.py" "$@"
