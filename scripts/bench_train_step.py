#!/usr/bin/python3
"""The training step beside the released one, fp32 and bf16: one run, one table.

Usage: /usr/bin/python3 scripts/bench_train_step.py [--srpose build/srpose]
           [--released-srpose PATH --released-lightglue PATH] [--batch 8] [--keypoints 1024]
           [--layers 6] [--threads 2] [--runs 3] [--released-python PY ...]
           [--released-malloc LIB] [--json FILE]

Runs, in one process tree and one time window, interleaved: `srpose bench --what train-step`
in fp32 (trainer.attention=fused, the attention kernel, then =plain, the stock ops),
scripts/bench_released.py --what train-step (the released RelPose, loss lines,
backward and AdamW step as scripts/released_train.py runs them, Debian's python3-torch) in
fp32, then both in bf16; the released rows only given both checkouts, and with the CPU caps
srpose ran with (bench_pipeline.py's released_env). Each row times one optimizer step on a
batch of --batch pairs of --keypoints keypoints a view, --layers layers, --threads threads,
median / min / max over --runs after one warm-up step. Prints the CPU line and a markdown
table: step ms, pairs/s (batch / median seconds), the process's peak RSS and the ratio to
the released step at the same precision (the first --released-python's; each given Python,
default /usr/bin/python3, times the released step under its own torch), then the parts of each step (zero_grad,
forward + loss, backward, optimizer; median ms). bf16 where the CPU lacks AVX512_BF16 is refused by
srpose ("refused: ..."); the released bf16 is its "bf16-mixed", whose model computes in
float32 (only the loss lines autocast). Random weights of the released shapes throughout.
--released-malloc LIB adds, after each released row, the same step with LIB preloaded (e.g.
the tcmalloc srpose runs on: `srpose --version`'s malloc line), the allocator being the
process's choice and not the model's.
"""
import json
import os
import sys

import make_reference_fixtures
from bench_pipeline import (add_binary_arguments, check_binary_arguments, cpu_line,
                            released_env, run_json)
from make_reference_fixtures import OneLineParser

PROG = "bench_train_step"
HERE = os.path.dirname(os.path.abspath(__file__))
PRECISIONS = ("fp32", "bf16")
REFUSAL = "bf16 needs a CPU with AVX512_BF16"


def fail(message):
    make_reference_fixtures.fail(message, PROG)


def parse_args(argv):
    p = OneLineParser(prog=PROG, description=__doc__.strip().splitlines()[0])
    add_binary_arguments(p)
    p.add_argument("--batch", type=int, default=8, help="pairs per step (8)")
    p.add_argument("--keypoints", type=int, default=1024, help="keypoints per view (1024)")
    p.add_argument("--layers", type=int, default=6, help="model layers (6)")
    p.add_argument("--threads", type=int, default=2, help="torch threads (2)")
    p.add_argument("--runs", type=int, default=3, help="timed steps per row (3)")
    p.add_argument("--released-malloc",
                   help="also time each released step with this malloc library preloaded")
    p.add_argument("--json", help="also write every row's raw JSON here")
    a = p.parse_args(argv)
    if a.released_malloc and not os.path.isfile(a.released_malloc):
        fail(f"--released-malloc {a.released_malloc}: no such file")
    for name in ("batch", "keypoints", "layers", "threads", "runs"):
        if getattr(a, name) < 1:
            fail(f"--{name} must be >= 1, got {getattr(a, name)}")
    check_binary_arguments(a, PROG)
    return a


def sizes(args):
    return ["--batch", str(args.batch), "--keypoints", str(args.keypoints), "--layers",
            str(args.layers), "--threads", str(args.threads), "--runs", str(args.runs)]


def srpose_row(args, precision, fused=True):
    return run_json([args.srpose, "bench", "--what", "train-step", "--json", *sizes(args),
                     "--precision", precision, "--set",
                     f"trainer.attention={'fused' if fused else 'plain'}"])


