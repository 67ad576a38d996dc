#!/usr/bin/python3
"""Tests of scripts/bench_pipeline.py (with the real srpose binary, tiny settings) and of
scripts/bench_released.py's refusals (the released checkouts are not part of the tests).

Usage: bench_pipeline_test.py SRPOSE_BINARY
"""
import json
import os
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPTS = os.path.join(HERE, "..", "..", "scripts")
SRPOSE = None


def run(script, *args):
    return subprocess.run(["/usr/bin/python3", os.path.join(SCRIPTS, script), *args],
                          capture_output=True, text=True)


class BenchPipelineTest(unittest.TestCase):
    def test_every_row_is_measured_and_kept_as_json(self):
        with tempfile.TemporaryDirectory() as tmp:
            raw = os.path.join(tmp, "rows.json")
            done = run("bench_pipeline.py", "--srpose", SRPOSE, "--keypoints", "64",
                       "--runs", "1", "--json", raw)
            self.assertEqual(done.returncode, 0, done.stderr)
            rows = [line for line in done.stdout.splitlines() if line.startswith("| ")]
            self.assertEqual(rows[0].split("|")[1].strip(), "pipeline")
            labels = [r.split("|")[1].strip() for r in rows[1:]]
            self.assertEqual(len(labels), 7, done.stdout)  # no released pipeline asked
            self.assertNotIn("failed", done.stdout)
            for row in rows[1:]:
                pair_ms = row.split("|")[3].strip()
                self.assertGreater(float(pair_ms), 0, row)
            self.assertRegex(done.stdout.splitlines()[0], r"^sgemm 2048: \d+ / \d+ GFLOP/s")
            with open(raw) as f:
                measured = json.load(f)
            self.assertEqual(measured["SuperPoint fp32_64"]["found"], [64, 64])
            self.assertEqual(measured["DISK fp32_64"]["detector"], "disk")

    def test_refusals_are_one_line(self):
        half = run("bench_pipeline.py", "--srpose", SRPOSE, "--released-srpose", "/x")
        self.assertEqual(half.returncode, 1)
        self.assertEqual(half.stderr.strip(),
                         "bench_pipeline: error: --released-srpose and --released-lightglue "
                         "go together")
        with tempfile.TemporaryDirectory() as tmp:
            not_checkout = run("bench_released.py", "--srpose-repo", tmp, "--lightglue-repo", tmp)
            self.assertEqual(not_checkout.returncode, 1)
            self.assertEqual(not_checkout.stderr.strip(),
                             f"bench_released: error: --srpose-repo {tmp}: has no "
                             "model/relpose.py: not a checkout of the released code")
            runs = run("bench_released.py", "--srpose-repo", tmp, "--lightglue-repo", tmp,
                       "--runs", "0")
            self.assertEqual(runs.returncode, 2)
            self.assertIn("--runs: must be >= 1, got 0", runs.stderr)


if __name__ == "__main__":
    SRPOSE = sys.argv.pop(1)
    unittest.main()
