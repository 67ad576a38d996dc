#!/usr/bin/python3
"""Train and evaluate configs x seeds with `srpose`, then tabulate mean and std over seeds.

Usage:
  /usr/bin/python3 scripts/sweep.py --configs A.yaml B.yaml ... --out DIR
      [--seeds 0,1,2] [--set key=value ...] [--srpose build/srpose] [--eval-split test]
      [--methods srpose] [--eval-limit N] [--threads N] [--jobs N] [--vary-data-seed]

Layout under DIR, one folder per config stem and seed:
  <stem>/seed<S>/train/        srpose train --out (config.yaml, metrics.csv, best.ckpt, ...)
  <stem>/seed<S>/train.done    written once training exited 0 (a run is never retrained)
  <stem>/seed<S>/eval/         srpose eval --out (summary.json, ...)
  <stem>/seed<S>/{train,eval}.log
  table.md, table.json, curves.png

Seeds: S sets trainer.seed (initialisation, epoch sampling, dropout). The data seeds stay
fixed, so every seed trains and is scored on the same pairs and the spread measures the
training randomness alone; --vary-data-seed also sets data.synthetic.seed and
data.keypoints.seed to S (new synthetic pairs per seed).

Parallel runs: --jobs N runs N config x seed runs at a time (give each --threads so that
N x threads fits the cores; a small model trains faster as two 1-thread runs than as one
2-thread run). The first failure lets the runs in flight finish and starts no new one.

Resuming: a run with train.done is not retrained; a train folder with last.ckpt but no
train.done (the sweep was interrupted) continues with `srpose train --resume`; an eval
folder with summary.json is not re-evaluated. A failing command stops the sweep with the
run's name and its log.

`srpose eval` has no loader for data.name synthetic_keypoints (keypoints without images);
for such runs the "evaluation" is the validation row of the best epoch in metrics.csv
(the epoch best.ckpt was saved at), written as eval/summary.json with "source" saying so.

Only the standard library (numpy is not needed); curves.png is drawn by a small PNG writer
here, since Debian's python3-matplotlib is not part of the setup.
"""
import argparse
import concurrent.futures
import csv
import json
import math
import os
import re
import signal
import statistics
import struct
import subprocess
import sys
import threading
import zlib

METRICS = [  # (summary.json key, table header)
    ("auc@5", "AUC@5"),
    ("auc@10", "AUC@10"),
    ("auc@20", "AUC@20"),
    ("rot_med_deg", "Rot. med (deg)"),
    ("t_angle_med_deg", "t angle med (deg)"),
    ("t_med_m", "t med (m)"),
]
VAL_COLUMNS = {  # summary.json key -> metrics.csv val column (same units: percent, deg, m)
    "auc@5": "val_auc5",
    "auc@10": "val_auc10",
    "auc@20": "val_auc20",
    "rot_med_deg": "val_median_rot_deg",
    "t_angle_med_deg": "val_median_t_deg",
    "t_med_m": "val_median_t_m",
}
NO_EVAL_LOADER = {"synthetic_keypoints"}


class UsageError(Exception):
    """Bad command line: one line on stderr, exit 2."""


class SweepError(Exception):
    """A run failed or its outputs are unusable: one message naming the run, exit 1."""


class Parser(argparse.ArgumentParser):
    """argparse that reports a bad flag as one line instead of usage + error."""

    def error(self, message):
        raise UsageError(message)


