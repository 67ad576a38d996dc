#!/usr/bin/env bash
# The long run, side by side: stage 1 of the quickstart (configs/synthetic_quick_pretrain.yaml)
# trained by the released code and by srpose from the same init on the same feature pairs,
# fp32 both, and their curves overlaid in one picture.
#
# Usage: scripts/train_side_by_side.sh --srpose-repo PATH [--out DIR] [--srpose BIN]
#            [--threads N] [--picture PNG] [--released-python PY] [--bf16] [--force]
#
#   --srpose-repo  checkout of frickyinn/SRPose (the released code; scripts/released_train.py)
#   --released-python  the Python with torch that runs the released code (default
#                  /usr/bin/python3, Debian's python3-torch 1.13)
#   --out          run folder (default runs/side_by_side); --force replaces an existing one
#   --srpose       the srpose binary (default build/srpose)
#   --threads      torch threads of every run (default 2; float sums depend on it)
#   --picture      the overlaid curves (default docs/images/side_by_side.png)
#   --bf16         also (c1) the released code under the CPU's bf16 autocast (bf16-mixed as it
#                  runs on a CPU: the autocast reaches the model) and (c2) srpose bf16 with the
#                  released recipe; needs a CPU with AVX512_BF16 (srpose refuses bf16 without)
#                  and torch 2 in --released-python (torch 1.13's CPU LayerNorm refuses the
#                  bf16 input that autocast hands the released model)
#
# Writes into DIR:
#   pairs/{train,val}/NNNNNN.npz   stage 1's pairs, exported once: every run reads these
#   init/released.ckpt             the released RelPose's seeded init (released layout)
#   init/converted.ckpt            the same weights as srpose loads them
#   released/                      (a1) the released code, released recipe
#   srpose_released_recipe/        (a2) srpose, same init, pairs and recipe, extensions off
#   srpose_extensions/             (b)  srpose, stage 1's own config on the same pairs
#   released_bf16/                 (c1) with --bf16: the released code, CPU bf16 autocast
#   srpose_released_recipe_bf16/   (c2) with --bf16: srpose bf16, same init, pairs and recipe
#   *.log                          each step's output
# and prints a markdown table of the runs to stdout (progress goes to stderr).
# Relative paths given on the command line are taken from the current folder; the runs
# themselves run in the repository root (configs/ and the defaults are relative to it).
set -euo pipefail

PROG=train_side_by_side
ROOT=$(cd "$(dirname "$0")/.." && pwd)
PYTHON=/usr/bin/python3  # Debian's python3-torch: srpose's own scripts

die() { echo "$PROG: error: $*" >&2; exit 1; }
say() { echo "$PROG: $*" >&2; }
absolute() { case $1 in /*) printf '%s\n' "$1" ;; *) printf '%s\n' "$PWD/$1" ;; esac; }

SRPOSE_REPO="" OUT="$ROOT/runs/side_by_side" SRPOSE="$ROOT/build/srpose" THREADS=2
RELEASED_PYTHON=$PYTHON
PICTURE="$ROOT/docs/images/side_by_side.png" FORCE=0 BF16=0
while [ $# -gt 0 ]; do
  case $1 in
    --srpose-repo | --out | --srpose | --threads | --picture | --released-python)
      [ $# -ge 2 ] || die "$1 needs a value (see the usage at the top of $0)"
      case $1 in
        --srpose-repo) SRPOSE_REPO=$(absolute "$2") ;;
        --out) OUT=$(absolute "$2") ;;
        --srpose) SRPOSE=$(absolute "$2") ;;
        --threads) THREADS=$2 ;;
        --picture) PICTURE=$(absolute "$2") ;;
        --released-python) case $2 in */*) RELEASED_PYTHON=$(absolute "$2") ;; *) RELEASED_PYTHON=$2 ;; esac ;;
      esac
      shift 2 ;;
    --force) FORCE=1; shift ;;
    --bf16) BF16=1; shift ;;
    -h | --help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    *) die "unknown argument '$1' (see the usage at the top of $0)" ;;
  esac
done
[ -n "$SRPOSE_REPO" ] || die "--srpose-repo PATH is required (a checkout of frickyinn/SRPose)"
[ -f "$SRPOSE_REPO/model/relpose.py" ] || die "--srpose-repo $SRPOSE_REPO: has no model/relpose.py"
[ -x "$SRPOSE" ] || die "--srpose $SRPOSE: no such executable (build it first)"
[ -x "$PYTHON" ] || die "$PYTHON: not found (Debian's python3 with python3-torch)"
RELEASED_TORCH=$("$RELEASED_PYTHON" -c 'import torch; print(torch.__version__)' 2>/dev/null) ||
  die "--released-python $RELEASED_PYTHON: cannot import torch"