def released_row(args, python, precision, cpu, malloc=None):
    env = released_env(cpu)
    if malloc:
        env["LD_PRELOAD"] = malloc
    return run_json([python, os.path.join(HERE, "bench_released.py"), "--what",
                     "train-step", "--srpose-repo", args.released_srpose, "--lightglue-repo",
                     args.released_lightglue, *sizes(args), "--precision", precision,
                     "--json"], env=env)


def rate(pairs_per_s):
    """Three significant digits, without an exponent."""
    return f"{pairs_per_s:.3g}" if pairs_per_s < 100 else f"{pairs_per_s:.0f}"


def print_profile(rows):
    """The parts of each CPU step (median ms): where the time goes."""
    timed = [(code, precision, r) for code, precision, r in rows if r.get("phases_ms")]
    if not timed:
        return
    names = ("zero_grad", "forward_loss", "backward", "optimizer")
    print()
    print("| code | precision | " + " | ".join(names) + " |")
    print("|---|---|" + "---|" * len(names))
    for code, precision, r in timed:
        parts = " | ".join(f"{r['phases_ms'].get(n, 0):.1f}" for n in names)
        print(f"| {code} | {precision} | {parts} |")


def main(argv):
    args = parse_args(argv)
    raw, rows, cpu = {}, [], None
    for precision in PRECISIONS:
        r = srpose_row(args, precision)
        raw[f"srpose_{precision}"] = r
        rows.append(("srpose", precision, r))
        if precision == "fp32":  # the same step with the plain attention ops
            plain = srpose_row(args, precision, fused=False)
            raw["srpose_fp32_plain_attention"] = plain
            rows.append(("srpose, plain attention", precision, plain))
        if cpu is None and "cpu" in r:
            cpu = r["cpu"]
        if cpu is None:  # no srpose row yet to say what CPU this is: ask a tiny sgemm
            probe = run_json([args.srpose, "bench", "--what", "sgemm", "--size", "64",
                              "--runs", "1", "--warmup", "0", "--json"])
            if "error" in probe:
                fail(f"srpose bench --what train-step: {r.get('error')}")
            cpu = probe["cpu"]
        for i, python in enumerate(args.released_python if args.released_srpose else []):
            r = released_row(args, python, precision, cpu)
            key = f"released_{precision}" + (f"_{i}" if i else "")
            raw[key] = r
            rows.append((f"released, torch {r.get('torch', '?')}", precision, r))
            if args.released_malloc:
                r = released_row(args, python, precision, cpu, args.released_malloc)
                raw[key + "_preloaded_malloc"] = r
                rows.append((f"released, torch {r.get('torch', '?')}, "
                             f"{os.path.basename(args.released_malloc)}", precision, r))

    print(cpu_line(cpu))
    print(f"train step: batch {args.batch} x {args.keypoints} keypoints a view, "
          f"{args.layers} layers, {args.threads} threads, {args.runs} runs per row after "
          "1 warm-up, medians; released bf16 is its bf16-mixed (the model computes in "
          "float32, only the loss lines autocast)")
    print()
    print("| code | precision | step ms (median) | min | max | pairs/s | peak RSS MB | "
          "vs released same precision |")
    print("|---|---|---|---|---|---|---|---|")
    base = {p: raw.get(f"released_{p}", {}).get("median_ms") for p in PRECISIONS}
    for code, precision, r in rows:
        if r.get("error"):
            state = "refused" if REFUSAL in r["error"] else "failed"
            print(f"| {code} | {precision} | {state}: {r['error']} | | | | | |")
            continue
        b = base[precision]
        ratio = f"{r['median_ms'] / b:.2f}x" if b else "-"
        rss = r.get("peak_rss_mb")
        print(f"| {code} | {precision} | {r['median_ms']:.1f} | {r['min_ms']:.1f} | "
              f"{r['max_ms']:.1f} | {rate(r['pairs_per_s'])} | "
              f"{'-' if rss is None else '%.0f' % rss} | {ratio} |")
    print_profile(rows)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(raw, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