def parse_args(argv):
    """Parses and validates the command line (files exist, seeds are integers, k=v)."""
    p = Parser(prog="sweep.py", description=__doc__.split("\n")[0])
    p.add_argument("--configs", nargs="+", required=True, help="config files, one table row each")
    p.add_argument("--seeds", default="0", help="comma-separated trainer seeds (default 0)")
    p.add_argument("--set", nargs="+", action="extend", default=[], metavar="KEY=VALUE",
                   help="overrides for every training run")
    p.add_argument("--srpose", default="build/srpose", help="the srpose binary")
    p.add_argument("--eval-split", default="test", choices=["train", "val", "test"])
    p.add_argument("--methods", default="srpose", help="comma-separated eval methods")
    p.add_argument("--eval-limit", type=int, default=0, help="evaluate the first N pairs only")
    p.add_argument("--threads", type=int, default=0, help="intra-op threads per command")
    p.add_argument("--jobs", type=int, default=1, help="runs at a time (default 1)")
    p.add_argument("--vary-data-seed", action="store_true",
                   help="also set the synthetic data seeds to the seed")
    p.add_argument("--out", required=True, help="sweep folder")
    args = p.parse_args(argv)
    for path in args.configs:
        if not os.path.isfile(path):
            raise UsageError(f"--configs: no such file: {path}")
    stems = [config_stem(c) for c in args.configs]
    duplicates = sorted({s for s in stems if stems.count(s) > 1})
    if duplicates:
        raise UsageError(f"--configs: file names must differ (run folders are named by them): "
                         f"{', '.join(duplicates)}")
    try:
        args.seeds = [int(s) for s in args.seeds.split(",") if s.strip() != ""]
    except ValueError:
        raise UsageError(f"--seeds: expected comma-separated integers, got '{args.seeds}'")
    if not args.seeds or len(set(args.seeds)) != len(args.seeds):
        raise UsageError(f"--seeds: expected distinct integers, got '{','.join(map(str, args.seeds))}'")
    for item in args.set:
        if "=" not in item or item.startswith("="):
            raise UsageError(f"--set: expected key=value, got '{item}'")
    args.methods = [m for m in args.methods.split(",") if m]
    if not args.methods:
        raise UsageError("--methods: empty")
    if args.eval_limit < 0 or args.threads < 0:
        raise UsageError("--eval-limit and --threads must be >= 0")
    if args.jobs < 1:
        raise UsageError(f"--jobs must be >= 1, got {args.jobs}")
    return args


def config_stem(path):
    """The run folder name of a config: its file name without .yaml."""
    name = os.path.basename(path)
    for ext in (".yaml", ".yml"):
        if name.endswith(ext):
            return name[: -len(ext)]
    return name


def run_dir(out, stem, seed):
    return os.path.join(out, stem, f"seed{seed}")


# ---------------------------------------------------------------------------------------
# Running


def train_command(args, config, seed, folder):
    """`srpose train` for one run; a stopped run continues bit-exactly with --resume."""
    train = os.path.join(folder, "train")
    if os.path.exists(os.path.join(train, "last.ckpt")):
        cmd = [args.srpose, "train", "--no-progress", "--resume",
               os.path.join(train, "last.ckpt"), "--out", train]
    else:
        sets = [f"trainer.seed={seed}"]
        if args.vary_data_seed:
            sets += [f"data.synthetic.seed={seed}", f"data.keypoints.seed={seed}"]
        cmd = [args.srpose, "train", "--no-progress", "--config", config,
               "--set", *sets, *args.set, "--out", train]
    if args.threads:
        cmd += ["--threads", str(args.threads)]
    return cmd


def eval_command(args, folder, checkpoint):
    """`srpose eval` of a run on its own resolved config (overrides and seed included)."""
    cmd = [args.srpose, "eval", "--no-progress",
           "--config", os.path.join(folder, "train", "config.yaml"),
           "--checkpoint", checkpoint, "--method", ",".join(args.methods),
           "--split", args.eval_split, "--out", os.path.join(folder, "eval")]
    if args.eval_limit:
        cmd += ["--limit", str(args.eval_limit)]
    if args.threads:
        cmd += ["--threads", str(args.threads)]
    return cmd


class Interrupted(Exception):
    """SIGINT / SIGTERM reached the sweep: the run in flight saved last.ckpt and exited 0,
    so it must not be marked done."""


_signals = {"received": None, "children": set(), "lock": threading.Lock()}


def _on_signal(signum, _frame):
    """Records the signal and passes it on to the commands in flight (`srpose train` saves
    last.ckpt at the next step and exits 0; a Ctrl-C reaches them through the group too)."""
    _signals["received"] = signum
    for child in list(_signals["children"]):
        if child.poll() is None:
            child.send_signal(signum)