case $THREADS in '' | *[!0-9]* | 0) die "--threads $THREADS: not a positive integer" ;; esac
# bf16 is refused by srpose on a CPU without native bf16: say so before any run starts.
if [ "$BF16" = 1 ]; then
  case $RELEASED_TORCH in
    [2-9].* | [1-9][0-9].*) ;;
    *) die "--bf16: the released model under CPU bf16 autocast needs torch 2 (torch $RELEASED_TORCH's LayerNorm refuses bf16 input with float32 weights): give --released-python" ;;
  esac
  PROBE=$("$SRPOSE" bench --what sgemm --size 64 --runs 1 --warmup 0 --json) ||
    die "--bf16: srpose bench --what sgemm failed: $PROBE"
  "$PYTHON" -c 'import json, sys; sys.exit(not json.loads(sys.argv[1])["cpu"]["native_bf16"])' \
    "$PROBE" || die "--bf16: this CPU has no native bf16 (AVX512_BF16), so srpose refuses bf16"
fi
OUT=${OUT%/}  # srpose compare names each curve after the folder: no trailing slash
if [ -e "$OUT" ] && [ -n "$(ls -A "$OUT" 2>/dev/null)" ]; then
  [ "$FORCE" = 1 ] || die "--out $OUT: not empty (use --force to replace it)"
  rm -rf -- "$OUT"
fi
mkdir -p "$OUT/init" "$(dirname "$PICTURE")"
cd "$ROOT"

CONFIG=configs/synthetic_quick_pretrain.yaml
# Stage 1's model (configs/synthetic_quick.yaml + the pretrain config): 2 layers, 4 heads,
# d_model 64 on 128-d descriptors (SIFT's width, hence features sift), scene task; 128
# keypoints a view. 2000 train pairs in batches of 8 for 4 epochs = 1000 steps.
N_LAYERS=2 NUM_HEADS=4 D_MODEL=64 FEATURES=sift TASK=scene KEYPOINTS=128 SEED=0
EPOCHS=4 BATCH=8 LR=1e-3 PCT_START=0.3
# srpose's own feature cache, if any, stays with this run instead of the repository's.
COMMON_SETS=(cache_dir="$OUT/cache")
FEATURE_SETS=(data.name=features data.root="$OUT/pairs")

# run NAME CMD...: CMD's output into OUT/NAME.log; on failure, one line with the log's last
# line (the error srpose or Python printed); the wall time into WALL[NAME].
declare -A WALL
run() {
  local name=$1 log="$OUT/$1.log" t0 t1 rc=0
  shift
  say "$name: $(printf '%q ' "$@" | cut -c1-300)... (log $log)"
  t0=$(date +%s.%N)
  "$@" >"$log" 2>&1 || rc=$?
  t1=$(date +%s.%N)
  if [ "$rc" != 0 ]; then
    die "$name failed (exit $rc): $(grep -v '^[[:space:]]*$' "$log" | tail -n 1)"
  fi
  WALL[$name]=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.1f", b - a }')
  say "$name: done in ${WALL[$name]} s"
}

# 1. The pairs: stage 1's keypoint-level synthetic pairs as feature pair files, so that the
# released code (which has no synthetic_keypoints dataset) and srpose read the same numbers.
for split in train val; do
  run "export_$split" "$SRPOSE" data --config "$CONFIG" --split "$split" \
    --export-features "$OUT/pairs" --no-progress --set "${COMMON_SETS[@]}"
done

# 2. One init for (a1) and (a2): the released RelPose's own seeded initialisation, and the
# same weights converted for srpose.
run make_init "$RELEASED_PYTHON" scripts/released_train.py --srpose-repo "$SRPOSE_REPO" \
  --make-init "$OUT/init/released.ckpt" --n-layers "$N_LAYERS" --num-heads "$NUM_HEADS" \
  --d-model "$D_MODEL" --features "$FEATURES" --task "$TASK" --num-keypoints "$KEYPOINTS" \
  --seed "$SEED"
run convert_init "$PYTHON" scripts/convert_official_checkpoint.py "$OUT/init/released.ckpt" \
  "$OUT/init/converted.ckpt"

