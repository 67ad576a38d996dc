#!/usr/bin/python3
"""Evaluate the released SRPose checkpoints and print each paper table beside ours.

Usage: scripts/reproduce_tables.sh DATA_ROOT CKPT_DIR [--out DIR] [--srpose PATH] [--limit N]

DATA_ROOT holds the datasets in the folders of the configs' data.root (docs/DATA.md
layouts): scannet/, megadepth/, mp3d/, ho3d/, lm/, mapfree/, each with its official
test assets where the loader looks by default (e.g. scannet/scannet_test_1500).
CKPT_DIR holds the released Lightning checkpoints; a file belongs to a benchmark when a
word of its name is the benchmark's name (scannet, megadepth, matterport|mp3d, ho3d,
linemod|lm, mapfree|map-free), e.g. srpose_scannet.ckpt. Each is converted once with
scripts/convert_official_checkpoint.py into OUT/checkpoints/ and evaluated with
`srpose eval` on the dataset's config (data.root and the SuperPoint weights pointed at
DATA_ROOT and the converted checkpoint), into OUT/<benchmark>/.

The published numbers come from scripts/paper_tables.json, which may only hold numbers
found in the project's references; absent ones print as "not in our references".
A missing dataset or checkpoint skips its table with one line; no dataset at all exits 0
listing what was looked for. A failing conversion or evaluation is reported and the
script exits 1 after the other tables.
"""
import argparse
import json
import os
import re
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TABLES = os.path.join(ROOT, "scripts", "paper_tables.json")
CONVERTER = os.path.join(ROOT, "scripts", "convert_official_checkpoint.py")
CKPT_EXTENSIONS = (".ckpt", ".pth", ".pt")


class UsageError(Exception):
    pass


class Parser(argparse.ArgumentParser):
    """argparse with a one-line error."""

    def error(self, message):
        raise UsageError(message)


def parse_args(argv):
    p = Parser(prog="reproduce_tables.sh")
    p.add_argument("data_root")
    p.add_argument("ckpt_dir")
    p.add_argument("--out", default="runs/reproduce", help="converted checkpoints and evaluations")
    p.add_argument("--srpose", default=os.path.join(ROOT, "build", "srpose"))
    p.add_argument("--limit", type=int, default=0, help="first N pairs of each test set only")
    args = p.parse_args(argv)
    for name in ("data_root", "ckpt_dir"):
        if not os.path.isdir(getattr(args, name)):
            raise UsageError(f"{name.upper()}: not a folder: {getattr(args, name)}")
    if args.limit < 0:
        raise UsageError("--limit must be >= 0")
    return args


def name_matches(filename, key):
    """True when `key` is a word of the file name (scannet in srpose_scannet.ckpt); long
    keys also match with the separators removed (map-free in mapfree_v2.ckpt)."""
    stem = os.path.splitext(os.path.basename(filename))[0].lower()
    if key in re.split(r"[^a-z0-9]+", stem):
        return True
    squash = re.sub(r"[^a-z0-9]", "", key)
    return len(squash) >= 5 and squash in re.sub(r"[^a-z0-9]", "", stem)


def find_checkpoint(ckpt_dir, names):
    files = sorted(f for f in os.listdir(ckpt_dir) if f.lower().endswith(CKPT_EXTENSIONS))
    hits = [f for f in files if any(name_matches(f, n) for n in names)]
    if len(hits) > 1:
        print(f"  several checkpoints match {'|'.join(names)}: {', '.join(hits)}; using {hits[0]}")
    return os.path.join(ckpt_dir, hits[0]) if hits else None


def run(cmd, log):
    """Runs cmd with its output appended to log; returns the exit status."""
    with open(log, "a") as f:
        f.write("$ " + " ".join(cmd) + "\n")
        f.flush()
        return subprocess.call(cmd, stdout=f, stderr=subprocess.STDOUT)


