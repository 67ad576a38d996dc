"""The package `pip install .` installed (run by the venv's python, build folder not on the
path): it is the installed copy, and it estimates what the build folder's module does."""
import json
import os
import subprocess
import sys

import numpy as np

import srpose
from conftest import K_ARRAY, ROOT, run_cli


def test_the_installed_package_is_imported():
    where = os.path.dirname(srpose.__file__)
    assert where.startswith(sys.prefix) and "site-packages" in where, where
    assert not where.startswith(os.path.join(ROOT, "build"))
    assert srpose.__version__ == srpose.build_info()["srpose_version"]


def test_the_installed_package_is_this_builds():
    # build/ and build-cuda/ install into different venvs: the module must hold the LibTorch
    # and the CUDA record of the build whose tests run.
    version = run_cli("--version").stdout
    info = srpose.build_info()
    assert f"libtorch {info['libtorch_version']}\n" in version, version
    assert ("cuda: not compiled in" in version) == (not info["cuda_compiled"]), version


def test_the_installed_package_serves_the_example(parity_ckpt, pair, work):
    done = subprocess.run(
        [sys.executable, os.path.join(ROOT, "examples", "python", "estimate_and_evaluate.py"),
         parity_ckpt, *pair, "300,310,160,120", "--out", str(work / "example"), "--pairs", "1"],
        capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    pose = srpose.PoseEstimator(parity_ckpt).estimate(*pair, K_ARRAY, K_ARRAY)
    assert pose.valid and np.isfinite(pose.t).all()
    rows = (work / "example" / "eval" / "results.jsonl").read_text().splitlines()
    assert json.loads(rows[0])["method"] == "srpose"
