#!/usr/bin/env python3
"""srpose from Python: the pose of two images, their epipolar lines, and an evaluation of
a few feature pairs exported from the built-in synthetic renderer.

    python3 examples/python/estimate_and_evaluate.py CHECKPOINT IMAGE0 IMAGE1 fx,fy,cx,cy
        [--out runs/python_example] [--pairs 4]

Both images share the intrinsics given (pixels of the original images). The evaluation
exports --pairs synthetic test pairs with the detector the checkpoint records (its weights
from the checkpoint) and scores the checkpoint on them; with a model trained on other
data the numbers are only a demonstration.
"""
import argparse
import os
import sys

import srpose


def parse_args():
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("checkpoint")
    p.add_argument("image0")
    p.add_argument("image1")
    p.add_argument("K", help="fx,fy,cx,cy")
    p.add_argument("--out", default="runs/python_example")
    p.add_argument("--pairs", type=int, default=4)
    a = p.parse_args()
    try:
        a.K = [float(v) for v in a.K.split(",")]
    except ValueError:
        p.error(f"K {a.K}: expected fx,fy,cx,cy")
    return a


def main():
    a = parse_args()
    os.makedirs(a.out, exist_ok=True)
    est = srpose.PoseEstimator(a.checkpoint)
    pose = est.estimate(a.image0, a.image1, a.K, a.K)
    if not pose.valid:
        sys.exit(f"no pose: {pose.reason}")
    print("R =", pose.R.round(6).tolist(), "\nt =", pose.t.round(6).tolist())
    print(f"keypoints {pose.num_keypoints0} / {pose.num_keypoints1}, timings {pose.timings}")
    picture = srpose.draw_epipolar_lines(a.image0, a.image1, a.K, a.K, pose)
    srpose.write_image(os.path.join(a.out, "epipolar.png"), picture)

    # Feature pairs (data.name features), detected once by the checkpoint's own detector.
    detector = {f"detector.{k}": v for k, v in est.detector.items() if k != "device"}
    detector["detector.weights"] = a.checkpoint
    pairs = {"data.name": "synthetic", "data.synthetic.test_pairs": a.pairs,
             "cache_dir": os.path.join(a.out, "cache")}
    features = os.path.join(a.out, "features")
    srpose.export_features(None, features, split="test", set={**pairs, **detector})
    table = srpose.evaluate(None, checkpoint=a.checkpoint, methods=["srpose"],
                            set={"data.name": "features", "data.root": features},
                            out=os.path.join(a.out, "eval"))
    print(table.markdown)
    print(f"wrote {a.out}/epipolar.png and {a.out}/eval")


if __name__ == "__main__":
    try:
        main()
    except srpose.Error as e:
        sys.exit(f"error: {e}")
