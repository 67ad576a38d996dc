#!/usr/bin/python3
"""Image pair to pose, every detector, beside the released Python pipeline: one run, one table.

Usage: /usr/bin/python3 scripts/bench_pipeline.py [--srpose build/srpose]
           [--released-srpose PATH --released-lightglue PATH] [--keypoints 1024,2048]
           [--runs 3] [--threads 2] [--released-python PY ...] [--json FILE]

Runs, in one process tree and one time window: sgemm (the machine's rate, before and
after), `srpose bench --what pair` (two 640x480 JPEG files through the C++ API) for
SuperPoint in fp32, with a bf16 SuperPoint, and bf16 throughout, for DISK, ALIKED-n16 and
SIFT in fp32, the SuperPoint pair through the Python module beside the C++ API in one
process (scripts/bench_python.py), `srpose bench --what ransac` (SIFT + mutual nearest neighbours + essential
RANSAC, the matcher baseline) and, given the two checkouts, scripts/bench_released.py
(LightGlue's SuperPoint + the released RelPose) under each --released-python (default
/usr/bin/python3, Debian's torch 1.13; a Python with torch 2 times it under the torch
generation it was released for). Prints a markdown table of medians: pair, decode, detect,
regress, and the pair's ratio to the released pipeline under the first --released-python
at the same keypoint count. Random weights of the released shapes throughout:
dense networks take the same time whatever their values.
"""
import json
import os
import subprocess
import sys

import make_reference_fixtures
from make_reference_fixtures import OneLineParser

PROG = "bench_pipeline"
HERE = os.path.dirname(os.path.abspath(__file__))


def fail(message):
    make_reference_fixtures.fail(message, PROG)


def add_binary_arguments(p):
    """The srpose binary and the released checkouts: the flags of every side-by-side bench."""
    p.add_argument("--srpose", default=os.path.join(os.path.dirname(HERE), "build", "srpose"))
    p.add_argument("--released-srpose", help="checkout of frickyinn/SRPose")
    p.add_argument("--released-lightglue", help="checkout of cvg/LightGlue")
    p.add_argument("--released-python", action="append",
                   help="a Python with torch (and cv2) that runs the released code "
                   "(repeatable; default /usr/bin/python3, Debian's torch 1.13)")


def check_binary_arguments(a, prog=PROG):
    """One line and exit 1 for a bad binary argument (naming `prog`); fills the
    --released-python default."""
    def refuse(message):
        make_reference_fixtures.fail(message, prog)

    if not os.access(a.srpose, os.X_OK):
        refuse(f"--srpose {a.srpose}: not an executable (build first: scripts/setup.sh)")
    if bool(a.released_srpose) != bool(a.released_lightglue):
        refuse("--released-srpose and --released-lightglue go together")
    a.released_python = a.released_python or ["/usr/bin/python3"]
    for python in a.released_python:
        if not os.access(python, os.X_OK):
            refuse(f"--released-python {python}: not an executable")


def parse_args(argv):
    p = OneLineParser(prog=PROG, description=__doc__.strip().splitlines()[0])
    add_binary_arguments(p)
    p.add_argument("--keypoints", default="1024,2048")
    p.add_argument("--runs", type=int, default=3)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--json", help="also write every row's raw JSON here")
    a = p.parse_args(argv)
    if a.runs < 1 or a.threads < 1:
        fail("--runs and --threads must be >= 1")
    check_binary_arguments(a)
    try:
        a.keypoints = [int(k) for k in a.keypoints.split(",")]
    except ValueError:
        fail(f"--keypoints {a.keypoints}: expected comma-separated integers")
    return a


def run_json(command, env=None):
    done = subprocess.run(command, capture_output=True, text=True, env=env)
    if done.returncode != 0:
        return {"error": (done.stderr.strip().splitlines() or ["exit %d" % done.returncode])[-1]}
    return json.loads(done.stdout.strip().splitlines()[-1])


def srpose_bench(args, what, keypoints, extra=()):
    sized = ["--keypoints", str(keypoints)] if keypoints else []
    return run_json([args.srpose, "bench", "--what", what, *sized, "--runs", str(args.runs),
                     "--threads", str(args.threads), "--json", *extra])


ROWS = [  # label, bench kind, extra flags (bf16 rows name "bf16" in their label)
    ("SuperPoint fp32", "pair", ["--detector", "superpoint"]),
    ("SuperPoint bf16, regressor fp32", "pair",
     ["--detector", "superpoint", "--set", "detector.precision=bf16"]),
    ("SuperPoint + regressor bf16", "pair", ["--detector", "superpoint", "--precision", "bf16"]),
    ("DISK fp32", "pair", ["--detector", "disk"]),
    ("ALIKED-n16 fp32", "pair", ["--detector", "aliked"]),
    ("SIFT fp32", "pair", ["--detector", "sift"]),
    ("SIFT + RANSAC (matcher baseline)", "ransac", []),
]