def install_signal_handlers():
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, _on_signal)


def run_logged(cmd, log_path, name):
    """Runs cmd with its output in log_path; a non-zero exit raises naming the run, a
    signal received meanwhile raises Interrupted (whatever the exit status)."""
    if _signals["received"] is not None:
        raise Interrupted(f"interrupted before run {name}")
    with open(log_path, "a") as log:
        log.write("$ " + " ".join(cmd) + "\n")
        log.flush()
        with _signals["lock"]:
            child = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
            _signals["children"].add(child)
        try:
            rc = child.wait()
        finally:
            _signals["children"].discard(child)
    if _signals["received"] is not None:
        raise Interrupted(f"run {name} interrupted")
    if rc != 0:
        raise SweepError(f"run {name} failed: '{' '.join(cmd)}' exited {rc}\n"
                         f"--- last lines of {log_path} ---\n{tail(log_path, 15)}")


def tail(path, n):
    with open(path, errors="replace") as f:
        return "".join(f.readlines()[-n:]).rstrip()


def resolved_value(config_yaml, section, key):
    """section.key of a resolved config.yaml as `srpose train` writes it (2-space blocks)."""
    inside = False
    with open(config_yaml) as f:
        for line in f:
            if not line.startswith(" "):
                inside = line.startswith(section + ":")
            elif inside and line.startswith("  " + key + ":"):
                return line.split(":", 1)[1].strip().strip('"')
    return ""


def resolved_data_name(config_yaml):
    return resolved_value(config_yaml, "data", "name")


def stopped_early(folder):
    """Steps done when `srpose train` was stopped by a signal that did not pass through the
    sweep (e.g. sent to srpose itself), else None. srpose exits 0 then and logs "stopped
    after N steps", as it also does on reaching trainer.max_steps, which is a finished run."""
    last = None
    with open(os.path.join(folder, "train.log"), errors="replace") as f:
        for line in f:
            m = re.search(r"\b(stopped|finished) after (\d+) steps", line)
            if m:
                last = (m.group(1), int(m.group(2)))
    if last is None or last[0] == "finished":
        return None
    config = os.path.join(folder, "train", "config.yaml")
    max_steps = int(float(resolved_value(config, "trainer", "max_steps") or 0))
    return None if max_steps > 0 and last[1] >= max_steps else last[1]


def best_checkpoint(train):
    """best.ckpt (best validation AUC@20), else last.ckpt when no validation ran."""
    for name in ("best.ckpt", "last.ckpt"):
        path = os.path.join(train, name)
        if os.path.exists(path):
            return path
    return None


def read_val_rows(metrics_csv):
    with open(metrics_csv, newline="") as f:
        return [r for r in csv.DictReader(f) if r.get("phase") == "val"]


def summary_from_validation(folder, name, methods):
    """summary.json of a run without an eval loader: the val row best.ckpt was saved at."""
    rows = read_val_rows(os.path.join(folder, "train", "metrics.csv"))
    if not rows:
        raise SweepError(f"run {name}: no validation rows in metrics.csv, and srpose eval has "
                         f"no loader for this dataset")
    best = rows[0]
    for r in rows:  # best.ckpt is replaced only on a strictly higher AUC@20
        if float(r["val_auc20"]) > float(best["val_auc20"]):
            best = r
    metrics = {k: float(best[c]) for k, c in VAL_COLUMNS.items()}
    summary = {"source": f"metrics.csv val row of epoch {best['epoch']} (best.ckpt); "
                         "srpose eval has no loader for this dataset",
               "split": "val", "rows": [{"method": "srpose", "metrics": metrics}]}
    if methods != ["srpose"]:
        print(f"[sweep] {name}: only srpose can be scored from validation rows", flush=True)
    return summary


def write_json_atomic(path, value):
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(value, f, indent=2, sort_keys=True)
        f.write("\n")
    os.replace(tmp, path)


