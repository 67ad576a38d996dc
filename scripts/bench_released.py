#!/usr/bin/python3
"""Time the released Python pipeline on one 640x480 pair: the baseline of docs/PERFORMANCE.md.

Usage: /usr/bin/python3 scripts/bench_released.py --srpose-repo PATH --lightglue-repo PATH
           [--keypoints 1024] [--layers 6] [--runs 5] [--warmup 1] [--threads 2] [--json]

What is timed is the released PL_RelPose.predict_one_data without its data loader: two JPEG
files decoded (cv2.imread, as LightGlue's load_image), LightGlue's SuperPoint
(max_num_keypoints = --keypoints, detection_threshold 0, as PL_RelPose builds it) on each
image, then the released RelPose (features superpoint, scene task, --layers layers, 4 heads)
on the two keypoint sets, all in float32 under torch.no_grad. The weights are seeded random
ones of the released shapes (no download): the time of a dense network does not depend on
its values, and the detection threshold 0 keeps exactly --keypoints keypoints per image.
The images are blurred noise and a small homography of it, as `srpose bench --what pair`
uses. The released code is imported as scripts/make_reference_fixtures.py does it (neither
checkout is installed or modified).

Prints one line per stage (median / min / max ms over --runs, after --warmup untimed runs),
or one JSON object with --json. Runs on Debian's python3 with python3-torch and
python3-opencv.
"""
import json
import os
import statistics
import sys
import tempfile
import time

import make_reference_fixtures as released

PROG = "bench_released"


def fail(message):
    released.fail(message, PROG)


def parse_args(argv):
    p = released.OneLineParser(prog=PROG, description=__doc__.strip().splitlines()[0])
    p.add_argument("--srpose-repo", required=True, help="checkout of frickyinn/SRPose")
    p.add_argument("--lightglue-repo", required=True, help="checkout of cvg/LightGlue")
    p.add_argument("--keypoints", type=int, default=1024, help="keypoints per image (1024)")
    p.add_argument("--layers", type=int, default=6, help="RelPose layers (6, the paper's)")
    p.add_argument("--runs", type=int, default=5, help="timed runs (5)")
    p.add_argument("--warmup", type=int, default=1, help="untimed runs first (1)")
    p.add_argument("--threads", type=int, default=2, help="torch threads (2)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    a = p.parse_args(argv)
    for name in ("keypoints", "layers", "runs", "threads"):
        if getattr(a, name) < 1:
            p.error(f"argument --{name}: must be >= 1, got {getattr(a, name)}")
    if a.warmup < 0:
        p.error(f"argument --warmup: must be >= 0, got {a.warmup}")
    for flag, repo, path in (("--srpose-repo", a.srpose_repo, "model/relpose.py"),
                             ("--lightglue-repo", a.lightglue_repo, "lightglue/superpoint.py")):
        if not os.path.isfile(os.path.join(repo, path)):
            fail(f"{flag} {repo}: has no {path}: not a checkout of the released code")
    a.srpose_repo, a.lightglue_repo = (os.path.abspath(a.srpose_repo),
                                       os.path.abspath(a.lightglue_repo))
    return a


def write_images(folder, cv2, np):
    """Blurred noise and a small homography of it, 640 x 480 JPEG (quality 95)."""
    rng = np.random.default_rng(0)
    noise = rng.integers(0, 256, (480, 640), dtype=np.uint8)
    image0 = cv2.normalize(cv2.GaussianBlur(noise, (0, 0), 2.0), None, 0, 255, cv2.NORM_MINMAX)
    H = np.array([[0.99, 0.02, 6.0], [-0.015, 0.995, 4.0], [1e-5, -1e-5, 1.0]])
    image1 = cv2.warpPerspective(image0, H, (640, 480), flags=cv2.INTER_LINEAR,
                                 borderMode=cv2.BORDER_REFLECT)
    paths = [os.path.join(folder, f"{i}.jpg") for i in (0, 1)]
    for path, image in zip(paths, (image0, image1)):
        if not cv2.imwrite(path, image, [cv2.IMWRITE_JPEG_QUALITY, 95]):
            fail(f"cannot write {path}")
    return paths


def summary(ms):
    return {"median_ms": statistics.median(ms), "min_ms": min(ms), "max_ms": max(ms),
            "runs_ms": ms}


def main(argv):
    args = parse_args(argv)
    try:
        import cv2
        import numpy as np
        import torch
    except ImportError as e:
        fail(f"{e}; run with Debian's /usr/bin/python3 (python3-torch, python3-opencv)")
    released.install_stand_ins()
    relpose, superpoint = released.import_released(args.srpose_repo, args.lightglue_repo)
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "FlashAttention is not available" on torch < 2
        extractor, _ = released.offline_superpoint(
            superpoint, max_num_keypoints=args.keypoints, detection_threshold=0.0)
        module = relpose.RelPose(features="superpoint", task="scene", n_layers=args.layers,
                                 num_heads=4)
    extractor.eval()
    module.eval()
    K = torch.tensor([[[500.0, 0, 320], [0, 500, 240], [0, 0, 1]]])

    with tempfile.TemporaryDirectory() as folder:
        paths = write_images(folder, cv2, np)
        image = torch.from_numpy(cv2.imread(paths[0], cv2.IMREAD_GRAYSCALE)).float() / 255
        released.init_superpoint(extractor, image[None, None], torch)
        stages = {"decode": [], "detect": [], "regress": [], "pair": []}
        found = []
        for run in range(args.warmup + args.runs):
            t0 = time.perf_counter()
            images = [torch.from_numpy(cv2.imread(p, cv2.IMREAD_GRAYSCALE)).float()[None, None]
                      / 255 for p in paths]
            t1 = time.perf_counter()
            with torch.no_grad():
                feats = [extractor({"image": im}) for im in images]
                t2 = time.perf_counter()
                module({"image0": {**feats[0], "intrinsics": K},
                        "image1": {**feats[1], "intrinsics": K}})
            t3 = time.perf_counter()
            if run < args.warmup:
                continue
            found.append([int(f["keypoints"].shape[1]) for f in feats])
            for name, (a, b) in (("decode", (t0, t1)), ("detect", (t1, t2)),
                                 ("regress", (t2, t3)), ("pair", (t0, t3))):
                stages[name].append((b - a) * 1e3)
    result = {"what": "released-pair", "keypoints": args.keypoints, "found": found[0],
              "layers": args.layers, "threads": args.threads, "torch": torch.__version__,
              "runs": args.runs, "image": "640x480 jpg"}
    for name, ms in stages.items():
        result[name] = summary(ms)
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"released pipeline, {args.keypoints} keypoints (found {found[0]}), "
          f"{args.layers} layers, {args.threads} threads, torch {torch.__version__}")
    for name, ms in stages.items():
        s = summary(ms)
        print(f"{name:8s} median {s['median_ms']:9.1f} ms  min {s['min_ms']:9.1f}  "
              f"max {s['max_ms']:9.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
