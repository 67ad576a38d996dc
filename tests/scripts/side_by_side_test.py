#!/usr/bin/python3
"""Refusals of the side-by-side training scripts (scripts/released_train.py and
scripts/train_side_by_side.sh), which run the released code and so cannot train here: each
bad argument must stop with one line naming it before anything runs or is written.

Usage: side_by_side_test.py SRPOSE_BIN
"""
import os
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPTS = os.path.join(HERE, "..", "..", "scripts")
SRPOSE = sys.argv.pop(1) if len(sys.argv) > 1 else os.path.join(HERE, "..", "..", "build", "srpose")
TRAINING = ["--data", "d", "--init", "i.ckpt", "--epochs", "1", "--batch-size", "1",
            "--lr", "1e-3", "--pct-start", "0.3"]


def run(command, env=None, cwd=None):
    done = subprocess.run(command, capture_output=True, text=True, env=env, cwd=cwd)
    lines = [l for l in done.stderr.splitlines() if l.strip()]
    return done.returncode, lines


class ReleasedTrainTest(unittest.TestCase):
    def released_train(self, *args):
        with tempfile.TemporaryDirectory() as tmp:
            code, lines = run(["/usr/bin/python3", os.path.join(SCRIPTS, "released_train.py"),
                               "--srpose-repo", tmp, *args], cwd=tmp)
            self.assertEqual(os.listdir(tmp), [], "a refused run wrote something")
        return code, lines

    def test_bf16_model_needs_bf16(self):
        code, lines = self.released_train(*TRAINING, "--out", "out", "--bf16-model")
        self.assertEqual(code, 2)
        self.assertIn("argument --bf16-model: needs --bf16", lines[-1])

    def test_bf16_model_is_a_training_flag(self):
        code, lines = self.released_train("--make-init", "x.ckpt", "--bf16-model")
        self.assertEqual(code, 2)
        self.assertIn("--bf16-model", lines[-1])


class SideBySideTest(unittest.TestCase):
    def side_by_side(self, *args, env=None):
        with tempfile.TemporaryDirectory() as tmp:
            repo = os.path.join(tmp, "SRPose")
            os.makedirs(os.path.join(repo, "model"))
            open(os.path.join(repo, "model", "relpose.py"), "w").close()
            out = os.path.join(tmp, "out")
            # A stand-in for a Python with torch 2: it prints a version whatever it is asked.
            torch2 = os.path.join(tmp, "python-torch2")
            with open(torch2, "w") as f:
                f.write("#!/bin/sh\necho 2.11.0\n")
            os.chmod(torch2, 0o755)
            args = [a.replace("TORCH2", torch2) for a in args]
            code, lines = run(["bash", os.path.join(SCRIPTS, "train_side_by_side.sh"),
                               "--srpose-repo", repo, "--srpose", SRPOSE, "--out", out,
                               "--picture", os.path.join(tmp, "p.png"), *args], env=env)
            self.assertFalse(os.path.exists(out), "a refused run made its folder")
        self.assertNotEqual(code, 0)
        self.assertEqual(len(lines), 1, lines)
        return lines[0]

    def test_bf16_is_refused_before_any_run_where_the_cpu_lacks_it(self):
        # The avx2 profile hides native bf16 on every CPU (and is allowed on every x86-64
        # CPU this project runs on), so the refusal is tested everywhere.
        env = dict(os.environ, SRPOSE_CPU_PROFILE="avx2")
        line = self.side_by_side("--bf16", "--released-python", "TORCH2", env=env)
        self.assertIn("--bf16: this CPU has no native bf16 (AVX512_BF16)", line)

    def test_bf16_needs_torch_2_for_the_released_model(self):
        # Debian's torch 1.13 (the default --released-python) cannot run the released model
        # under CPU bf16 autocast: refused before the CPU is even probed.
        line = self.side_by_side("--bf16")
        self.assertIn("--bf16: the released model under CPU bf16 autocast needs torch 2", line)
        self.assertIn("give --released-python", line)

    def test_released_python_without_torch(self):
        line = self.side_by_side("--released-python", "/bin/false")
        self.assertIn("--released-python /bin/false: cannot import torch", line)

    def test_bad_threads(self):
        self.assertIn("--threads 0: not a positive integer", self.side_by_side("--threads", "0"))

    def test_unknown_argument(self):
        self.assertIn("unknown argument '--bogus'", self.side_by_side("--bogus"))


if __name__ == "__main__":
    unittest.main()
