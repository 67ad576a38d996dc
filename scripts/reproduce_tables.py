#!/usr/bin/python3
"""Print every table of the SRPose paper with our numbers beside the paper's.

Usage: scripts/reproduce_tables.sh [DATA_ROOT [CKPT_DIR]] [--out DIR] [--sweeps DIR]
                                   [--srpose PATH] [--limit N]

The paper's tables are scripts/paper_tables.json (taken from tests/data/paper/paper_tables.md).
Ours come from three places, and a table whose source is missing still prints, with
"not run here: <what is missing>" where our row would be:
- runs: DATA_ROOT (default: data/ of the repository) holds the datasets in the folders of
  the configs' data.root (docs/DATA.md layouts): scannet/, megadepth/, mp3d/, ho3d/, lm/,
  mapfree/, each with its official test assets where the loader looks by default (e.g.
  scannet/scannet_test_1500).
  CKPT_DIR (default: checkpoints/released) holds the released Lightning checkpoints; a file
  belongs to a benchmark when a word of its name is the benchmark's name (scannet,
  megadepth, matterport|mp3d, ho3d, linemod|lm, mapfree|map-free), e.g.
  srpose_scannet.ckpt. Each is converted once with scripts/convert_official_checkpoint.py
  into OUT/checkpoints/ and evaluated with `srpose eval` on the dataset's config (data.root
  and the SuperPoint weights pointed at DATA_ROOT and the converted checkpoint), into
  OUT/<benchmark>/ (default OUT: runs/reproduce).
- sweeps: the ablation and detector tables read the mean over seeds of the runs of
  scripts/sweep.py found under --sweeps (default runs/sweeps), as SWEEPS/<any>/<stem>/
  seed<S>/eval/summary.json for the config configs/ablations/<stem>.yaml.
- configs: the hyper-parameter table reads trainer.lr and trainer.epochs of our configs.

A missing dataset or checkpoint skips its run with one line; with no dataset at all the
script says what it looked for and exits 0. A failing conversion or evaluation is
reported and the script exits 1 after printing every table. A DATA_ROOT or CKPT_DIR given
on the command line must exist (exit 2).
"""
import argparse
import glob
import json
import math
import os
import re
import subprocess
import sys

import yaml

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
    p.add_argument("data_root", nargs="?")
    p.add_argument("ckpt_dir", nargs="?")
    p.add_argument("--out", default=os.path.join(ROOT, "runs", "reproduce"),
                   help="converted checkpoints and evaluations")
    p.add_argument("--sweeps", default=os.path.join(ROOT, "runs", "sweeps"),
                   help="output folders of scripts/sweep.py")
    p.add_argument("--srpose", default=os.path.join(ROOT, "build", "srpose"))
    p.add_argument("--limit", type=int, default=0, help="first N pairs of each test set only")
    args = p.parse_args(argv)
    for name in ("data_root", "ckpt_dir"):
        if getattr(args, name) is not None and not os.path.isdir(getattr(args, name)):
            raise UsageError(f"{name.upper()}: not a folder: {getattr(args, name)}")
    if args.limit < 0:
        raise UsageError("--limit must be >= 0")
    args.data_root = os.path.abspath(args.data_root or os.path.join(ROOT, "data"))
    args.ckpt_dir = os.path.abspath(args.ckpt_dir or os.path.join(ROOT, "checkpoints", "released"))
    args.out, args.sweeps = os.path.abspath(args.out), os.path.abspath(args.sweeps)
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
    if not os.path.isdir(ckpt_dir):
        return None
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


def convert(released, out_dir, run_id):
    """The converted checkpoint (reused when newer than the released file), else None."""
    target = os.path.join(out_dir, "checkpoints", f"{run_id}.ckpt")
    if os.path.exists(target) and os.path.getmtime(target) >= os.path.getmtime(released):
        return target
    os.makedirs(os.path.dirname(target), exist_ok=True)
    log = os.path.join(out_dir, "checkpoints", f"{run_id}.log")
    if run([sys.executable, CONVERTER, released, target], log) != 0:
        print(f"  error: converting {released} failed (log {log})")
        return None
    return target


