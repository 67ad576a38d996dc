"""srpose: two-view relative pose with SRPose, no matching and no RANSAC.

    import srpose
    est = srpose.PoseEstimator("model.ckpt")          # the detector the checkpoint records
    pose = est.estimate("a.jpg", "b.jpg", K0, K1)    # X1 = pose.R @ X0 + pose.t

numpy in, numpy out (torch tensors are accepted too); every call releases the GIL while it
computes. Bad input raises srpose.Error (a ValueError) with the one line `srpose` prints.
Colour arrays are BGR(A), as OpenCV reads them; K is 3x3 or (fx, fy, cx, cy) in pixels of
the original image; boxes are (x0, y0, x1, y1).
"""
import json
import os

from . import _srpose
from ._srpose import (  # noqa: F401
    Detector,
    Error,
    Pose,
    PoseEstimator,
    TrainRun,
    build_info,
    detectors,
    draw_epipolar_lines,
    export_features,
    get_threads,
    load_config,
    read_image,
    set_threads,
    train,
    write_image,
)

__version__ = build_info()["srpose_version"]
__all__ = [
    "Detector", "Error", "EvalTable", "Pose", "PoseEstimator", "TrainRun", "build_info",
    "detect", "detectors", "draw_epipolar_lines", "evaluate", "export_features", "get_threads",
    "load_config", "read_image", "set_threads", "train", "write_image",
]


def detect(image, detector="superpoint", checkpoint=None, **options):
    """Features of one image: dict of keypoints [N, 2], scores [N], descriptors [N, D] and
    image_size (w, h), as `srpose detect` writes them. `options` are `detector.*` keys."""
    return Detector(detector, checkpoint, **options).detect(image)


class EvalTable:
    """What evaluate() wrote: the paper's table (markdown), summary.json (summary), one
    row per method (rows), the pictures and the folder (out_dir)."""

    def __init__(self, report):
        self.markdown = report["markdown"]
        self.rows = report["rows"]
        self.pictures = report["pictures"]
        self.out_dir = report["out_dir"]
        with open(os.path.join(self.out_dir, "summary.json")) as f:
            self.summary = json.load(f)

    def __repr__(self):
        return self.markdown


def evaluate(config=None, checkpoint=None, methods=None, split=None, limit=None,
             out="runs/eval", set=None, device=None, precision=None, threads=None,
             progress=True, submission=None, qualitative=None, warmup=None):
    """`srpose eval` as a call: methods (a list or "a,b"), split, limit, qualitative and
    warmup set the config's eval keys as the CLI's flags do. Returns an EvalTable."""
    if isinstance(methods, (list, tuple)):
        methods = ",".join(methods)
    keys = {"methods": methods, "split": split, "limit": limit, "qualitative": qualitative,
            "warmup": warmup}
    report = _srpose._evaluate(
        None if config is None else os.fspath(config),
        "" if checkpoint is None else os.fspath(checkpoint),
        {k: v for k, v in keys.items() if v is not None}, set,
        os.fspath(out), device or "", precision, threads or 0, progress,
        submission or "")
    return EvalTable(report)
