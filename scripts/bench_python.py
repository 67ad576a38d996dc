#!/usr/bin/python3
"""The Python API's estimate beside the C++ API's, in one process on one estimator.

Usage: /usr/bin/python3 scripts/bench_python.py [--srpose build/srpose]
           [--module build/python] [--keypoints 1024] [--runs 5] [--threads 2] [--json]

`srpose bench --what pair --save-checkpoint` writes the random checkpoint the pair bench
serves (SuperPoint, 6 layers); two 640x480 JPEG files are made here. Each run times
srpose.PoseEstimator.estimate(file0, file1, K, K) from Python, then the same call (read,
check, PoseEstimator::Estimate) timed inside C++, alternating, after one untimed run of
each. Prints the medians and their ratio: what the binding adds.
"""
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from make_reference_fixtures import OneLineParser, fail as fail_with

PROG = "bench_python"
HERE = os.path.dirname(os.path.abspath(__file__))


def fail(message):
    fail_with(message, PROG)


def parse_args(argv):
    p = OneLineParser(prog=PROG, description=__doc__.strip().splitlines()[0])
    p.add_argument("--srpose", default=os.path.join(os.path.dirname(HERE), "build", "srpose"))
    p.add_argument("--module", default=os.path.join(os.path.dirname(HERE), "build", "python"),
                   help="folder holding the srpose package (default: the build folder's)")
    p.add_argument("--keypoints", type=int, default=1024)
    p.add_argument("--runs", type=int, default=5)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    a = p.parse_args(argv)
    if a.runs < 1 or a.threads < 1 or a.keypoints < 1:
        fail("--runs, --threads and --keypoints must be >= 1")
    if not os.path.isdir(os.path.join(a.module, "srpose")):
        fail(f"--module {a.module}: no srpose package there (build with SRPOSE_PYTHON on)")
    return a


def texture(seed, shape=(480, 640)):
    """Smooth random blobs at several scales: corners everywhere, as a photo has."""
    rng = np.random.default_rng(seed)
    image = np.zeros(shape)
    for cells in (8, 24, 80):
        coarse = rng.random((cells * shape[0] // shape[1] + 1, cells + 1))
        rows = np.linspace(0, coarse.shape[0] - 1, shape[0]).astype(int)
        cols = np.linspace(0, coarse.shape[1] - 1, shape[1]).astype(int)
        image += coarse[np.ix_(rows, cols)]
    return (255 * image / image.max()).astype(np.uint8)


def main(argv):
    a = parse_args(argv)
    sys.path.insert(0, a.module)
    import srpose  # noqa: E402  (from --module)

    with tempfile.TemporaryDirectory(prefix="srpose_bench_python_") as tmp:
        ckpt = os.path.join(tmp, "bench.ckpt")
        done = subprocess.run([a.srpose, "bench", "--what", "pair", "--keypoints", str(a.keypoints),
                               "--runs", "1", "--warmup", "0", "--threads", str(a.threads),
                               "--save-checkpoint", ckpt, "--json"], capture_output=True, text=True)
        if done.returncode != 0:
            fail(f"srpose bench --save-checkpoint: {done.stderr.strip().splitlines()[-1:]}")
        files = [os.path.join(tmp, f"{i}.jpg") for i in range(2)]
        base = texture(0)
        srpose.write_image(files[0], base)
        srpose.write_image(files[1], np.roll(base, (6, -9), axis=(0, 1)))
        srpose.set_threads(a.threads)
        est = srpose.PoseEstimator(ckpt, max_keypoints=a.keypoints)
        K = (500.0, 500.0, 320.0, 240.0)
        python_ms, cpp_ms = [], []
        for i in range(a.runs + 1):
            start = time.perf_counter()
            pose = est.estimate(files[0], files[1], K, K)
            elapsed = (time.perf_counter() - start) * 1e3
            native = est._time_estimate(files[0], files[1], K, K, 1)[0]
            if i > 0:  # the first of each is the warm-up
                python_ms.append(elapsed)
                cpp_ms.append(native)
    result = {"what": "python-estimate", "keypoints": a.keypoints, "threads": a.threads,
              "found": [pose.num_keypoints0, pose.num_keypoints1],
              "python_median_ms": statistics.median(python_ms),
              "cpp_median_ms": statistics.median(cpp_ms),
              "python_min_ms": min(python_ms), "cpp_min_ms": min(cpp_ms),
              "python_ms": python_ms, "cpp_ms": cpp_ms}
    result["ratio"] = result["python_median_ms"] / result["cpp_median_ms"]
    if a.json:
        print(json.dumps(result))
    else:
        print(f"estimate, {a.keypoints} keypoints, {a.threads} threads, {a.runs} runs, median "
              f"(min): Python {result['python_median_ms']:.1f} ({result['python_min_ms']:.1f}) "
              f"ms, C++ {result['cpp_median_ms']:.1f} ({result['cpp_min_ms']:.1f}) ms, ratio "
              f"{result['ratio']:.3f} ({result['python_min_ms'] / result['cpp_min_ms']:.3f})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
