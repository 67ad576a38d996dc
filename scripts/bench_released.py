#!/usr/bin/python3
"""Time the released Python pipeline on one 640x480 pair: the baseline of docs/PERFORMANCE.md.

Usage: /usr/bin/python3 scripts/bench_released.py --srpose-repo PATH --lightglue-repo PATH
           [--keypoints 1024] [--layers 6] [--runs 5] [--warmup 1] [--threads 2] [--json]
       /usr/bin/python3 scripts/bench_released.py --what train-step --srpose-repo PATH
           [--batch 8] [--keypoints 1024] [--layers 6] [--precision fp32|bf16] [--lr 1e-4]
           [--runs 3] [--warmup 1] [--threads 2] [--json]

--what pair (the default): what is timed is the released PL_RelPose.predict_one_data
without its data loader: two JPEG files decoded (cv2.imread, as LightGlue's load_image),
LightGlue's SuperPoint (max_num_keypoints = --keypoints, detection_threshold 0, as
PL_RelPose builds it) on each image, then the released RelPose (features superpoint, scene
task, --layers layers, 4 heads) on the two keypoint sets, all in float32 under
torch.no_grad. The weights are seeded random ones of the released shapes (no download): the
time of a dense network does not depend on its values, and the detection threshold 0 keeps
exactly --keypoints keypoints per image.
The images are blurred noise and a small homography of it, as `srpose bench --what pair`
uses. The released code is imported as scripts/make_reference_fixtures.py does it (neither
checkout is installed or modified).

Prints one line per stage (median / min / max ms over --runs, after --warmup untimed runs),
or one JSON object with --json. Runs on Debian's python3 with python3-torch and
python3-opencv.

--what train-step: the released training step, as scripts/released_train.py runs it (its
import_released_training and shared_forward_step: the loss lines of PL_RelPose, checked
against the checkout's model/pl_trainer.py): the released RelPose (features superpoint,
256-d descriptors, scene task, --layers layers, 4 heads, seeded random weights) in train()
mode on a batch of --batch pairs of --keypoints random keypoints a view (pixels of a 640x480
view, unit-norm random descriptors, a plausible K a view, random ground-truth rotations and
translations), loss = loss_r + loss_ta + loss_t + loss_tn, then zero_grad(set_to_none=True),
backward and one step of AdamW(module.parameters(), --lr), made once before the runs.
--precision bf16 is released_train.py's --bf16, the release's "bf16-mixed": CPU bf16
autocast around training_step (forward and loss; backward and the optimizer step outside,
as Lightning does it), which the released RelPose.forward turns off for itself, so the
model computes in float32 and only the loss lines autocast. Prints the step's median / min
/ max ms over --runs (default 3 here) after --warmup, pairs/s (batch / median seconds) and
the process's peak RSS, or one JSON object with --json. --lightglue-repo is not needed.
--device cuda runs it on the GPU (autocast on "cuda" for bf16, a synchronize before each
clock reading) and adds the CUDA caching allocator's peak (gpu_peak_mb).
"""
import json
import os
import resource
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
    p.add_argument("--what", choices=("pair", "train-step"), default="pair",
                   help="the pair pipeline (default) or the training step")
    p.add_argument("--srpose-repo", required=True, help="checkout of frickyinn/SRPose")
    p.add_argument("--lightglue-repo", help="checkout of cvg/LightGlue (--what pair)")
    p.add_argument("--keypoints", type=int, default=1024, help="keypoints per image (1024)")
    p.add_argument("--layers", type=int, default=6, help="RelPose layers (6, the paper's)")
    p.add_argument("--batch", type=int, help="train-step: pairs per step (8)")
    p.add_argument("--precision", choices=("fp32", "bf16"),
                   help="train-step: fp32 (default) or bf16 (the released bf16-mixed)")
    p.add_argument("--lr", type=float,
                   help="train-step: AdamW's lr (1e-4, configs/scannet.yaml's)")
    p.add_argument("--runs", type=int, help="timed runs (pair: 5, train-step: 3)")
    p.add_argument("--warmup", type=int, default=1, help="untimed runs first (1)")
    p.add_argument("--threads", type=int, default=2, help="torch threads (2)")
    p.add_argument("--device", default="cpu",
                   help="train-step: cpu (default) or cuda[:N] (bf16: CUDA autocast)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    a = p.parse_args(argv)
    train_only = {"batch": 8, "precision": "fp32", "lr": 1e-4}
    if a.what == "pair":
        if a.lightglue_repo is None:
            p.error("the following arguments are required: --lightglue-repo")
        for name in train_only:
            if getattr(a, name) is not None:
                p.error(f"argument --{name}: is for --what train-step")
    for name, default in train_only.items():
        if getattr(a, name) is None:
            setattr(a, name, default)
    if a.runs is None:
        a.runs = 5 if a.what == "pair" else 3
    for name in ("keypoints", "layers", "runs", "threads", "batch"):
        if getattr(a, name) < 1:
            p.error(f"argument --{name}: must be >= 1, got {getattr(a, name)}")
    if a.device != "cpu" and (a.what != "train-step" or not a.device.startswith("cuda")):
        p.error(f"argument --device: cpu, or cuda[:N] for --what train-step (got {a.device})")
    if a.warmup < 0:
        p.error(f"argument --warmup: must be >= 0, got {a.warmup}")
    if not a.lr > 0:
        p.error(f"argument --lr: must be > 0, got {a.lr}")
    checks = [("--srpose-repo", a.srpose_repo, "model/relpose.py")]
    if a.what == "train-step":
        checks += [("--srpose-repo", a.srpose_repo, f)
                   for f in ("model/pl_trainer.py", "utils/metrics.py", "utils/transform.py")]
    if a.lightglue_repo is not None:
        checks.append(("--lightglue-repo", a.lightglue_repo, "lightglue/superpoint.py"))
    for flag, repo, path in checks:
        if not os.path.isfile(os.path.join(repo, path)):
            fail(f"{flag} {repo}: has no {path}: not a checkout of the released code")
    a.srpose_repo = os.path.abspath(a.srpose_repo)
    if a.lightglue_repo is not None:
        a.lightglue_repo = os.path.abspath(a.lightglue_repo)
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


def peak_rss_mb():
    """The process's peak resident set so far, MB (ru_maxrss is in KiB on Linux)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def train_batch(args, np, torch):
    """--batch pairs of --keypoints keypoints a view, as released_train.py's batches() gives
    them (rotation and translation beside the features), seeded."""
    rng = np.random.default_rng(0)
    b, n = args.batch, args.keypoints
    size = np.array([released.IMAGE_W - 1, released.IMAGE_H - 1])
    view = lambda: {"keypoints": rng.uniform(0, 1, (b, n, 2)) * size,
                    "descriptors": released.unit(rng.standard_normal((b, n, 256)), np),
                    "intrinsics": np.stack([released.random_intrinsics(rng, np)
                                            for _ in range(b)])}
    v0, v1 = view(), view()
    rotation = np.stack([released.axis_angle(released.unit(rng.standard_normal(3), np),
                                             rng.uniform(0, np.pi), np) for _ in range(b)])
    translation = (released.unit(rng.standard_normal((b, 3)), np)
                   * rng.uniform(0.2, 1.0, (b, 1)))
    arrays = {f"{k}{i}": v[k] for i, v in enumerate((v0, v1)) for k in v}
    arrays.update(rotation=rotation, translation=translation)
    return {k: torch.from_numpy(np.ascontiguousarray(v, dtype=np.float32))
            for k, v in arrays.items()}


PRECISION_NOTE = ("bf16-mixed as released: bf16 autocast around forward + loss; the released "
                  "RelPose.forward turns it off, so the model computes in float32 and only "
                  "the loss lines autocast")


def train_step(args):
    """--what train-step: the released training step (scripts/released_train.py's)."""
    try:
        import numpy as np
        import torch
    except ImportError as e:
        fail(f"{e}; run with Debian's /usr/bin/python3 (python3-torch, python3-numpy)")
    import warnings

    import released_train

    released_train.PROG = PROG  # its one-line errors name this script
    warnings.filterwarnings("ignore", message="FlashAttention is not available")
    # RelPose.forward enters torch.autocast(device_type="cuda", enabled=False): on a
    # CPU-only build that warns on every call.
    warnings.filterwarnings("ignore", message="User provided device_type of 'cuda'")
    torch.set_num_threads(args.threads)
    released_train.check_released_recipe(args.srpose_repo)
    relpose, metrics = released_train.import_released_training(args.srpose_repo)
    torch.manual_seed(0)
    module = relpose.RelPose(features="superpoint", task="scene", n_layers=args.layers,
                             num_heads=4)
    module.train()
    criterion = torch.nn.HuberLoss()
    device = torch.device(args.device)
    module.to(device)
    optimizer = torch.optim.AdamW(module.parameters(), lr=args.lr)
    batch = {k: v.to(device) for k, v in train_batch(args, np, torch).items()}
    bf16 = args.precision == "bf16"
    cuda = device.type == "cuda"
    sync = torch.cuda.synchronize if cuda else (lambda: None)
    ms, losses = [], []
    parts = {"forward_loss": [], "zero_grad": [], "backward": [], "optimizer": []}
    for run in range(args.warmup + args.runs):
        sync()
        marks = [time.perf_counter()]
        with released_train.precision(bf16, device.type):
            terms, _ = released_train.shared_forward_step(module, criterion, metrics, batch,
                                                          "scene")
        marks.append(time.perf_counter())
        optimizer.zero_grad(set_to_none=True)
        marks.append(time.perf_counter())
        terms[0].backward()
        marks.append(time.perf_counter())
        optimizer.step()
        sync()
        marks.append(time.perf_counter())
        if run >= args.warmup:
            ms.append((marks[-1] - marks[0]) * 1e3)
            losses.append(float(terms[0]))
            # On the CPU the parts are timed without syncs (CUDA's would be launch times).
            for i, name in enumerate(parts):
                parts[name].append((marks[i + 1] - marks[i]) * 1e3)
    s = summary(ms)
    result = {"what": "released-train-step", "keypoints": args.keypoints, "batch": args.batch,
              "layers": args.layers, "heads": 4, "features": "superpoint", "task": "scene",
              "threads": args.threads, "torch": torch.__version__, "precision": args.precision,
              "lr": args.lr, "runs": args.runs, "warmup": args.warmup, **s,
              "pairs_per_s": args.batch / (s["median_ms"] / 1e3), "peak_rss_mb": peak_rss_mb(),
              "loss": losses, "device": args.device}
    if not cuda:
        result["phases_ms"] = {name: summary(v)["median_ms"] for name, v in parts.items()}
    if cuda:
        result["gpu_peak_mb"] = round(torch.cuda.max_memory_allocated(device) / 2**20)
        result["gpu"] = torch.cuda.get_device_name(device)
    if bf16:
        result["precision_note"] = PRECISION_NOTE
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"released train step, batch {args.batch} x {args.keypoints} keypoints, "
          f"{args.layers} layers, {args.precision}, {args.threads} threads, "
          f"torch {torch.__version__}")
    if bf16:
        print(f"({PRECISION_NOTE})")
    print(f"step     median {s['median_ms']:9.1f} ms  min {s['min_ms']:9.1f}  "
          f"max {s['max_ms']:9.1f}")
    print(f"pairs/s  {result['pairs_per_s']:.3f}; peak RSS {result['peak_rss_mb']:.0f} MB")
    return 0


def main(argv):
    args = parse_args(argv)
    if args.what == "train-step":
        return train_step(args)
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
