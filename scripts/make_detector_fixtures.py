#!/usr/bin/python3
"""Make DISK / ALIKED parity fixtures with the released Python implementations.

Usage:
  make_detector_fixtures.py colour-image GRAY.png OUT.png
  make_detector_fixtures.py random-weights MODEL SEED IMAGE.png OUT.pth
  make_detector_fixtures.py case MODEL WEIGHTS.pth IMAGE.png SIZE N OUT.npz

MODEL: disk, aliked-t16, aliked-n16, aliked-n16rot, aliked-n32. WEIGHTS: a published-format
file or its srpose conversion (tests/data/detectors/*.ckpt). SIZE: WxH (cv2.resize
INTER_AREA of the uint8 RGB image) or none. N: max_num_keypoints (detection_threshold 0.0,
as SRPose builds its extractors).

Needs a LightGlue checkout (commit 1fd587b6f5) named by $LIGHTGLUE_DIR, kornia 0.7.1
importable (e.g. a venv with --system-site-packages and `pip install kornia==0.7.1
packaging --no-deps`), Debian's python3-torch, python3-torchvision and python3-opencv.
LightGlue's own __init__ needs a newer torch, so its modules are loaded without it.

`case` runs Extractor.extract(image, resize=None) (and forward for the raw ALIKED pixels)
and writes: image uint8 [H,W,3] RGB; keypoints [N,2]; scores [N]; descriptors [N,D];
keypoints_forward [N,2] and nms_index [N] (ALIKED); config (JSON bytes) with the robustness
figures: the relative score gap at rank N and whether float64 gives the same keypoint set.
`colour-image` makes a colour test image from a gray one (R = image, G = mirrored left-right,
B = mirrored top-bottom), so that a port that swaps red and blue fails. `random-weights`
writes deterministic random weights in the published format: the default initialisation
after torch.manual_seed(SEED), then BatchNorm affine U(0.5, 1.5) / N(0, 0.2) with running
statistics from one train-mode pass on IMAGE, deformable offsets x2, SDDH agg_weights
centred per output channel and its offsets x16, the last score conv x32 (ALIKED only).
"""
import importlib
import json
import os
import sys
import types

import numpy as np


def lightglue(module):
    root = os.environ.get("LIGHTGLUE_DIR")
    if not root or not os.path.isdir(os.path.join(root, "lightglue")):
        sys.exit("make_detector_fixtures: set LIGHTGLUE_DIR to a LightGlue checkout")
    if "lightglue" not in sys.modules:
        package = types.ModuleType("lightglue")
        package.__path__ = [os.path.join(root, "lightglue")]
        sys.modules["lightglue"] = package
    return importlib.import_module(f"lightglue.{module}")


