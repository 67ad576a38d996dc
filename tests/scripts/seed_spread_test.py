#!/usr/bin/python3
"""scripts/seed_spread.py: its table and JSON are the runs' metrics.csv numbers, seeds change
the runs, a precision the CPU lacks is a "refused" row, and bad arguments stop with one line.

Usage: seed_spread_test.py SRPOSE_BIN
"""
import csv
import json
import os
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPT = os.path.join(HERE, "..", "..", "scripts", "seed_spread.py")
SRPOSE = sys.argv.pop(1) if len(sys.argv) > 1 else os.path.join(HERE, "..", "..", "build", "srpose")
# Stage 1's config cut to two steps of 8 pairs (and 8 validation pairs).
TINY = ["data.keypoints.train_pairs=16", "data.keypoints.val_pairs=8",
        "data.keypoints.test_pairs=8", "trainer.epochs=1"]


def run(*args, env=None):
    return subprocess.run(["/usr/bin/python3", SCRIPT, "--srpose", SRPOSE, *args],
                          capture_output=True, text=True, env=env)


class SeedSpreadTest(unittest.TestCase):
    def test_table_and_json_are_the_runs_numbers(self):
        # The avx2 profile hides native bf16 on every CPU: bf16 is refused everywhere.
        env = dict(os.environ, SRPOSE_CPU_PROFILE="avx2")
        with tempfile.TemporaryDirectory() as tmp:
            out, raw = os.path.join(tmp, "runs"), os.path.join(tmp, "r.json")
            done = run("--seeds", "0,1", "--out", out, "--json", raw, "--set", *TINY, env=env)
            self.assertEqual(done.returncode, 0, done.stderr)
            with open(raw) as f:
                results = json.load(f)
            with open(os.path.join(out, "fp32_seed1", "metrics.csv")) as f:
                rows = list(csv.DictReader(f))
        fp32 = results["fp32"]
        self.assertEqual(sorted(fp32), ["0", "1"])
        train = [float(r["loss"]) for r in rows if r["phase"] == "train"]
        val = [r for r in rows if r["phase"] == "val"][-1]
        self.assertEqual(fp32["1"]["steps"], 2)
        self.assertAlmostEqual(fp32["1"]["train_loss"], sum(train) / len(train), places=12)
        self.assertAlmostEqual(fp32["1"]["val_median_rot_deg"],
                               float(val["val_median_rot_deg"]), places=12)
        self.assertNotEqual(fp32["0"]["train_loss"], fp32["1"]["train_loss"])  # seeds matter
        for seed in ("0", "1"):
            self.assertIn("AVX512_BF16", results["bf16"][seed]["error"])
        lines = done.stdout.splitlines()
        self.assertIn(f"| fp32 | 1 | 2 | {fp32['1']['train_loss']:.4f} | ", done.stdout)
        self.assertEqual(sum(line.startswith("| bf16 | ") and "| refused: " in line
                             for line in lines), 2, done.stdout)
        self.assertEqual(lines[-1], "bf16 within fp32's seed spread (seed by seed): final "
                         "train loss - / -; val median rot - / -")

    def test_refusals_are_one_line(self):
        with tempfile.TemporaryDirectory() as tmp:
            open(os.path.join(tmp, "kept"), "w").close()
            cases = [(["--seeds", "0,x"], "--seeds 0,x: expected comma-separated integers"),
                     (["--seeds", "1,1"], "--seeds 1,1: expected distinct non-negative integers"),
                     (["--precisions", "fp32,fp16"], "--precisions: 'fp16' is not fp32 or bf16"),
                     (["--threads", "0"], "--threads 0: must be >= 1"),
                     (["--set", "trainer.seed"], "--set trainer.seed: expected KEY=VALUE"),
                     (["--config", os.path.join(tmp, "none.yaml")], "none.yaml: no such file"),
                     (["--out", tmp], f"--out {tmp}: not empty (use --force to replace it)")]
            for args, message in cases:
                done = run(*args)
                self.assertEqual(done.returncode, 1, args)
                lines = done.stderr.strip().splitlines()
                self.assertEqual(len(lines), 1, lines)
                self.assertTrue(lines[0].startswith("seed_spread: error: "), lines)
                self.assertIn(message, lines[0])
            self.assertEqual(os.listdir(tmp), ["kept"])  # nothing lost, nothing written


if __name__ == "__main__":
    unittest.main()