def evaluate(args, spec, data_dir, checkpoint):
    """Runs srpose eval for one run; returns the srpose row's numbers or None."""
    out = os.path.join(args.out, spec["id"])
    os.makedirs(out, exist_ok=True)
    cmd = [args.srpose, "eval", "--no-progress", "--config", os.path.join(ROOT, spec["config"]),
           "--checkpoint", checkpoint, "--method", "srpose", "--split", spec["split"],
           "--set", f"data.root={data_dir}", f"detector.weights={checkpoint}", "--out", os.path.join(out, "eval")]
    if args.limit:
        cmd += ["--limit", str(args.limit)]
    log = os.path.join(out, "eval.log")
    if run(cmd, log) != 0:
        print(f"  error: srpose eval failed (log {log})")
        return None
    if spec.get("submission"):
        sub = cmd[:cmd.index("--split")] + ["--split", "test", "--set", f"data.root={data_dir}",
                                            f"detector.weights={checkpoint}",
                                            "--out", os.path.join(out, "eval_test"),
                                            "--submission", os.path.join(out, "submission.zip")]
        if run(sub, log) != 0:
            print(f"  error: the map-free submission failed (log {log})")
        else:
            print(f"  benchmark submission: {os.path.join(out, 'submission.zip')}")
    numbers = srpose_numbers(os.path.join(out, "eval"))
    if numbers is None:
        print("  error: summary.json has no srpose row")
    return numbers


def srpose_numbers(eval_dir):
    """summary.json's srpose metrics, its times as times_ms.<stage> and, where results.jsonl
    has ADD errors, the per-object ADD / ADD-S AUCs as object:<code>:add / add_s."""
    with open(os.path.join(eval_dir, "summary.json")) as f:
        rows = [r for r in json.load(f).get("rows", []) if r.get("method") == "srpose"]
    if not rows:
        return None
    numbers = dict(rows[0].get("metrics", {}))
    numbers.update({f"times_ms.{k}": v for k, v in rows[0].get("times_ms", {}).items()})
    numbers.update(per_object_add(os.path.join(eval_dir, "results.jsonl")))
    return numbers


def threshold_auc(errors, max_threshold=0.1, steps=1000):
    """srpose's metrics::ThresholdAuc: accuracy at np.linspace(0, max, steps) (error <=
    threshold), trapezoid integral / max, in percent."""
    if not errors:
        return 0.0
    xs = [max_threshold if i + 1 == steps else i * (max_threshold / (steps - 1)) for i in range(steps)]
    acc = [sum(e <= x for e in errors) / len(errors) for x in xs]
    area = sum((xs[i + 1] - xs[i]) * (acc[i + 1] + acc[i]) / 2 for i in range(steps - 1))
    return 100 * area / max_threshold


def per_object_add(results_path):
    """object:<code>:add and :add_s per object (HO3D's scene is its YCB name, 003_cracker_box)."""
    if not os.path.exists(results_path):
        return {}
    errors = {}
    with open(results_path) as f:
        for line in f:
            r = json.loads(line)
            if r.get("method") != "srpose" or "add_m" not in r:
                continue
            code = r.get("scene", "").split("_")[0]
            for key in ("add", "add_s"):
                errors.setdefault(f"object:{code}:{key}", []).append(float(r[key + "_m"]))
    return {k: threshold_auc(sorted(v)) for k, v in errors.items()}


def run_all(args, runs):
    """Evaluates every run whose dataset and checkpoint are here. Returns ({run id: numbers
    or the reason they are missing}, datasets found, failures); None when --srpose is needed
    and is not an executable."""
    ours, found, failed = {}, 0, 0
    for spec in runs:
        data_dir = os.path.join(args.data_root, spec["dataset_dir"])
        if not os.path.isdir(data_dir):
            ours[spec["id"]] = f"no dataset folder {data_dir}"
            print(f"skip {spec['id']}: {ours[spec['id']]}")
            continue
        found += 1
        released = find_checkpoint(args.ckpt_dir, spec["checkpoint_names"])
        if released is None:
            ours[spec["id"]] = (f"no checkpoint in {args.ckpt_dir} named like "
                                f"{'|'.join(spec['checkpoint_names'])} ({'/'.join(CKPT_EXTENSIONS)})")
            print(f"skip {spec['id']}: {ours[spec['id']]}")
            continue
        if not (os.path.isfile(args.srpose) and os.access(args.srpose, os.X_OK)):
            return None
        print(f"{spec['id']}: {released} on {data_dir}")
        converted = convert(released, args.out, spec["id"])
        numbers = evaluate(args, spec, data_dir, converted) if converted else None
        if numbers is None:
            failed += 1
            numbers = f"the evaluation failed (logs under {os.path.join(args.out, spec['id'])})"
        ours[spec["id"]] = numbers
    return ours, found, failed