def convert(released, out_dir, table_id):
    """The converted checkpoint (reused when newer than the released file), else None."""
    target = os.path.join(out_dir, "checkpoints", f"{table_id}.ckpt")
    if os.path.exists(target) and os.path.getmtime(target) >= os.path.getmtime(released):
        return target
    os.makedirs(os.path.dirname(target), exist_ok=True)
    log = os.path.join(out_dir, "checkpoints", f"{table_id}.log")
    if run([sys.executable, CONVERTER, released, target], log) != 0:
        print(f"  error: converting {released} failed (log {log})")
        return None
    return target


def evaluate(args, table, data_dir, checkpoint):
    """Runs srpose eval for one table; returns the srpose row's metrics or None."""
    out = os.path.join(args.out, table["id"])
    os.makedirs(out, exist_ok=True)
    cmd = [args.srpose, "eval", "--no-progress", "--config", os.path.join(ROOT, table["config"]),
           "--checkpoint", checkpoint, "--method", "srpose", "--split", table["split"],
           "--set", f"data.root={data_dir}", f"detector.weights={checkpoint}", "--out", os.path.join(out, "eval")]
    if args.limit:
        cmd += ["--limit", str(args.limit)]
    log = os.path.join(out, "eval.log")
    if run(cmd, log) != 0:
        print(f"  error: srpose eval failed (log {log})")
        return None
    if table.get("submission"):
        sub = cmd[:cmd.index("--split")] + ["--split", "test", "--set", f"data.root={data_dir}",
                                            f"detector.weights={checkpoint}",
                                            "--out", os.path.join(out, "eval_test"),
                                            "--submission", os.path.join(out, "submission.zip")]
        if run(sub, log) != 0:
            print(f"  error: the map-free submission failed (log {log})")
        else:
            print(f"  benchmark submission: {os.path.join(out, 'submission.zip')}")
    with open(os.path.join(out, "eval", "summary.json")) as f:
        summary = json.load(f)
    for row in summary.get("rows", []):
        if row.get("method") == "srpose":
            return row.get("metrics", {})
    print("  error: summary.json has no srpose row")
    return None


def number(value, digits=2):
    return "not in our references" if value is None else f"{value:.{digits}f}"


def print_table(table, ours):
    print(f"\n{table['title']}  (paper: {table['paper_source']})")
    print("| Metric | Paper | Ours |")
    print("| --- | --- | --- |")
    for key, label in table["metrics"]:
        digits = 3 if key.endswith("_m") else 2
        mine = ours.get(key)
        print(f"| {label} | {number(table['paper'].get(key), digits)} | "
              f"{'-' if mine is None else f'{mine:.{digits}f}'} |")


def main(argv):
    try:
        args = parse_args(argv)
    except UsageError as e:
        print(f"reproduce_tables: error: {e}", file=sys.stderr)
        return 2
    args.data_root, args.ckpt_dir = os.path.abspath(args.data_root), os.path.abspath(args.ckpt_dir)
    args.out = os.path.abspath(args.out)
    with open(TABLES) as f:
        tables = json.load(f)["tables"]
    found, failed = 0, 0
    for table in tables:
        data_dir = os.path.join(args.data_root, table["dataset_dir"])
        if not os.path.isdir(data_dir):
            print(f"skip {table['id']}: no dataset folder {data_dir}")
            continue
        found += 1
        released = find_checkpoint(args.ckpt_dir, table["checkpoint_names"])
        if released is None:
            print(f"skip {table['id']}: no checkpoint in {args.ckpt_dir} named like "
                  f"{'|'.join(table['checkpoint_names'])} ({'/'.join(CKPT_EXTENSIONS)})")
            continue
        if not (os.path.isfile(args.srpose) and os.access(args.srpose, os.X_OK)):
            print(f"reproduce_tables: error: --srpose: not an executable: {args.srpose}", file=sys.stderr)
            return 2
        print(f"{table['id']}: {released} on {data_dir}")
        converted = convert(released, args.out, table["id"])
        ours = evaluate(args, table, data_dir, converted) if converted else None
        if ours is None:
            failed += 1
            continue
        print_table(table, ours)
    if found == 0:
        looked = ", ".join(os.path.join(args.data_root, t["dataset_dir"]) for t in tables)
        print(f"reproduce_tables: no dataset found; looked for {looked}")
        return 0
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