# 3. (a1) The released code with the released recipe (AdamW and OneCycleLR with torch's
# defaults, stepped once per epoch; pairs in order; the sum of the four Huber terms).
run released "$RELEASED_PYTHON" scripts/released_train.py --srpose-repo "$SRPOSE_REPO" \
  --data "$OUT/pairs" --init "$OUT/init/released.ckpt" --out "$OUT/released" \
  --epochs "$EPOCHS" --batch-size "$BATCH" --lr "$LR" --pct-start "$PCT_START" \
  --threads "$THREADS"

# 4. (a2) srpose on the same init, pairs and recipe, its extensions off. Every key that the
# stage-1 config (or its base) sets differently from the released recipe is set back: the
# loss weights (stage 1 weights rotation x10 and drops the translation angles), the
# extensions, grad clipping (the base clips at 1; the release does not), pct_start (the
# base's 0.2), the 1cycle interval (per epoch, as Lightning's default "epoch" interval) and
# the order (no shuffling: the released DataLoader of released_train.py keeps file order).
# AdamW's and OneCycleLR's settings are srpose's defaults, which are torch's; they are named
# here anyway (and checked against the released run's recipe.json below) so that a change of
# defaults cannot make the two recipes drift apart silently.
RELEASED_RECIPE_SETS=(
  model.token_position=false model.cross_init_logit=0
  loss.rotation_angle=1 loss.translation_angle=1 loss.translation=1
  loss.translation_direction=1
  trainer.schedule=epoch trainer.shuffle=false trainer.grad_clip=0
  trainer.epochs="$EPOCHS" trainer.batch_size="$BATCH" trainer.lr="$LR"
  trainer.pct_start="$PCT_START"
  trainer.weight_decay=0.01 trainer.beta2=0.999 trainer.eps=1e-8
  trainer.div_factor=25 trainer.final_div_factor=10000 trainer.anneal=cos
  trainer.cycle_momentum=true trainer.base_momentum=0.85 trainer.max_momentum=0.95
  trainer.max_steps=0 trainer.val_pairs=0 trainer.precision=fp32 trainer.device=cpu
  detector.name=sift
)
"$PYTHON" - "$OUT/released/recipe.json" <<'EOF' || die "the released run's recipe differs from the srpose settings of (a2) (see above)"
import json, sys
r = json.load(open(sys.argv[1]))
want = {"weight_decay": 0.01, "betas": [0.9, 0.999], "eps": 1e-8, "amsgrad": False,
        "div_factor": 25.0, "final_div_factor": 1e4, "three_phase": False,
        "anneal_strategy": "cos", "cycle_momentum": True, "base_momentum": 0.85,
        "max_momentum": 0.95, "precision": "fp32", "shuffle": False}
bad = {k: (r.get(k), v) for k, v in want.items() if r.get(k) != v}
if bad:
    print("train_side_by_side: released recipe.json has (found, expected) " + repr(bad),
          file=sys.stderr)
    sys.exit(1)
EOF
run srpose_released_recipe "$SRPOSE" train --config "$CONFIG" --init "$OUT/init/converted.ckpt" \
  --out "$OUT/srpose_released_recipe" --threads "$THREADS" --no-progress \
  --set "${COMMON_SETS[@]}" "${FEATURE_SETS[@]}" "${RELEASED_RECIPE_SETS[@]}" \
  trainer.log_every=1

# 5. (b) srpose with its extensions on: stage 1's config as it is (loss weights, token
# position, sharpened cross-attention init, per-step 1cycle with pct_start 0.2, grad clip 1,
# shuffling with its seed), only the data swapped for the exported pairs and a row per step
# logged. It cannot start from the released init: token_position adds a Linear(2, d) the
# released RelPose does not have, and cross_init_logit is an initialisation of its own, so it
# starts from srpose's seeded init (trainer.seed of the config). Same pairs, 1000 steps.
run srpose_extensions "$SRPOSE" train --config "$CONFIG" --out "$OUT/srpose_extensions" \
  --threads "$THREADS" --no-progress \
  --set "${COMMON_SETS[@]}" "${FEATURE_SETS[@]}" trainer.precision=fp32 trainer.log_every=1

