#!/usr/bin/python3
"""One training config over several seeds and precisions: is bf16 within fp32's seed spread?

Usage: /usr/bin/python3 scripts/seed_spread.py [--srpose build/srpose]
           [--config configs/synthetic_quick_pretrain.yaml] [--seeds 0,1,2]
           [--precisions fp32,bf16] [--threads 2] [--out runs/seed_spread] [--force]
           [--set KEY=VALUE ...] [--json FILE]

Runs `srpose train --config CONFIG --set trainer.seed=S trainer.precision=P
trainer.log_every=1` for every precision and seed, one after another (each into OUT/P_seedS),
and prints a markdown table: each run's final training loss (mean of its last 50 steps), the
last validation's loss,
median rotation error and AUC@20, and its wall time; then, for every precision after the
first, whether each run's final training loss and validation rotation error lie within the
first precision's range over the seeds (its seed spread), and each precision's mean and range.
A precision srpose refuses on this
CPU (bf16 without AVX512_BF16) gets a "refused" row. Progress goes to stderr.
"""
import csv
import json
import os
import shutil
import subprocess
import sys
import time

import make_reference_fixtures
from make_reference_fixtures import OneLineParser

PROG = "seed_spread"
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LAST_ROWS = 50


def fail(message):
    make_reference_fixtures.fail(message, PROG)


def integers(text, flag):
    try:
        values = [int(v) for v in text.split(",")]
    except ValueError:
        fail(f"{flag} {text}: expected comma-separated integers")
    if not values or min(values) < 0 or len(set(values)) != len(values):
        fail(f"{flag} {text}: expected distinct non-negative integers")
    return values


def parse_args(argv):
    p = OneLineParser(prog=PROG, description=__doc__.strip().splitlines()[0])
    p.add_argument("--srpose", default=os.path.join(ROOT, "build", "srpose"))
    p.add_argument("--config", default=os.path.join(ROOT, "configs",
                                                    "synthetic_quick_pretrain.yaml"))
    p.add_argument("--seeds", default="0,1,2")
    p.add_argument("--precisions", default="fp32,bf16")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--out", default=os.path.join(ROOT, "runs", "seed_spread"))
    p.add_argument("--force", action="store_true", help="replace a non-empty --out")
    p.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE",
                   help="more config overrides for every run")
    p.add_argument("--json", help="also write every run's numbers here")
    a = p.parse_args(argv)
    a.seeds = integers(a.seeds, "--seeds")
    a.precisions = a.precisions.split(",")
    for precision in a.precisions:
        if precision not in ("fp32", "bf16"):
            fail(f"--precisions: '{precision}' is not fp32 or bf16")
    if len(set(a.precisions)) != len(a.precisions):
        fail(f"--precisions {','.join(a.precisions)}: a precision twice")
    if a.threads < 1:
        fail(f"--threads {a.threads}: must be >= 1")
    for kv in a.set:
        if "=" not in kv:
            fail(f"--set {kv}: expected KEY=VALUE")
    # The runs start in the repository root: paths given relative to here are made absolute.
    a.srpose, a.config, a.out = (os.path.abspath(x) for x in (a.srpose, a.config, a.out))
    if not os.access(a.srpose, os.X_OK):
        fail(f"--srpose {a.srpose}: not an executable (build first: scripts/setup.sh)")
    if not os.path.isfile(a.config):
        fail(f"--config {a.config}: no such file")
    if os.path.isdir(a.out) and os.listdir(a.out) and not a.force:
        fail(f"--out {a.out}: not empty (use --force to replace it)")
    return a