def python_row(args, keypoints, raw, base):
    """SuperPoint fp32 through the Python module (scripts/bench_python.py): its median as the
    pair, beside the C++ API's own time for the same call in the same process."""
    module = os.path.join(os.path.dirname(os.path.abspath(args.srpose)), "python")
    label = "SuperPoint fp32, Python API"
    if not os.path.isdir(os.path.join(module, "srpose")):
        return label, keypoints, {"error": f"no Python module in {module}"}, base
    r = run_json(["/usr/bin/python3", os.path.join(HERE, "bench_python.py"), "--srpose",
                  args.srpose, "--module", module, "--keypoints", str(keypoints), "--runs",
                  str(args.runs), "--threads", str(args.threads), "--json"])
    raw[f"{label}_{keypoints}"] = r
    if "error" not in r:
        r["median_ms"] = r["python_median_ms"]
        label += f" (C++ API, same process: {r['cpp_median_ms']:.0f} ms, x{r['ratio']:.3f})"
    return label, keypoints, r, base


def cpu_line(cpu):
    """The CPU the rows ran on and the ISA each library ran with (SRPOSE_CPU_PROFILE caps)."""
    return (f"CPU: {cpu['model']} (family {cpu['family']}, model {cpu['model_number']}), "
            f"ISA {' '.join(cpu['isa']) or '-'}; profile {cpu['profile']}: oneDNN "
            f"{cpu['onednn'] or '-'}, OpenBLAS {cpu['openblas'] or '-'}, ATen "
            f"{cpu['aten'] or 'its own choice'}, native bf16 {'yes' if cpu['native_bf16'] else 'no'}")


def released_env(cpu):
    """The environment of the released code's process: the same caps as srpose's."""
    env = dict(os.environ)
    env.update(cpu.get("caps", {}))
    return env


def main(argv):
    args = parse_args(argv)
    raw = {"sgemm_before": srpose_bench(args, "sgemm", 0)}
    if "error" in raw["sgemm_before"]:
        fail(f"srpose bench --what sgemm: {raw['sgemm_before']['error']}")
    cpu = raw["sgemm_before"]["cpu"]
    table = []
    for k in args.keypoints:
        released = []
        for i, python in enumerate(args.released_python if args.released_srpose else []):
            r = run_json([python, os.path.join(HERE, "bench_released.py"),
                          "--srpose-repo", args.released_srpose, "--lightglue-repo",
                          args.released_lightglue, "--keypoints", str(k), "--runs",
                          str(args.runs), "--threads", str(args.threads), "--json"],
                         env=released_env(cpu))
            raw[f"released_{k}" + (f"_{i}" if i else "")] = r
            released.append(r)
        base = released[0]["pair"]["median_ms"] if released and "pair" in released[0] else None
        for label, what, extra in ROWS:
            r = srpose_bench(args, what, k, extra)
            raw[f"{label}_{k}"] = r
            table.append((label, k, r, base))
        table.append(python_row(args, k, raw, base))
        for r in released:
            table.append((f"released Python, torch {r.get('torch', '?')} (LightGlue "
                          "SuperPoint + RelPose)", k, {
                              "median_ms": r.get("pair", {}).get("median_ms"),
                              "decode_ms": r.get("decode", {}).get("median_ms"),
                              "detect_ms": r.get("detect", {}).get("median_ms"),
                              "regress_ms": r.get("regress", {}).get("median_ms"),
                              "found": r.get("found"),
                              "error": r.get("error")}, base))
    raw["sgemm_after"] = srpose_bench(args, "sgemm", 0)
    rates = [raw[s].get("gflops") for s in ("sgemm_before", "sgemm_after")]
    print(cpu_line(cpu))
    print(f"sgemm 2048: {' / '.join('%.0f' % r if r else '-' for r in rates)} GFLOP/s "
          f"(before / after), {args.threads} threads, {args.runs} runs per row, medians")
    print()
    print("| pipeline | keypoints (found) | pair ms | decode | detect | regress | vs released |")
    print("|---|---|---|---|---|---|---|")

    def ms(r, key):
        v = r.get(key)
        return "-" if v is None else f"{v:.0f}"

    for label, k, r, base in table:
        if r.get("error"):
            # bf16 where the CPU (or its profile) has no native bf16 is refused, not failed.
            refused = "bf16" in label and not cpu["native_bf16"] and "AVX512_BF16" in r["error"]
            print(f"| {label} | {k} | {'refused' if refused else 'failed'}: {r['error']} | | | | |")
            continue
        ratio = f"{r['median_ms'] / base:.2f}x" if base and r.get("median_ms") else "-"
        found = r.get("found")
        kp = f"{k} ({'/'.join(str(n) for n in found)})" if found else str(k)
        print(f"| {label} | {kp} | {ms(r, 'median_ms')} | {ms(r, 'decode_ms')} | "
              f"{ms(r, 'detect_ms')} | {ms(r, 'regress_ms')} | {ratio} |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(raw, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
