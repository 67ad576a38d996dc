#!/usr/bin/python3
"""trainer.schedule: the learning rate of every step of a full `srpose train` run equals
PyTorch's OneCycleLR (Debian's python3-torch), stepped every optimizer step (step) or once
per epoch as the released model was trained (epoch: OneCycleLR(epochs=E,
steps_per_epoch=1), Lightning's default interval); an epoch-schedule run stopped mid-epoch
and resumed logs the same rows as the uninterrupted one.

Usage: one_cycle_test.py SRPOSE_BINARY [unittest arguments]"""
import csv
import os
import subprocess
import sys
import tempfile
import unittest

import torch

SRPOSE = sys.argv.pop(1) if len(sys.argv) > 1 else "build/srpose"
EPOCHS, STEPS_PER_EPOCH, LR, PCT_START = 7, 8, 1e-3, 0.3
TINY = ["data.name=synthetic_keypoints", "data.keypoints.num_keypoints=32",
        "data.keypoints.descriptor_dim=16", "data.keypoints.num_points=60",
        f"data.keypoints.train_pairs={2 * STEPS_PER_EPOCH}", "data.keypoints.val_pairs=4",
        "model.n_layers=1", "model.num_heads=2", "model.d_model=16", "trainer.workers=1",
        "trainer.batch_size=2", "trainer.log_every=1", f"trainer.epochs={EPOCHS}",
        f"trainer.lr={LR}", f"trainer.pct_start={PCT_START}"]


def pytorch_lrs(schedule):
    """The LR of each optimizer step under torch.optim.lr_scheduler.OneCycleLR."""
    optimizer = torch.optim.AdamW([torch.zeros(1, requires_grad=True)], lr=LR)
    per_epoch = schedule == "step"
    scheduler = torch.optim.lr_scheduler.OneCycleLR(
        optimizer, max_lr=LR, epochs=EPOCHS, steps_per_epoch=STEPS_PER_EPOCH if per_epoch else 1,
        pct_start=PCT_START)
    lrs = []
    for _ in range(EPOCHS):
        for _ in range(STEPS_PER_EPOCH):
            lrs.append(optimizer.param_groups[0]["lr"])
            optimizer.step()
            if per_epoch:
                scheduler.step()
        if not per_epoch:
            scheduler.step()
    return lrs


def train_rows(run_dir):
    """metrics.csv's train rows without the throughput (a timing)."""
    with open(os.path.join(run_dir, "metrics.csv")) as f:
        rows = [r for r in csv.DictReader(f) if r["phase"] == "train"]
    for r in rows:
        del r["pairs_per_s"]
    return rows


class OneCycleScheduleTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()

    def tearDown(self):
        self.tmp.cleanup()

    def train(self, name, *settings, resume=False):
        out = os.path.join(self.tmp.name, name)
        where = ["--resume", out] if resume else ["--out", out]
        r = subprocess.run([SRPOSE, "train", "--no-progress", "--threads", "1", *where,
                            "--set", *TINY, *settings], capture_output=True, text=True)
        self.assertEqual(r.returncode, 0, r.stderr[-2000:])
        return out

    def test_both_intervals_match_pytorch_over_a_full_run(self):
        for schedule in ("step", "epoch"):
            rows = train_rows(self.train(schedule, f"trainer.schedule={schedule}"))
            self.assertEqual([int(r["step"]) for r in rows], list(range(1, EPOCHS * STEPS_PER_EPOCH + 1)))
            expected = pytorch_lrs(schedule)
            for row, lr in zip(rows, expected):  # metrics.csv keeps 6 significant digits
                self.assertAlmostEqual(float(row["lr"]) / lr, 1.0, delta=1e-5,
                                       msg=f"{schedule} step {row['step']}")
            per_epoch = {lr for lr in expected[:STEPS_PER_EPOCH]}
            self.assertEqual(len(per_epoch), 1 if schedule == "epoch" else STEPS_PER_EPOCH, schedule)

    def test_epoch_schedule_resumes_to_the_same_rows(self):
        full = train_rows(self.train("full", "trainer.schedule=epoch"))
        self.train("parts", "trainer.schedule=epoch", f"trainer.max_steps={STEPS_PER_EPOCH * 3 + 3}")
        resumed = train_rows(self.train("parts", "trainer.max_steps=0", resume=True))
        self.assertEqual(resumed, full)


if __name__ == "__main__":
    unittest.main()
