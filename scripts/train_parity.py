#!/usr/bin/env python3
"""Training parity with the released code: the recipe as srpose settings, and runs compared.

Usage: train_parity.py flags FIXTURE
       train_parity.py compare FIXTURE CPU_RUN DEVICE_RUN [--tolerance 1e-3]

flags: the `--set` overrides that make `srpose train` follow the released recipe of
FIXTURE/recipe.json (tests/data/train_parity/*) on FIXTURE's pairs: the one mapping, used by
tests/cli/train_parity_test.cc and by scripts/gpu_check.sh's training-parity row.
compare: every step's loss terms of DEVICE_RUN/metrics.csv within the tolerance (relative) of
the released run (FIXTURE/released_steps.csv) and of CPU_RUN's, and every weight of
DEVICE_RUN/last.ckpt within the tolerance (absolute) of CPU_RUN/last.ckpt: the gradients of
the loss on the device, through twelve AdamW steps. Prints one line; exits 1 past a tolerance.
Needs torch (srpose's checkpoints are torch.save zips).
"""
import csv
import json
import os
import sys

TERMS = [("loss", "loss"), ("loss_rotation_angle", "loss_r"),
         ("loss_translation_angle", "loss_ta"), ("loss_translation", "loss_t"),
         ("loss_translation_direction", "loss_tn")]


def fail(message):
    print(f"train_parity: error: {message}", file=sys.stderr)
    sys.exit(2)


def flags(fixture):
    r = json.load(open(os.path.join(fixture, "recipe.json")))
    if r["three_phase"] or r["amsgrad"]:
        fail(f"{fixture}/recipe.json: three_phase and amsgrad are not part of the recipe")
    b = lambda v: "true" if v else "false"
    items = [f"data.name=features", f"data.root={fixture}", f"detector.name={r['features']}",
             f"model.task={r['task']}", f"model.n_layers={r['n_layers']}",
             f"model.num_heads={r['num_heads']}", f"model.d_model={r['d_model']}",
             f"trainer.batch_size={r['batch_size']}", f"trainer.epochs={r['epochs']}",
             f"trainer.lr={r['lr']!r}", f"trainer.pct_start={r['pct_start']!r}",
             f"trainer.weight_decay={r['weight_decay']!r}", f"trainer.beta2={r['betas'][1]!r}",
             f"trainer.eps={r['eps']!r}", f"trainer.div_factor={r['div_factor']!r}",
             f"trainer.final_div_factor={r['final_div_factor']!r}",
             f"trainer.base_momentum={r['base_momentum']!r}",
             f"trainer.max_momentum={r['max_momentum']!r}",
             f"trainer.cycle_momentum={b(r['cycle_momentum'])}",
             f"trainer.anneal={r['anneal_strategy']}",
             f"trainer.schedule={r['scheduler_interval']}", f"trainer.shuffle={b(r['shuffle'])}",
             f"trainer.precision={r['precision']}", "trainer.log_every=1", "trainer.workers=1",
             f"model.released_box_padding={b(r['task'] == 'object')}"]
    print("--set " + " ".join(items))


def train_rows(path):
    with open(path) as f:
        return [row for row in csv.DictReader(f) if row.get("phase", "train") == "train"]


def worst_relative(rows, reference, names):
    if len(rows) != len(reference):
        fail(f"{len(rows)} steps against {len(reference)}")
    return max(abs(float(a[m]) - float(b[t])) / abs(float(b[t]))
               for a, b in zip(rows, reference) for m, t in names)


def compare(fixture, cpu_run, device_run, tolerance):
    import torch

    device = train_rows(os.path.join(device_run, "metrics.csv"))
    released = train_rows(os.path.join(fixture, "released_steps.csv"))
    cpu = train_rows(os.path.join(cpu_run, "metrics.csv"))
    vs_released = worst_relative(device, released, TERMS)
    vs_cpu = worst_relative(device, cpu, [(m, m) for m, _ in TERMS])
    a = torch.load(os.path.join(cpu_run, "last.ckpt"), map_location="cpu")["model"]
    b = torch.load(os.path.join(device_run, "last.ckpt"), map_location="cpu")["model"]
    if sorted(a) != sorted(b):
        fail("the two runs' checkpoints hold different tensors")
    weights = max(float((a[k].double() - b[k].double()).abs().max()) for k in a)
    ok = max(vs_released, vs_cpu, weights) < tolerance
    print(f"{len(device)} steps: loss terms within {vs_released:.1e} of released, {vs_cpu:.1e} "
          f"of cpu; weights within {weights:.1e} of cpu" + ("" if ok else f" (>= {tolerance}: FAIL)"))
    return 0 if ok else 1


def main(argv):
    if len(argv) == 2 and argv[0] == "flags":
        flags(argv[1])
        return 0
    if len(argv) in (4, 6) and argv[0] == "compare":
        tolerance = float(argv[5]) if len(argv) == 6 and argv[4] == "--tolerance" else 1e-3
        return compare(argv[1], argv[2], argv[3], tolerance)
    fail("usage: train_parity.py flags FIXTURE | compare FIXTURE CPU_RUN DEVICE_RUN")


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