def sweep_numbers(sweeps_dir, stem):
    """Mean over seeds of the srpose metrics of config `stem` in a sweep, with the seed count
    and the sweep folder; None when no sweep has evaluated it."""
    paths = sorted(glob.glob(os.path.join(sweeps_dir, "*", stem, "seed*", "eval", "summary.json")) +
                   glob.glob(os.path.join(sweeps_dir, stem, "seed*", "eval", "summary.json")))
    per_seed = [n for n in (srpose_numbers(os.path.dirname(p)) for p in paths) if n is not None]
    if not per_seed:
        return None
    keys = set.intersection(*(set(n) for n in per_seed))
    mean = {k: sum(float(n[k]) for n in per_seed) / len(per_seed) for k in keys}
    return mean, len(per_seed), paths[0].rsplit(os.sep, 4)[0]  # the folder above <stem>/


def load_config(path):
    """A config with its `base:` chain merged (the child's keys win, section by section)."""
    with open(path) as f:
        config = yaml.safe_load(f) or {}
    base = config.pop("base", None)
    if base is None:
        return config
    merged = load_config(os.path.join(os.path.dirname(path), base))
    for key, value in config.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = {**merged[key], **value}
        else:
            merged[key] = value
    return merged


def config_numbers(path):
    trainer = load_config(os.path.join(ROOT, path)).get("trainer", {})
    return {f"trainer.{k}": v for k, v in trainer.items()}


def decimals(cell):
    m = re.fullmatch(r"-?\d+(?:\.(\d+))?", cell)
    return len(m.group(1) or "") if m else 2


def power_of_ten(value):
    """5e-05 as the paper writes it: 5×10^-5."""
    exponent = math.floor(math.log10(value))
    return f"{value / 10 ** exponent:g}×10^{exponent}"


def format_ours(table, numbers, paper_values):
    """Our row in the table's columns, with the decimals of the paper's row beside it."""
    cells = []
    for column, paper in zip(table["columns"], paper_values):
        value = numbers.get(column.get("key")) if "key" in column else None
        if value is None or isinstance(value, str):
            cells.append(value or "-")
        elif column["key"] == "trainer.lr":
            cells.append(power_of_ten(value))
        else:
            cells.append(f"{float(value) * column.get('scale', 1):.{decimals(paper)}f}")
    return " ".join(cells)


def row_name(row):
    name = row.get("method", row.get("dataset"))
    return f"{row['category']}: {name}" if "category" in row else name


def ours_lines(table, row, runs, ours, sweeps_dir):
    """The lines that follow a paper row: ours for it, or what is missing for it here."""
    spec = table["ours"]
    name = row.get("method", row.get("dataset"))
    if spec.get("row") == name:
        numbers = ours[spec["run"]]
        if isinstance(numbers, str):
            return [f"  ours: not run here: {numbers}"]
        note = runs[spec["run"]].get("note", f"split {runs[spec['run']]['split']}")
        return [f"  ours: srpose {format_ours(table, numbers, row['values'])}  "
                f"(released {spec['run']} checkpoint, srpose eval; {note})"]
    if name in spec.get("configs", {}):
        path = spec["configs"][name]
        return [f"  ours: {format_ours(table, config_numbers(path), row['values'])}  ({path})"]
    if name in spec.get("missing", {}):
        return [f"  ours: not run here: needs {spec['missing'][name]}"]
    if name in spec.get("sweep", {}):
        stem = spec["sweep"][name]
        found = sweep_numbers(sweeps_dir, stem)
        if found is None:
            return [f"  ours: not run here: no scripts/sweep.py run of configs/ablations/{stem}.yaml "
                    f"under {sweeps_dir}"]
        numbers, seeds, where = found
        return [f"  ours: {format_ours(table, numbers, row['values'])}  "
                f"(sweep {stem}, mean of {seeds} seed(s), {where})"]
    return []


def print_table(table, runs, ours, sweeps_dir):
    print(f"\n{table['label']}: {table['title']}")
    print("  columns: " + " | ".join(c["name"] for c in table["columns"]))
    for row in table["rows"]:
        print(f"  {row_name(row)} {' '.join(row['values'])}")
        for line in ours_lines(table, row, runs, ours, sweeps_dir):
            print("  " + line)


def main(argv):
    try:
        args = parse_args(argv)
    except UsageError as e:
        print(f"reproduce_tables: error: {e}", file=sys.stderr)
        return 2
    with open(TABLES) as f:
        paper = json.load(f)
    done = run_all(args, paper["runs"])
    if done is None:
        print(f"reproduce_tables: error: --srpose: not an executable: {args.srpose}", file=sys.stderr)
        return 2
    ours, found, failed = done
    if found == 0:
        looked = ", ".join(os.path.join(args.data_root, r["dataset_dir"]) for r in paper["runs"])
        print(f"reproduce_tables: no dataset found; looked for {looked}")
    runs = {r["id"]: r for r in paper["runs"]}
    for table in paper["tables"]:
        print_table(table, runs, ours, args.sweeps)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