def read_rgb(path, size):
    import cv2

    rgb = cv2.imread(path, cv2.IMREAD_COLOR)[..., ::-1]
    if size != "none":
        w, h = (int(v) for v in size.split("x"))
        rgb = cv2.resize(np.ascontiguousarray(rgb), (w, h), interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(rgb)


def build(model, state, n):
    """The released extractor with `state` loaded the way its constructor loads a download."""
    import torch

    original = torch.hub.load_state_dict_from_url
    torch.hub.load_state_dict_from_url = lambda *a, **k: state
    try:
        if model == "disk":
            return lightglue("disk").DISK(max_num_keypoints=n, detection_threshold=0.0).eval()
        return lightglue("aliked").ALIKED(model_name=model, max_num_keypoints=n,
                                          detection_threshold=0.0).eval()
    finally:
        torch.hub.load_state_dict_from_url = original


def colour_image(src, dst):
    import cv2

    gray = cv2.imread(src, cv2.IMREAD_GRAYSCALE)
    bgr = np.stack([gray[::-1, :], gray[:, ::-1], gray], axis=2)  # B, G, R
    cv2.imwrite(dst, np.ascontiguousarray(bgr))
    print(f"wrote {dst}")


def random_weights(model, seed, image_path, dst):
    import torch

    torch.manual_seed(seed)
    keep = torch.nn.Module.load_state_dict, torch.hub.load_state_dict_from_url
    torch.nn.Module.load_state_dict = lambda self, *a, **k: None  # the constructor's download
    torch.hub.load_state_dict_from_url = lambda *a, **k: None
    try:
        net = lightglue("aliked").ALIKED(model_name=model)
    finally:
        torch.nn.Module.load_state_dict, torch.hub.load_state_dict_from_url = keep
    g = torch.Generator().manual_seed(seed + 1)
    with torch.no_grad():
        for m in net.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.weight.copy_(torch.rand(m.weight.shape, generator=g) + 0.5)
                m.bias.copy_(torch.randn(m.bias.shape, generator=g) * 0.2)
                m.momentum = None  # one pass = that pass's statistics
        for name in ("block3", "block4"):
            for conv in (getattr(net, name).conv1, getattr(net, name).conv2):
                conv.offset_conv.weight.mul_(2.0)
                conv.offset_conv.bias.mul_(2.0)
        agg = net.desc_head.agg_weights
        agg.sub_(agg.mean(dim=(0, 1), keepdim=True))
        net.desc_head.offset_conv[2].weight.mul_(16.0)
        net.desc_head.offset_conv[2].bias.mul_(16.0)
        net.score_head[6].weight.mul_(32.0)
        utils = lightglue("utils")
        net.train()
        net.extract_dense_map(utils.numpy_image_to_torch(read_rgb(image_path, "none"))[None])
        for m in net.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                std = m.running_var.sqrt()
                m.running_mean.add_(torch.randn(std.shape, generator=g) * 0.2 * std)
                m.running_var.mul_(torch.rand(std.shape, generator=g) * 1.5 + 0.5)
                m.num_batches_tracked.fill_(1)
    torch.save(net.state_dict(), dst)
    print(f"wrote {dst}")


def nms_indices(extractor, image, n):
    """Flat y W + x of ALIKED's integer maxima, as DKD picks them (threshold 0)."""
    import torch

    aliked = lightglue("aliked")
    _, score_map = extractor.extract_dense_map(image[None])
    nms = aliked.simple_nms(score_map, extractor.dkd.radius)
    r = extractor.dkd.radius
    nms[:, :, :r, :] = nms[:, :, :, :r] = 0
    nms[:, :, -r:, :] = nms[:, :, :, -r:] = 0
    flat = nms.reshape(-1)
    values, index = torch.topk(flat, min(n, flat.numel()))
    following = torch.topk(flat, min(n + 1, flat.numel())).values[-1]
    return index, float(values[-1] - following) / float(score_map.abs().max())


def disk_gap(extractor, image, n):
    """Relative gap between the n-th and (n+1)-th DISK candidate logits (kornia's rule)."""
    import torch
    import torch.nn.functional as F

    x = F.pad(image[None], (0, -image.shape[2] % 16, 0, -image.shape[1] % 16))
    heat, _ = extractor.model.heatmap_and_dense_descriptors(x)
    heat = heat[0, 0, : image.shape[1], : image.shape[2]]
    _, ixs = F.max_pool2d(heat[None], 5, stride=1, padding=2, return_indices=True)
    keep = (ixs[0] == torch.arange(heat.numel()).view(heat.shape)) & (heat > 0)
    logp = heat[keep].sort(descending=True).values
    if logp.numel() <= n:
        return None, int(logp.numel())
    return float(logp[n - 1] - logp[n]) / float(heat.abs().max()), int(logp.numel())


def key_set(out, model):
    k = out["keypoints"][0]
    return set(map(tuple, k.round().long().tolist())) if model == "disk" else k


def case(model, weights, image_path, size, n, dst):
    import torch

    utils = lightglue("utils")
    state = torch.load(weights, map_location="cpu")
    if state.get("format") == "srpose":  # a converted file: back to the published layout
        state = {"extractor": state["extractor"]} if model == "disk" else state["extractor"]
    extractor = build(model, state, n)
    rgb = read_rgb(image_path, size)
    image = utils.numpy_image_to_torch(rgb)
    config = {"image": os.path.basename(image_path), "size": size, "width": rgb.shape[1],
              "height": rgb.shape[0], "model": model, "weights": os.path.basename(weights),
              "max_num_keypoints": n, "detection_threshold": 0.0, "torch": torch.__version__,
              "call": "Extractor.extract(image[3,H,W], resize=None), no_grad, eval mode"}
    arrays = {"image": rgb}
    with torch.no_grad():
        out = extractor.extract(image, resize=None)
        if model == "disk":
            config["rel_gap_at_n"], config["n_candidates"] = disk_gap(extractor, image, n)
        else:
            arrays["keypoints_forward"] = extractor({"image": image[None]})["keypoints"][0].numpy()
            index, config["rel_gap_at_n"] = nms_indices(extractor, image, n)
            arrays["nms_index"] = index.numpy()
        out64 = build(model, state, n).double().extract(image.double(), resize=None)
    a, b = key_set(out, model), key_set(out64, model)
    config["f64_same_set"] = (a == b) if model == "disk" else bool(
        a.shape == b.shape and torch.cdist(a.double(), b).min(1).values.max() < 1e-3)
    arrays["keypoints"] = out["keypoints"][0].numpy()
    arrays["scores"] = out["keypoint_scores"][0].numpy()
    arrays["descriptors"] = out["descriptors"][0].numpy()
    config["n_keypoints"] = int(arrays["keypoints"].shape[0])
    arrays["config"] = np.frombuffer(json.dumps(config).encode(), dtype=np.uint8)
    np.savez(dst, **arrays)
    print(f"wrote {dst}: {json.dumps(config)}")


def main(argv):
    if len(argv) >= 2 and argv[1] == "colour-image" and len(argv) == 4:
        return colour_image(argv[2], argv[3])
    if len(argv) >= 2 and argv[1] == "random-weights" and len(argv) == 6:
        return random_weights(argv[2], int(argv[3]), argv[4], argv[5])
    if len(argv) >= 2 and argv[1] == "case" and len(argv) == 8:
        return case(argv[2], argv[3], argv[4], argv[5], int(argv[6]), argv[7])
    print(__doc__.strip().splitlines()[2], file=sys.stderr)
    sys.exit(2)


if __name__ == "__main__":
    main(sys.argv)