def run_one(args, config, seed):
    """Trains then evaluates one config x seed, skipping the stages already complete."""
    stem = config_stem(config)
    name = f"{stem}/seed{seed}"
    folder = run_dir(args.out, stem, seed)
    os.makedirs(folder, exist_ok=True)
    done = os.path.join(folder, "train.done")
    if os.path.exists(done):
        print(f"[sweep] {name}: trained (skipped)", flush=True)
    else:
        print(f"[sweep] {name}: training", flush=True)
        run_logged(train_command(args, config, seed, folder), os.path.join(folder, "train.log"), name)
        steps = stopped_early(folder)
        if steps is not None:
            raise Interrupted(f"run {name} was stopped by a signal after {steps} steps (last.ckpt saved)")
        open(done, "w").close()
    summary = os.path.join(folder, "eval", "summary.json")
    if os.path.exists(summary):
        print(f"[sweep] {name}: evaluated (skipped)", flush=True)
        return
    train = os.path.join(folder, "train")
    if resolved_data_name(os.path.join(train, "config.yaml")) in NO_EVAL_LOADER:
        os.makedirs(os.path.dirname(summary), exist_ok=True)
        write_json_atomic(summary, summary_from_validation(folder, name, args.methods))
        print(f"[sweep] {name}: scored from validation rows (no eval loader)", flush=True)
        return
    checkpoint = best_checkpoint(train)
    if checkpoint is None:
        raise SweepError(f"run {name}: {train} has neither best.ckpt nor last.ckpt")
    if not checkpoint.endswith("best.ckpt"):
        print(f"[sweep] {name}: no best.ckpt (no validation ran), evaluating last.ckpt", flush=True)
    print(f"[sweep] {name}: evaluating {os.path.basename(checkpoint)}", flush=True)
    run_logged(eval_command(args, folder, checkpoint), os.path.join(folder, "eval.log"), name)
    if not os.path.exists(summary):
        raise SweepError(f"run {name}: srpose eval exited 0 but wrote no {summary}")


def run_all(args):
    """Every config x seed, --jobs at a time; re-raises the first failure once the runs in
    flight have ended (no new run starts after it)."""
    runs = [(c, s) for c in args.configs for s in args.seeds]
    if args.jobs == 1:
        for config, seed in runs:
            run_one(args, config, seed)
        return
    failures = []
    with concurrent.futures.ThreadPoolExecutor(max_workers=args.jobs) as pool:
        def guarded(config, seed):
            if failures or _signals["received"] is not None:
                return
            try:
                run_one(args, config, seed)
            except (SweepError, Interrupted) as e:
                failures.append(e)
        for future in [pool.submit(guarded, c, s) for c, s in runs]:
            future.result()
    if failures:
        raise next((e for e in failures if isinstance(e, Interrupted)), failures[0])


def needs_binary(args):
    """True when some run still has a stage to do (a finished sweep needs no binary)."""
    for config in args.configs:
        for seed in args.seeds:
            folder = run_dir(args.out, config_stem(config), seed)
            if not (os.path.exists(os.path.join(folder, "train.done"))
                    and os.path.exists(os.path.join(folder, "eval", "summary.json"))):
                return True
    return False


# ---------------------------------------------------------------------------------------
# Aggregation


def mean_std(values):
    """Mean and sample standard deviation (0 for one seed); None when nothing is known."""
    values = [v for v in values if v is not None]
    if not values:
        return None, None
    std = statistics.stdev(values) if len(values) > 1 else 0.0
    return statistics.fmean(values), std


def load_summary(path, name):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError) as e:
        raise SweepError(f"run {name}: cannot read {path}: {e}")


def method_metrics(summary, method):
    for row in summary.get("rows", []):
        if row.get("method") == method:
            return row.get("metrics", {})
    return None


