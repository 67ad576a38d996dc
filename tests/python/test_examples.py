"""examples/python/estimate_and_evaluate.py runs start to end on the repository's fixtures."""
import json
import os
import subprocess
import sys

import numpy as np

import srpose
from conftest import ROOT


def test_example_estimates_draws_and_evaluates(parity_ckpt, pair, work):
    out = work / "example"
    done = subprocess.run(
        [sys.executable, os.path.join(ROOT, "examples", "python", "estimate_and_evaluate.py"),
         parity_ckpt, *pair, "300,310,160,120", "--out", str(out), "--pairs", "2"],
        capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "R = " in done.stdout and "| srpose" in done.stdout
    picture = srpose.read_image(out / "epipolar.png")
    assert picture.shape == (240, 640, 3)
    rows = (out / "eval" / "results.jsonl").read_text().splitlines()
    assert len(rows) == 2 and all(json.loads(r)["method"] == "srpose" for r in rows)
    assert len(os.listdir(out / "features" / "test")) == 2


def test_example_refuses_bad_input_in_one_line(work):
    done = subprocess.run(
        [sys.executable, os.path.join(ROOT, "examples", "python", "estimate_and_evaluate.py"),
         str(work / "missing.ckpt"), "a.png", "b.png", "1,1,1,1", "--out", str(work / "x")],
        capture_output=True, text=True)
    assert done.returncode != 0
    assert done.stderr.strip().count("\n") == 0 and "missing.ckpt" in done.stderr