def train(args, precision, seed):
    """One run: its numbers, or {"error": the line srpose printed}."""
    out = os.path.join(args.out, f"{precision}_seed{seed}")
    command = [args.srpose, "train", "--config", args.config, "--out", out, "--threads",
               str(args.threads), "--no-progress", "--set", f"trainer.seed={seed}",
               f"trainer.precision={precision}", "trainer.log_every=1", *args.set]
    print(f"{PROG}: {precision} seed {seed} -> {out}", file=sys.stderr)
    t0 = time.monotonic()
    done = subprocess.run(command, capture_output=True, text=True, cwd=ROOT)
    wall = time.monotonic() - t0
    if done.returncode != 0:
        lines = done.stderr.strip().splitlines() or [f"exit {done.returncode}"]
        return {"error": lines[-1]}
    with open(os.path.join(out, "metrics.csv")) as f:
        rows = list(csv.DictReader(f))
    train_rows = [r for r in rows if r["phase"] == "train"][-LAST_ROWS:]
    val = [r for r in rows if r["phase"] == "val"]
    if not train_rows or not val:
        return {"error": f"{out}/metrics.csv: no training or validation rows"}
    return {"steps": int(train_rows[-1]["step"]),
            "train_loss": sum(float(r["loss"]) for r in train_rows) / len(train_rows),
            "val_loss": float(val[-1]["loss"]),
            "val_median_rot_deg": float(val[-1]["val_median_rot_deg"]),
            "val_auc20": float(val[-1]["val_auc20"]), "wall_s": wall}


def within(runs, reference, key):
    """'yes' / 'no' for each run's value against the reference runs' [min, max]."""
    values = [r[key] for r in reference.values() if "error" not in r]
    if not values:
        return "-"
    low, high = min(values), max(values)
    return " / ".join("-" if "error" in r else ("yes" if low <= r[key] <= high else "no")
                      for r in runs.values())


def summary(runs, key, form):
    """'mean [min, max]' of the runs that trained ('-' when none did)."""
    values = [r[key] for r in runs.values() if "error" not in r]
    if not values:
        return "-"
    return (f"{form % (sum(values) / len(values))} [{form % min(values)}, "
            f"{form % max(values)}]")


def main(argv):
    args = parse_args(argv)
    if os.path.isdir(args.out):
        shutil.rmtree(args.out)
    os.makedirs(args.out)
    results = {p: {s: train(args, p, s) for s in args.seeds} for p in args.precisions}
    print(f"{os.path.relpath(args.config, ROOT)}, seeds {','.join(map(str, args.seeds))}, "
          f"{args.threads} threads; train loss: mean of the last {LAST_ROWS} steps")
    print()
    print("| precision | seed | steps | final train loss | val loss | val median rot (deg) | "
          "val AUC@20 (%) | wall (s) |")
    print("|---|---|---|---|---|---|---|---|")
    for precision, runs in results.items():
        for seed, r in runs.items():
            if "error" in r:
                state = "refused" if "AVX512_BF16" in r["error"] else "failed"
                print(f"| {precision} | {seed} | {state}: {r['error']} | | | | | |")
                continue
            print(f"| {precision} | {seed} | {r['steps']} | {r['train_loss']:.4f} | "
                  f"{r['val_loss']:.4f} | {r['val_median_rot_deg']:.2f} | "
                  f"{r['val_auc20']:.2f} | {r['wall_s']:.1f} |")
    print()
    for precision, runs in results.items():
        print(f"{precision}: {summary(runs, 'train_loss', '%.4f')} final train loss, "
              f"{summary(runs, 'val_median_rot_deg', '%.2f')} val median rot (deg)")
    first = args.precisions[0]
    for precision in args.precisions[1:]:
        print()
        print(f"{precision} within {first}'s seed spread (seed by seed): final train loss "
              f"{within(results[precision], results[first], 'train_loss')}; val median rot "
              f"{within(results[precision], results[first], 'val_median_rot_deg')}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({p: {str(s): r for s, r in runs.items()} for p, runs in results.items()},
                      f, indent=1)
    failed = [r for runs in results.values() for r in runs.values()
              if "error" in r and "AVX512_BF16" not in r["error"]]
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