def aggregate(out, configs, seeds, methods):
    """One row per config x method: mean and std over seeds of every table metric."""
    rows = []
    for config in configs:
        stem = config_stem(config)
        summaries = {s: load_summary(os.path.join(run_dir(out, stem, s), "eval", "summary.json"),
                                     f"{stem}/seed{s}") for s in seeds}
        for method in methods:
            per_seed = {s: method_metrics(summaries[s], method) for s in seeds}
            per_seed = {s: m for s, m in per_seed.items() if m is not None}
            if not per_seed:
                continue
            row = {"config": stem, "method": method, "seeds": sorted(per_seed),
                   "source": summaries[seeds[0]].get("source", "srpose eval"),
                   "split": summaries[seeds[0]].get("split", "")}
            for key, _ in METRICS:
                m, s = mean_std([per_seed[x].get(key) for x in sorted(per_seed)])
                row[key] = {"mean": m, "std": s,
                            "per_seed": [per_seed[x].get(key) for x in sorted(per_seed)]}
            rows.append(row)
    return rows


def fmt(cell, digits):
    if cell["mean"] is None:
        return "-"
    return f"{cell['mean']:.{digits}f} ± {cell['std']:.{digits}f}"


def table_markdown(rows):
    header = ["Config", "Method", "Seeds"] + [h for _, h in METRICS]
    lines = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    for r in rows:
        cells = [r["config"], r["method"], str(len(r["seeds"]))]
        cells += [fmt(r[k], 3 if k == "t_med_m" else 2) for k, _ in METRICS]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def val_curves(out, configs, seeds):
    """Per config: {epoch: (mean AUC@20, mean median rotation error)} over the seeds."""
    curves = {}
    for config in configs:
        stem = config_stem(config)
        by_epoch = {}
        for s in seeds:
            path = os.path.join(run_dir(out, stem, s), "train", "metrics.csv")
            if not os.path.exists(path):
                continue
            for r in read_val_rows(path):
                by_epoch.setdefault(int(r["epoch"]), []).append(
                    (float(r["val_auc20"]), float(r["val_median_rot_deg"])))
        curves[stem] = {e: (statistics.fmean(v[0] for v in vals), statistics.fmean(v[1] for v in vals))
                        for e, vals in sorted(by_epoch.items())}
    return curves


# ---------------------------------------------------------------------------------------
# curves.png without matplotlib: lines on a white canvas, written as an RGB PNG.

# A 3x5 pixel font (rows top to bottom, 3 bits each) for the labels of curves.png;
# lower case is drawn as upper case, unknown characters as a blank.
FONT = {
    "0": "111101101101111", "1": "010110010010111", "2": "111001111100111", "3": "111001111001111",
    "4": "101101111001001", "5": "111100111001111", "6": "111100111101111", "7": "111001010010010",
    "8": "111101111101111", "9": "111101111001111", "A": "010101111101101", "B": "110101110101110",
    "C": "011100100100011", "D": "110101101101110", "E": "111100110100111", "F": "111100110100100",
    "G": "011100101101011", "H": "101101111101101", "I": "111010010010111", "J": "001001001101010",
    "K": "101101110101101", "L": "100100100100111", "M": "101111111101101", "N": "110101101101101",
    "O": "010101101101010", "P": "110101110100100", "Q": "010101101110011", "R": "110101110101101",
    "S": "011100010001110", "T": "111010010010010", "U": "101101101101111", "V": "101101101101010",
    "W": "101101111111101", "X": "101101010101101", "Y": "101101010010010", "Z": "111001010100111",
    ".": "000000000000010", "-": "000000111000000", "_": "000000000000111", "@": "010101111100011",
    "%": "101001010100101", "/": "001001010100100", "(": "010100100100010", ")": "010001001001010",
    ":": "000010000010000", "=": "000111000111000", "+": "000010111010000", " ": "000000000000000",
}


PALETTE = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
           (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207)]


