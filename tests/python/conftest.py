"""Fixtures of the Python module's tests: the CLI beside it, the converted parity
checkpoint, a textured image pair, and helpers that run `srpose` for the counterpart."""
import importlib
import importlib.metadata
import os
import subprocess
import sys
import zipfile

import numpy as np
import pytest

import srpose

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
DATA = os.path.join(ROOT, "tests", "data")
SRPOSE_BIN = os.environ.get("SRPOSE_BIN", os.path.join(ROOT, "build", "srpose"))
# Converting the released checkpoint needs torch: Debian's python3-torch.
TORCH_PYTHON = "/usr/bin/python3" if os.path.exists("/usr/bin/python3") else sys.executable
K = "300,310,160,120"  # the intrinsics of the test pair (pixels of its 320x240 images)
K_ARRAY = np.array([[300.0, 0, 160], [0, 310, 120], [0, 0, 1]])
THREADS = 2


def import_matching_torch():
    """torch, imported, where its LibTorch is the one the module holds; else the test skips.

    A module built against LibTorch 2.11 (the CUDA build) beside Debian's torch 1.13 would
    load a second LibTorch into the process, so its version is read before any import."""
    try:
        version = importlib.metadata.version("torch")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("no torch here")
    held = srpose.build_info()["libtorch_version"]
    if version.split("+")[0].split("a")[0].split(".")[:2] != held.split(".")[:2]:
        pytest.skip(f"torch {version} here, the module holds LibTorch {held}")
    return importlib.import_module("torch")


def run_cli(*args, check=True):
    """`srpose ARGS` with the tests' thread count; its CompletedProcess."""
    command = [SRPOSE_BIN, *[str(a) for a in args]]
    if args[0] in ("infer", "detect", "eval", "bench"):
        command += ["--threads", str(THREADS)]
    done = subprocess.run(command, capture_output=True, text=True)
    if check and done.returncode != 0:
        raise AssertionError(f"{' '.join(command)} failed:\n{done.stdout}\n{done.stderr}")
    return done


def cli_error(*args):
    """The one line `srpose ARGS` fails with, without its "srpose: error: " prefix."""
    done = run_cli(*args, check=False)
    assert done.returncode != 0, done.stdout
    lines = [l for l in done.stderr.splitlines() if l.startswith("srpose: error: ")]
    assert len(lines) == 1, done.stderr
    return lines[0][len("srpose: error: "):]


@pytest.fixture(scope="session", autouse=True)
def threads():
    srpose.set_threads(THREADS)


@pytest.fixture(scope="session")
def work(tmp_path_factory):
    return tmp_path_factory.mktemp("srpose_python")


@pytest.fixture(scope="session")
def parity_ckpt(work):
    """tests/data/parity_small.ckpt (released layout, random weights) converted."""
    out = str(work / "parity.ckpt")
    subprocess.run([TORCH_PYTHON, os.path.join(ROOT, "scripts", "convert_official_checkpoint.py"),
                    os.path.join(DATA, "parity_small.ckpt"), out], check=True,
                   capture_output=True)
    return out


@pytest.fixture(scope="session")
def pair(work):
    """Two PNG files: the SuperPoint fixture's image and a shifted copy."""
    a = srpose.read_image(os.path.join(DATA, "superpoint_small_input.png"))
    b = np.roll(a, (4, -6), axis=(0, 1))
    paths = str(work / "a.png"), str(work / "b.png")
    srpose.write_image(paths[0], a)
    srpose.write_image(paths[1], b)
    return paths


@pytest.fixture(scope="session")
def estimator(parity_ckpt):
    """The parity checkpoint served as the CLI tests serve it (512 keypoints at 320x240)."""
    return srpose.PoseEstimator(parity_ckpt, max_keypoints=512, resize="320x240")


SERVE_FLAGS = ("--max-keypoints", "512", "--resize", "320x240")


def evil_checkpoint(path, marker):
    """A torch-style archive whose pickle would run os.system("touch MARKER")."""
    touch = f"touch {marker}".encode()
    pickle = (b"\x80\x02cposix\nsystem\nX" + len(touch).to_bytes(4, "little") + touch + b"\x85R.")
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as z:
        z.writestr("evil/data.pkl", pickle)
        z.writestr("evil/version", "3\n")
    return path