# 6. (c1, c2) bf16 with --bf16: the released code as it runs on a CPU under Lightning's
# bf16-mixed (CPU autocast around the step, which RelPose.forward does not turn off: it turns
# off CUDA's), and srpose bf16 on (a2)'s init, pairs and recipe.
RUNS=(released srpose_released_recipe srpose_extensions)
if [ "$BF16" = 1 ]; then
  run released_bf16 "$RELEASED_PYTHON" scripts/released_train.py --srpose-repo "$SRPOSE_REPO" \
    --data "$OUT/pairs" --init "$OUT/init/released.ckpt" --out "$OUT/released_bf16" \
    --epochs "$EPOCHS" --batch-size "$BATCH" --lr "$LR" --pct-start "$PCT_START" \
    --threads "$THREADS" --bf16 --bf16-model
  run srpose_released_recipe_bf16 "$SRPOSE" train --config "$CONFIG" \
    --init "$OUT/init/converted.ckpt" --out "$OUT/srpose_released_recipe_bf16" \
    --threads "$THREADS" --no-progress --set "${COMMON_SETS[@]}" "${FEATURE_SETS[@]}" \
    "${RELEASED_RECIPE_SETS[@]}" trainer.log_every=1 trainer.precision=bf16
  RUNS+=(released_bf16 srpose_released_recipe_bf16)
fi

# 7. The picture: train loss and validation median rotation error against the step.
run compare "$SRPOSE" compare --curves "$PICTURE" "${RUNS[@]/#/$OUT/}"
say "curves: $PICTURE"

# 8. The table. (b)'s loss is its own weighted sum (10 x rotation, no translation angles),
# so the unweighted sum of the four terms (the released loss) is given for every run too.
WALLS=()
for name in "${RUNS[@]}"; do WALLS+=("$name=${WALL[$name]}"); done
"$PYTHON" - "$OUT" "${WALLS[@]}" <<'EOF'
import csv, math, os, sys

out, walls = sys.argv[1], [w.split("=", 1) for w in sys.argv[2:]]
LABELS = {"released": "(a1) released code, released recipe",
          "srpose_released_recipe": "(a2) srpose, released recipe, extensions off",
          "srpose_extensions": "(b) srpose, stage 1 config, extensions on",
          "released_bf16": "(c1) released code, released recipe, CPU bf16 autocast",
          "srpose_released_recipe_bf16": "(c2) srpose bf16, released recipe, extensions off"}
TERMS = ("loss_rotation_angle", "loss_translation_angle", "loss_translation",
         "loss_translation_direction")
SAME_RECIPE = ("srpose_released_recipe", "released_bf16", "srpose_released_recipe_bf16")


def rows_of(name):
    with open(os.path.join(out, name, "metrics.csv")) as f:
        rows = list(csv.DictReader(f))
    return ([r for r in rows if r["phase"] == "train"], [r for r in rows if r["phase"] == "val"])


def agreement(train, reference):
    """Against (a1), step for step: the largest relative difference of the finite losses of
    the first 100 steps, and the first step where they differ by more than 1e-5 ("-": none)."""
    rel = [(r["step"], abs(float(r["loss"]) - y) / abs(y)) for r, y in zip(train, reference)
           if math.isfinite(float(r["loss"]))]
    first = next((step for step, d in rel if d > 1e-5), "-")
    return f"{max(d for _, d in rel[:100]):.1e} | {first}"


reference = [float(r["loss"]) for r in rows_of("released")[0]]
print("| run | steps | final train loss (mean of last 50 steps) | released loss (4 terms "
      "unweighted, last 50) | val median rot. error per epoch (deg) | loss vs (a1): max rel. "
      "diff., first 100 steps | first step > 1e-5 | first non-finite step | wall time (s) |")
print("|---|---|---|---|---|---|---|---|---|")
for name, wall in walls:
    train, val = rows_of(name)
    last = train[-50:]
    mean = lambda xs: sum(xs) / len(xs)
    losses = [float(r["loss"]) for r in train]
    loss = mean(losses[-50:])
    plain = mean([sum(float(r[t]) for t in TERMS) for r in last])
    per_epoch = " / ".join("%.2f" % float(r["val_median_rot_deg"]) for r in val)
    vs = agreement(train, reference) if name in SAME_RECIPE else "- | -"
    nan = next((r["step"] for r in train if not math.isfinite(float(r["loss"]))), "-")
    print(f"| {LABELS[name]} | {train[-1]['step']} | {loss:.4f} | {plain:.4f} | {per_epoch} "
          f"| {vs} | {nan} | {wall} |")
EOF
