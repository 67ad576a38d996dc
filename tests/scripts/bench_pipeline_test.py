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
            with open(raw) as f:
                measured = json.load(f)
            cpu = measured["sgemm_before"]["cpu"]
            rows = [line for line in done.stdout.splitlines() if line.startswith("| ")]
            self.assertEqual(rows[0].split("|")[1].strip(), "pipeline")
            labels = [r.split("|")[1].strip() for r in rows[1:]]
            self.assertEqual(len(labels), 8, done.stdout)  # no released pipeline asked
            self.assertNotIn("failed", done.stdout)
            for label, row in zip(labels, rows[1:]):
                pair_ms = row.split("|")[3].strip()
                if "bf16" in label and not cpu["native_bf16"]:  # refused, naming the feature
                    self.assertRegex(pair_ms, r"^refused: .*AVX512_BF16", row)
                else:
                    self.assertGreater(float(pair_ms), 0, row)
            lines = done.stdout.splitlines()
            self.assertEqual(lines[0], f"CPU: {cpu['model']} (family {cpu['family']}, model "
                             f"{cpu['model_number']}), ISA {' '.join(cpu['isa'])}; profile "
                             f"{cpu['profile']}: oneDNN {cpu['onednn'] or '-'}, OpenBLAS "
                             f"{cpu['openblas'] or '-'}, ATen {cpu['aten'] or 'its own choice'}, "
                             f"native bf16 {'yes' if cpu['native_bf16'] else 'no'}")
            self.assertRegex(lines[1], r"^sgemm 2048: \d+ / \d+ GFLOP/s")
            self.assertEqual(measured["SuperPoint fp32_64"]["found"], [64, 64])
            self.assertEqual(measured["DISK fp32_64"]["detector"], "disk")
            # The Python API beside the C++ API on one estimator (scripts/bench_python.py).
            python = measured["SuperPoint fp32, Python API_64"]
            self.assertEqual(python["found"], [64, 64])
            self.assertGreater(python["cpp_median_ms"], 0)
            self.assertAlmostEqual(python["ratio"],
                                   python["python_median_ms"] / python["cpp_median_ms"])
            self.assertRegex(labels[7], r"^SuperPoint fp32, Python API \(C\+\+ API, same "
                             r"process: \d+ ms, x\d\.\d{3}\)$")

    def test_train_step_rows_without_the_released_code(self):
        with tempfile.TemporaryDirectory() as tmp:
            raw = os.path.join(tmp, "rows.json")
            done = run("bench_train_step.py", "--srpose", SRPOSE, "--batch", "2",
                       "--keypoints", "32", "--layers", "1", "--runs", "1", "--json", raw)
            self.assertEqual(done.returncode, 0, done.stderr)
            with open(raw) as f:
                measured = json.load(f)
        self.assertEqual(sorted(measured), ["srpose_bf16", "srpose_fp32",
                                            "srpose_fp32_plain_attention"])  # no released rows
        self.assertEqual(measured["srpose_fp32"]["attention"], "fused")
        self.assertEqual(measured["srpose_fp32_plain_attention"]["attention"], "plain")
        fp32 = measured["srpose_fp32"]
        self.assertNotIn("error", fp32)
        cpu = fp32["cpu"]
        lines = done.stdout.splitlines()
        self.assertTrue(lines[0].startswith(f"CPU: {cpu['model']} (family {cpu['family']}, "),
                        lines[0])
        self.assertTrue(lines[0].endswith(f"native bf16 {'yes' if cpu['native_bf16'] else 'no'}"),
                        lines[0])
        tables = "\n".join(lines).split("\n\n")
        rows = [line for line in tables[-2].splitlines() if line.startswith("| ")]
        self.assertEqual([c.strip() for c in rows[0].split("|")[1:-1]],
                         ["code", "precision", "step ms (median)", "min", "max", "pairs/s",
                          "peak RSS MB", "vs released same precision"])
        cells = {tuple(c.strip() for c in r.split("|")[1:3]): [c.strip() for c in
                                                               r.split("|")[3:-1]]
                 for r in rows[1:]}
        self.assertEqual(sorted(cells), [("srpose", "bf16"), ("srpose", "fp32"),
                                         ("srpose, plain attention", "fp32")], done.stdout)
        step, low, high, pairs_per_s, rss, ratio = cells[("srpose", "fp32")]
        self.assertGreater(float(step), 0, done.stdout)
        self.assertLessEqual(float(low), float(step))
        self.assertGreaterEqual(float(high), float(step))
        self.assertGreater(float(pairs_per_s), 0, done.stdout)
        self.assertGreater(float(rss), 0, done.stdout)
        self.assertEqual(ratio, "-")  # no released step to compare with
        bf16 = cells[("srpose", "bf16")][0]
        if cpu["native_bf16"]:
            self.assertGreater(float(bf16), 0, done.stdout)
        else:  # refused, naming the feature
            self.assertRegex(bf16, r"^refused: .*AVX512_BF16", done.stdout)
        self.assertNotIn("failed", done.stdout)
        # The profile: each fp32 step's parts, which sum to about the step.
        profile = [line.split("|")[1:-1] for line in tables[-1].splitlines()
                   if line.startswith("| ") and not line.startswith("| code")]
        self.assertEqual([c.strip() for c in tables[-1].splitlines()[0].split("|")[1:-1]],
                         ["code", "precision", "zero_grad", "forward_loss", "backward",
                          "optimizer"])
        parts = {c[0].strip(): [float(x) for x in c[2:]]
                 for c in profile if c[1].strip() == "fp32"}
        self.assertEqual(sorted(parts), ["srpose", "srpose, plain attention"], done.stdout)
        for code, values in parts.items():
            self.assertTrue(all(v >= 0 for v in values), done.stdout)
            self.assertGreater(values[1], 0, done.stdout)  # the forward took time
            self.assertLessEqual(sum(values), 1.05 * float(cells[(code, "fp32")][2]) + 1,
                                 done.stdout)  # no part outlasts the slowest step
        half = run("bench_train_step.py", "--srpose", SRPOSE, "--released-srpose", "/x")
        self.assertEqual(half.returncode, 1)
        self.assertEqual(half.stderr.strip(),
                         "bench_train_step: error: --released-srpose and --released-lightglue "
                         "go together")
        self.assertEqual(half.stdout, "")
        no_python = run("bench_train_step.py", "--srpose", SRPOSE, "--released-python",
                        "/nonexistent/python")
        self.assertEqual(no_python.returncode, 1)
        self.assertEqual(no_python.stderr.strip(), "bench_train_step: error: --released-python "
                         "/nonexistent/python: not an executable")
        no_malloc = run("bench_train_step.py", "--srpose", SRPOSE, "--released-malloc",
                        "/nonexistent/libm.so")
        self.assertEqual(no_malloc.returncode, 1)
        self.assertEqual(no_malloc.stderr.strip(), "bench_train_step: error: --released-malloc "
                         "/nonexistent/libm.so: no such file")

    def test_refusals_are_one_line(self):
        half = run("bench_pipeline.py", "--srpose", SRPOSE, "--released-srpose", "/x")
        self.assertEqual(half.returncode, 1)
        self.assertEqual(half.stderr.strip(),
                         "bench_pipeline: error: --released-srpose and --released-lightglue "
                         "go together")
        no_python = run("bench_pipeline.py", "--srpose", SRPOSE, "--released-python", "/x/py")
        self.assertEqual(no_python.returncode, 1)
        self.assertEqual(no_python.stderr.strip(),
                         "bench_pipeline: error: --released-python /x/py: not an executable")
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