class Canvas:
    """A tiny RGB raster with thick lines and filled boxes, enough for curves."""

    def __init__(self, width, height):
        self.w, self.h = width, height
        self.px = bytearray(b"\xff" * (width * height * 3))

    def dot(self, x, y, color, r=1):
        for yy in range(int(y) - r, int(y) + r + 1):
            for xx in range(int(x) - r, int(x) + r + 1):
                if 0 <= xx < self.w and 0 <= yy < self.h:
                    i = (yy * self.w + xx) * 3
                    self.px[i:i + 3] = bytes(color)

    def line(self, x0, y0, x1, y1, color, r=1):
        n = int(max(abs(x1 - x0), abs(y1 - y0))) + 1
        for k in range(n + 1):
            t = k / n
            self.dot(x0 + (x1 - x0) * t, y0 + (y1 - y0) * t, color, r)

    def box(self, x0, y0, x1, y1, color):
        for y in range(y0, y1):
            for x in range(x0, x1):
                self.dot(x, y, color, 0)

    def text(self, x, y, string, color=(0, 0, 0), scale=2):
        """Draws string with its top-left corner at (x, y); returns its width in pixels."""
        for k, ch in enumerate(string.upper()):
            bits = FONT.get(ch, FONT[" "])
            for i, bit in enumerate(bits):
                if bit == "1":
                    bx, by = x + (4 * k + i % 3) * scale, y + (i // 3) * scale
                    self.box(bx, by, bx + scale, by + scale, color)
        return 4 * scale * len(string)

    def png(self):
        raw = b"".join(b"\x00" + bytes(self.px[y * self.w * 3:(y + 1) * self.w * 3])
                       for y in range(self.h))

        def chunk(tag, data):
            return (struct.pack(">I", len(data)) + tag + data
                    + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF))

        return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", self.w, self.h, 8, 2, 0, 0, 0))
                + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def draw_panel(canvas, x0, y0, w, h, series, y_max, title):
    """Axes with 4 grid lines, tick labels, a title and one polyline per config (epochs
    on x, 0..y_max on y)."""
    grey, black = (220, 220, 220), (0, 0, 0)
    canvas.text(x0, y0 - 16, title)
    for k in range(0, 6):
        y = y0 + h - h * k / 5
        if k:
            canvas.line(x0, y, x0 + w, y, grey, 0)
        label = f"{y_max * k / 5:g}"
        canvas.text(x0 - 6 - 8 * len(label), int(y) - 5, label)
    canvas.line(x0, y0, x0, y0 + h, black, 0)
    canvas.line(x0, y0 + h, x0 + w, y0 + h, black, 0)
    epochs = sorted({e for points in series.values() for e in points})
    e_max = max(max(epochs), 1) if epochs else 1
    for e in sorted({0, e_max, e_max // 2}):
        canvas.text(int(x0 + w * e / e_max) - 4 * len(str(e)), y0 + h + 6, str(e))
    canvas.text(x0 + w // 2 - 20, y0 + h + 20, "EPOCH")
    if not epochs:
        return
    for i, (_, points) in enumerate(series.items()):
        color = PALETTE[i % len(PALETTE)]
        xy = [(x0 + w * e / e_max, y0 + h - h * min(v, y_max) / y_max) for e, v in sorted(points.items())]
        for (a, b), (c, d) in zip(xy, xy[1:]):
            canvas.line(a, b, c, d, color)
        for a, b in xy:
            canvas.dot(a, b, color, 2)


def nice_max(value):
    """A round axis limit >= value (1, 2 or 5 times a power of ten)."""
    if value <= 0:
        return 1.0
    p = 10 ** math.floor(math.log10(value))
    return next(m * p for m in (1, 2, 5, 10) if m * p >= value)


def write_curves_png(path, curves):
    """Left: validation AUC@20 (%), right: median rotation error (deg), per epoch; one
    colour per config, legend below (and in table.md)."""
    auc = {c: {e: v[0] for e, v in pts.items()} for c, pts in curves.items()}
    rot = {c: {e: v[1] for e, v in pts.items()} for c, pts in curves.items()}
    auc_max = nice_max(max([v for p in auc.values() for v in p.values()] + [0.0]))
    rot_max = nice_max(max([v for p in rot.values() for v in p.values()] + [0.0]))
    rows = (len(curves) + 1) // 2
    canvas = Canvas(900, 380 + 20 * rows)
    draw_panel(canvas, 70, 30, 340, 280, auc, auc_max, "VAL AUC@20 (%)")
    draw_panel(canvas, 530, 30, 340, 280, rot, rot_max, "VAL MEDIAN ROTATION ERROR (DEG)")
    for i, name in enumerate(curves):  # legend, two columns
        x, y = 70 + 460 * (i % 2), 360 + 20 * (i // 2)
        canvas.box(x, y, x + 24, y + 10, PALETTE[i % len(PALETTE)])
        canvas.text(x + 32, y, name[:50])
    with open(path + ".tmp", "wb") as f:
        f.write(canvas.png())
    os.replace(path + ".tmp", path)
    return auc_max, rot_max


def curves_legend(curves, auc_max, rot_max):
    names = ["blue", "orange", "green", "red", "purple", "brown", "pink", "grey", "olive", "cyan"]
    epochs = sorted({e for p in curves.values() for e in p})
    lines = [f"curves.png (mean over seeds of the validation rows of metrics.csv): left AUC@20, "
             f"0..{auc_max:g} %; right median rotation error, 0..{rot_max:g} deg; x: epoch "
             f"0..{max(epochs) if epochs else 0}. Colours:", ""]
    for i, c in enumerate(curves):
        last = curves[c][max(curves[c])] if curves[c] else None
        tail_text = f" (last epoch: AUC@20 {last[0]:.2f}, rot {last[1]:.2f} deg)" if last else ""
        lines.append(f"- {names[i % len(names)]}: {c}{tail_text}")
    return "\n".join(lines)


def write_outputs(out, rows, curves, args_summary):
    """table.md, table.json and curves.png; returns the markdown table."""
    table = table_markdown(rows)
    auc_max, rot_max = write_curves_png(os.path.join(out, "curves.png"), curves)
    sources = sorted({f"{r['config']}: {r['source']}" for r in rows if r["source"] != "srpose eval"})
    note = ("Mean ± sample standard deviation over seeds; AUCs in percent. Metrics from each "
            "run's eval/summary.json" + (" (split " + args_summary["eval_split"] + ")") + ".")
    md = ["# Sweep", "", note, ""]
    if sources:
        md += ["Scored from validation instead of srpose eval:", ""] + [f"- {s}" for s in sources] + [""]
    md += [table, "", curves_legend(curves, auc_max, rot_max), ""]
    with open(os.path.join(out, "table.md.tmp"), "w") as f:
        f.write("\n".join(md))
    os.replace(os.path.join(out, "table.md.tmp"), os.path.join(out, "table.md"))
    write_json_atomic(os.path.join(out, "table.json"),
                      {"sweep": args_summary, "rows": rows,
                       "curves": {c: {str(e): {"auc@20": v[0], "rot_med_deg": v[1]} for e, v in p.items()}
                                  for c, p in curves.items()}})
    return table


def main(argv):
    try:
        args = parse_args(argv)
    except UsageError as e:
        print(f"sweep: error: {e}", file=sys.stderr)
        return 2
    install_signal_handlers()
    try:
        if needs_binary(args) and not (os.path.isfile(args.srpose) and os.access(args.srpose, os.X_OK)):
            print(f"sweep: error: --srpose: not an executable: {args.srpose}", file=sys.stderr)
            return 2
        os.makedirs(args.out, exist_ok=True)
        run_all(args)
        rows = aggregate(args.out, args.configs, args.seeds, args.methods)
        curves = val_curves(args.out, args.configs, args.seeds)
        table = write_outputs(args.out, rows, curves,
                              {"configs": args.configs, "seeds": args.seeds, "set": args.set,
                               "eval_split": args.eval_split, "methods": args.methods,
                               "vary_data_seed": args.vary_data_seed})
    except SweepError as e:
        print(f"sweep: {e}", file=sys.stderr)
        return 1
    except (Interrupted, KeyboardInterrupt) as e:
        print(f"sweep: {e or 'interrupted'}; run the same command again to resume", file=sys.stderr)
        return 130
    print(table)
    print(f"\nwrote {os.path.join(args.out, 'table.md')}, table.json, curves.png")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
