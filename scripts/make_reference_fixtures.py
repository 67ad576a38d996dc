#!/usr/bin/python3
"""Regenerate the parity fixtures of tests/data/ from the released Python implementation.

Usage: /usr/bin/python3 scripts/make_reference_fixtures.py --srpose-repo PATH
           --lightglue-repo PATH --out DIR [--seed N] [--image PNG] [--force]

--srpose-repo is a checkout of frickyinn/SRPose (model/relpose.py), --lightglue-repo one of
cvg/LightGlue (lightglue/superpoint.py). Neither is installed: both go on sys.path, and only
what the forward passes do not need and this Python lacks is replaced by a stand-in module
(here kornia, and lightning's AttributeDict for the checkpoint); SRPose's model/__init__.py
(lightning, all LightGlue extractors) and utils/__init__.py (sklearn, scipy, albumentations)
and LightGlue's __init__.py are not run: only model/relpose.py, utils/transform.py,
lightglue/utils.py and lightglue/superpoint.py are imported. The released code is not
modified, and SuperPoint's pretrained download is skipped (its weights are seeded random).

Writes into DIR (created; existing files are kept unless --force):
  parity_small.ckpt          a released-format Lightning checkpoint, seeded random weights
                             (RelPose 2 layers / 4 heads / superpoint / scene + SuperPoint)
  parity_small_io.npz        RelPose inputs and the released forward's (R, t), float32
  superpoint_small_io.npz    the released SuperPoint's output on --image (top-k 512, thr 0)
  superpoint_small_input.png a copy of --image (the tests read it next to the npz)
tests/data/README.md describes each file. Runs on Debian's python3 with python3-torch 1.13.
"""
import argparse
import importlib
import importlib.util
import os
import shutil
import sys
import tempfile
import types

PROG = "make_reference_fixtures"
N_LAYERS, NUM_HEADS, FEATURES, TASK = 2, 4, "superpoint", "scene"
MAX_KEYPOINTS = 512
# hyper_parameters as PL_RelPose.save_hyperparameters() stores them (the paper's recipe:
# num_keypoints 1024 is the training detector's top-k; the SuperPoint fixture uses 512).
HPARAMS = {"task": TASK, "lr": 1e-4, "epochs": 500, "pct_start": 0.3, "num_keypoints": 1024,
           "n_layers": N_LAYERS, "num_heads": NUM_HEADS, "features": FEATURES}
# parity_small_io.npz: a 640 x 480 image pair, 300 and 260 keypoints.
IMAGE_W, IMAGE_H, N0, N1 = 640, 480, 300, 260
OUTPUTS = ("parity_small.ckpt", "parity_small_io.npz", "superpoint_small_io.npz",
           "superpoint_small_input.png")


def fail(message, prog=PROG):
    print(f"{prog}: error: {message}", file=sys.stderr)
    sys.exit(1)


class OneLineParser(argparse.ArgumentParser):
    """Usage errors as one line naming the script (its `prog`), exit status 2."""

    def error(self, message):
        print(f"{self.prog}: error: {message} (see --help)", file=sys.stderr)
        sys.exit(2)


def parse_args(argv):
    here = os.path.dirname(os.path.abspath(__file__))
    p = OneLineParser(prog=PROG, description=__doc__.strip().splitlines()[0])
    p.add_argument("--srpose-repo", required=True, help="checkout of frickyinn/SRPose")
    p.add_argument("--lightglue-repo", required=True, help="checkout of cvg/LightGlue")
    p.add_argument("--out", required=True, help="output folder (created)")
    p.add_argument("--seed", type=int, default=0, help="seed of weights and inputs (default 0)")
    p.add_argument("--image", default=os.path.join(os.path.dirname(here), "tests", "data",
                                                    "superpoint_small_input.png"),
                   help="8-bit gray PNG for the SuperPoint fixture "
                        "(default tests/data/superpoint_small_input.png)")
    p.add_argument("--force", action="store_true", help="overwrite existing files in --out")
    a = p.parse_args(argv)
    if a.seed < 0 or a.seed >= 2**63:
        p.error(f"argument --seed: {a.seed} is not in [0, 2^63)")
    for flag, repo, files in (("--srpose-repo", a.srpose_repo,
                               ("model/relpose.py", "utils/transform.py")),
                              ("--lightglue-repo", a.lightglue_repo,
                               ("lightglue/superpoint.py", "lightglue/utils.py"))):
        if not os.path.isdir(repo):
            fail(f"{flag} {repo}: no such folder")
        for f in files:
            if not os.path.isfile(os.path.join(repo, f)):
                fail(f"{flag} {repo}: has no {f}: not a checkout of the released code")
    if not os.path.isfile(a.image):
        fail(f"--image {a.image}: no such file")
    if os.path.exists(a.out) and not os.path.isdir(a.out):
        fail(f"--out {a.out}: exists and is not a folder")
    a.srpose_repo, a.lightglue_repo = (os.path.abspath(a.srpose_repo),
                                       os.path.abspath(a.lightglue_repo))
    return a


# ---------------------------------------------------------------------------------------------
# Importing the released code without installing it.

def _missing(name):
    try:
        return importlib.util.find_spec(name) is None
    except (ImportError, ValueError):
        return True


def _not_needed(what):
    def f(*args, **kwargs):
        raise RuntimeError(f"{PROG}: stand-in {what} called; the fixtures never need it")
    return f


def install_stand_ins():
    """Stand-ins for modules the released files import but the forward passes never use."""
    stubbed = []
    if _missing("kornia"):  # lightglue/utils.py (resize), superpoint.py (RGB input only)
        kornia = types.ModuleType("kornia")
        color = types.ModuleType("kornia.color")
        color.rgb_to_grayscale = _not_needed("kornia.color.rgb_to_grayscale")
        color.grayscale_to_rgb = _not_needed("kornia.color.grayscale_to_rgb")
        geometry = types.ModuleType("kornia.geometry")
        transform = types.ModuleType("kornia.geometry.transform")
        transform.resize = _not_needed("kornia.geometry.transform.resize")
        kornia.color, kornia.geometry, geometry.transform = color, geometry, transform
        for m in (kornia, color, geometry, transform):
            sys.modules[m.__name__] = m
        stubbed.append("kornia")
    if _missing("cv2"):  # lightglue/utils.py: read_image only
        cv2 = types.ModuleType("cv2")
        cv2.__getattr__ = lambda name: _not_needed(f"cv2.{name}")
        sys.modules["cv2"] = cv2
        stubbed.append("cv2")
    return stubbed


def _package(name, path):
    """Registers `name` as a package over `path` without running its __init__.py."""
    pkg = types.ModuleType(name)
    pkg.__path__ = [path]
    pkg.__package__ = name
    sys.modules[name] = pkg
    return pkg


def import_released(srpose_repo, lightglue_repo):
    for name in ("model", "utils", "lightglue"):
        if name in sys.modules:
            del sys.modules[name]
    sys.path[:0] = [srpose_repo, lightglue_repo]
    # SRPose: model/relpose.py does `from utils import rotation_matrix_from_ortho6d`; the
    # function lives in utils/transform.py (torch + numpy), re-exported by utils/__init__.py.
    utils = _package("utils", os.path.join(srpose_repo, "utils"))
    transform = importlib.import_module("utils.transform")
    utils.transform = transform
    utils.rotation_matrix_from_ortho6d = transform.rotation_matrix_from_ortho6d
    _package("model", os.path.join(srpose_repo, "model"))
    relpose = importlib.import_module("model.relpose")  # flash_attn: optional there
    # LightGlue: lightglue/superpoint.py and its .utils, not the other extractors.
    _package("lightglue", os.path.join(lightglue_repo, "lightglue"))
    superpoint = importlib.import_module("lightglue.superpoint")
    for mod, repo in ((relpose, srpose_repo), (superpoint, lightglue_repo)):
        if not os.path.abspath(mod.__file__).startswith(repo + os.sep):
            fail(f"imported {mod.__name__} from {mod.__file__}, not from {repo}")
    return relpose, superpoint


def offline_superpoint(superpoint_module, **conf):
    """The released SuperPoint, built without the pretrained download of its __init__."""
    import torch

    skip = object()
    cls = superpoint_module.SuperPoint

    class OfflineSuperPoint(cls):
        def load_state_dict(self, state_dict, strict=True):
            if state_dict is skip:  # the download in SuperPoint.__init__
                return None
            return super().load_state_dict(state_dict, strict)

    urls = []

    def no_download(url, *args, **kwargs):
        urls.append(url)
        return skip

    saved = torch.hub.load_state_dict_from_url
    torch.hub.load_state_dict_from_url = no_download
    try:
        net = OfflineSuperPoint(**conf)
    finally:
        torch.hub.load_state_dict_from_url = saved
    return net, urls


def attribute_dict_class():
    """lightning.fabric.utilities.data.AttributeDict, or a stand-in with that class path."""
    name = "lightning.fabric.utilities.data"
    if not _missing("lightning"):
        try:
            return importlib.import_module(name).AttributeDict
        except (ImportError, AttributeError):
            pass
    data = types.ModuleType(name)

    class AttributeDict(dict):  # lightning's: a dict whose keys are also attributes
        def __getattr__(self, key):
            try:
                return self[key]
            except KeyError as e:
                raise AttributeError(f"AttributeDict has no attribute '{key}'") from e

        def __setattr__(self, key, value):
            self[key] = value

        def __delattr__(self, key):
            del self[key]

    AttributeDict.__module__, AttributeDict.__qualname__ = name, "AttributeDict"
    data.AttributeDict = AttributeDict
    for parent in ("lightning", "lightning.fabric", "lightning.fabric.utilities"):
        sys.modules.setdefault(parent, types.ModuleType(parent))
    sys.modules[name] = data
    return AttributeDict


# ---------------------------------------------------------------------------------------------
# Weights and inputs.

def init_superpoint(net, image, torch):
    """Seeded random SuperPoint weights whose detection is robust to float rounding.

    PyTorch's default conv init shrinks the signal about 6x per ReLU layer, so after ten
    layers the maps are mostly the biases' constant pattern: scores barely vary (1e-4 apart),
    the keypoints sit at one offset in every 8 x 8 cell, the descriptors are all alike.
    Instead: He-normal weights (the signal kept through the ReLUs), small random biases, and
    both heads normalised on this image, per output channel, to zero mean (plus a small
    random offset) and unit standard deviation. Then the scores are content-driven:
    keypoints at all cell offsets, scores spread over about (0.07, 0.4), so NMS maxima and
    the top-k cut are decided by margins far above float32 rounding (about 2e-6 on the
    scores; larger logits would spread the scores more but round worse), and the
    descriptors differ from point to point."""
    convs = [m for m in net.modules() if isinstance(m, torch.nn.Conv2d)]
    with torch.no_grad():
        for m in convs:
            torch.nn.init.kaiming_normal_(m.weight, mode="fan_in", nonlinearity="relu")
            m.bias.normal_(0.0, 0.02)
        x = _encode(net, image)
        for head, pre, target in ((net.convPb, net.convPa, 1.0), (net.convDb, net.convDa, 1.0)):
            out = torch.nn.functional.conv2d(net.relu(pre(x)), head.weight)
            gain = target / out.std((0, 2, 3))
            head.weight.mul_(gain.view(-1, 1, 1, 1))
            head.bias.copy_(-out.mean((0, 2, 3)) * gain + 0.1 * target * torch.randn_like(gain))


def _encode(net, image):
    """SuperPoint's encoder (conv1a to conv4b), as in the released forward."""
    x = image
    for name in ("1a", "1b", "pool", "2a", "2b", "pool", "3a", "3b", "pool", "4a", "4b"):
        x = net.pool(x) if name == "pool" else net.relu(getattr(net, "conv" + name)(x))
    return x


def _dense_scores(net, image, torch):
    """SuperPoint's dense score map before NMS (the released forward's first half)."""
    s = torch.nn.functional.softmax(net.convPb(net.relu(net.convPa(_encode(net, image)))), 1)
    s = s[:, :-1]
    b, _, h, w = s.shape
    s = s.permute(0, 2, 3, 1).reshape(b, h, w, 8, 8)
    return s.permute(0, 1, 3, 2, 4).reshape(b, h * 8, w * 8)


def make_pose_inputs(rng, np):
    """Plausible two-view features: 640 x 480 views, K of a 50 to 67 degree field of view,
    about two thirds of view 1's keypoints are view-0 points seen after a small camera
    motion, with noisy copies of their descriptors; all descriptors unit L2 norm; keypoints
    (x, y) pixels inside [0, 639] x [0, 479]."""

    def intrinsics():
        f = rng.uniform(480.0, 700.0)
        return np.array([[f * rng.uniform(0.99, 1.01), 0.0, IMAGE_W / 2 + rng.uniform(-8, 8)],
                         [0.0, f, IMAGE_H / 2 + rng.uniform(-8, 8)],
                         [0.0, 0.0, 1.0]])

    def unit(x):
        return x / np.linalg.norm(x, axis=-1, keepdims=True)

    K0, K1 = intrinsics(), intrinsics()
    kp0 = np.stack([rng.uniform(0, IMAGE_W - 1, N0), rng.uniform(0, IMAGE_H - 1, N0)], -1)
    d0 = unit(rng.standard_normal((N0, 256)))
    # A small motion X1 = R X0 + t (about 8 degrees, 0.3 units) of points 3 to 10 units away.
    axis = unit(rng.standard_normal(3))
    angle = np.deg2rad(rng.uniform(5.0, 10.0))
    A = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    R = np.eye(3) + np.sin(angle) * A + (1 - np.cos(angle)) * A @ A
    t = unit(rng.standard_normal(3)) * 0.3
    X0 = (np.linalg.inv(K0) @ np.c_[kp0, np.ones(N0)].T) * rng.uniform(3.0, 10.0, N0)
    x1 = K1 @ (R @ X0 + t[:, None])
    proj = (x1[:2] / x1[2]).T
    inside = np.flatnonzero((x1[2] > 0) & (proj[:, 0] >= 0) & (proj[:, 0] <= IMAGE_W - 1)
                            & (proj[:, 1] >= 0) & (proj[:, 1] <= IMAGE_H - 1))
    matched = inside[: (2 * N1) // 3]
    n_new = N1 - len(matched)
    kp1 = np.concatenate([proj[matched] + rng.normal(0, 0.7, (len(matched), 2)),
                          np.stack([rng.uniform(0, IMAGE_W - 1, n_new),
                                    rng.uniform(0, IMAGE_H - 1, n_new)], -1)])
    kp1 = np.clip(kp1, 0, [IMAGE_W - 1, IMAGE_H - 1])
    d1 = unit(np.concatenate([unit(d0[matched] + 0.5 * unit(rng.standard_normal(
        (len(matched), 256)))), rng.standard_normal((n_new, 256))]))
    order = rng.permutation(N1)
    f32 = lambda a: np.ascontiguousarray(a, dtype=np.float32)[None]
    return {"keypoints0": f32(kp0), "descriptors0": f32(d0),
            "keypoints1": f32(kp1[order]), "descriptors1": f32(d1[order]),
            "intrinsics0": f32(K0), "intrinsics1": f32(K1)}, len(matched)


# ---------------------------------------------------------------------------------------------

def main(argv):
    args = parse_args(argv)
    try:
        import numpy as np
        import torch
    except ImportError as e:
        fail(f"{e}; run with Debian's /usr/bin/python3 (python3-torch, python3-numpy)")
    try:
        from PIL import Image
    except ImportError:
        Image = None

    existing = [f for f in OUTPUTS if os.path.lexists(os.path.join(args.out, f))]
    if existing and not args.force:
        fail(f"--out {args.out}: already holds {', '.join(existing)} (use --force to overwrite)")

    # The image as the released pipeline feeds it: uint8 -> float / 255, [1, 1, H, W].
    if Image is not None:
        with Image.open(args.image) as im:
            mode, gray = im.mode, np.array(im)
    else:
        import cv2
        gray = cv2.imread(args.image, cv2.IMREAD_UNCHANGED)
        mode = "L" if gray is not None and gray.ndim == 2 and gray.dtype == np.uint8 else "?"
    if mode != "L" or gray.dtype != np.uint8 or gray.ndim != 2:
        fail(f"--image {args.image}: not an 8-bit grayscale image (mode {mode})")

    stubbed = install_stand_ins()
    relpose, superpoint = import_released(args.srpose_repo, args.lightglue_repo)
    torch.set_num_threads(1)  # the same bits on every machine with this torch build
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)

    # The modules, in PL_RelPose's order: extractor, module, s_r, s_t.
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "FlashAttention is not available" on torch < 2
        extractor, urls = offline_superpoint(superpoint, max_num_keypoints=MAX_KEYPOINTS,
                                             detection_threshold=0.0)
        module = relpose.RelPose(features=FEATURES, task=TASK, n_layers=N_LAYERS,
                                 num_heads=NUM_HEADS)
    extractor.eval()
    module.eval()
    image = (torch.from_numpy(gray).float() / 255.0)[None, None]
    init_superpoint(extractor, image, torch)

    # --- superpoint_small_io.npz: as PL_RelPose runs it, self.extractor({'image': image}).
    with torch.no_grad():
        feats = extractor({"image": image})
    kp, sc, desc = (feats["keypoints"][0], feats["keypoint_scores"][0], feats["descriptors"][0])
    if kp.shape[0] != MAX_KEYPOINTS:
        fail(f"seed {args.seed}: SuperPoint kept {kp.shape[0]} keypoints, not {MAX_KEYPOINTS}")
    # Robustness: float rounding must not change which keypoints are kept. The released
    # forward again with another conv algorithm (oneDNN off: as a different build would
    # compute it), and its selection redone on the float64 dense score map (the forward is
    # float32 only) keep the same set; the top-k cut (candidates: every NMS maximum off the
    # border, the threshold being 0) is no near tie.
    saved_mkldnn = torch.backends.mkldnn.enabled
    torch.backends.mkldnn.enabled = False
    try:
        with torch.no_grad():
            other = extractor({"image": image})
    finally:
        torch.backends.mkldnn.enabled = saved_mkldnn
    with torch.no_grad():
        dense = superpoint.simple_nms(_dense_scores(extractor.double(), image.double(), torch),
                                      extractor.conf.nms_radius)
    extractor.float()
    b = extractor.conf.remove_borders
    inner = dense[0, b:-b, b:-b]
    ys, xs = torch.nonzero(inner > extractor.conf.detection_threshold, as_tuple=True)
    cands = inner[ys, xs]
    order = cands.argsort(descending=True).tolist()
    pts64 = [(int(xs[i]) + b, int(ys[i]) + b) for i in order]
    vals64 = cands[order]
    n_cand = len(pts64)
    keys = [tuple(p) for p in kp.int().tolist()]
    other_at = {tuple(p): i for i, p in enumerate(other["keypoints"][0].int().tolist())}
    if set(other_at) != set(keys) or set(pts64[:MAX_KEYPOINTS]) != set(keys):
        fail(f"seed {args.seed}: float rounding changes SuperPoint's keypoint set; "
             "try another --seed")
    by_pos = dict(zip(pts64, vals64.tolist()))
    idx = [other_at[k] for k in keys]
    score_err = max(max(abs(by_pos[k] - v) for k, v in zip(keys, sc.tolist())),
                    float((other["keypoint_scores"][0][idx] - sc).abs().max()))
    desc_err = float((other["descriptors"][0][idx] - desc).abs().max())
    cut = None
    if n_cand > MAX_KEYPOINTS:
        cut = float(vals64[MAX_KEYPOINTS - 1] - vals64[MAX_KEYPOINTS])
    if cut is not None and cut < max(1e-5, 10 * score_err):
        fail(f"seed {args.seed}: the top-{MAX_KEYPOINTS} cut is a near tie ({cut:.2g}, "
             f"rounding {score_err:.2g}); try another --seed")
    _, counts = np.unique(sc.numpy(), return_counts=True)
    ties = int((counts > 1).sum())

    # --- parity_small_io.npz: the released forward in float32, eval, no_grad.
    inputs, n_matched = make_pose_inputs(rng, np)
    t = {k: torch.from_numpy(v) for k, v in inputs.items()}
    data = {"image0": {"keypoints": t["keypoints0"], "descriptors": t["descriptors0"],
                       "intrinsics": t["intrinsics0"]},
            "image1": {"keypoints": t["keypoints1"], "descriptors": t["descriptors1"],
                       "intrinsics": t["intrinsics1"]}}
    with torch.no_grad():
        R, tr = module(data)
        module.double()
        try:
            data64 = {v: {k: x.double() for k, x in d.items()} for v, d in data.items()}
            R64, t64 = module(data64)
        finally:
            module.float()
    pose_err = max(float((R.double() - R64).abs().max()), float((tr.double() - t64).abs().max()))
    if pose_err > 1e-5:
        fail(f"seed {args.seed}: the pose differs by {pose_err:.2g} between float32 and float64 "
             "(ill-conditioned); try another --seed")
    io = dict(inputs)
    io["rotation"] = R.numpy().astype(np.float32)
    io["translation"] = tr.numpy().astype(np.float32)

    # --- parity_small.ckpt: what Lightning 2.2 saves for PL_RelPose (no optimizer steps).
    AttributeDict = attribute_dict_class()
    state_dict = {}
    for prefix, m in (("extractor.", extractor), ("module.", module)):
        for k, v in m.state_dict().items():
            state_dict[prefix + k] = v.detach().clone().contiguous()
    state_dict["s_r"] = torch.zeros(1)
    state_dict["s_t"] = torch.zeros(1)
    n_params = len(list(module.parameters()))  # configure_optimizers: AdamW(self.module...)
    ckpt = {
        "epoch": 3,
        "global_step": 1200,
        "pytorch-lightning_version": "2.2.1",
        "state_dict": state_dict,
        "loops": {},
        "callbacks": {},
        "optimizer_states": [{"state": {}, "param_groups": [
            {"lr": HPARAMS["lr"], "params": list(range(n_params))}]}],
        "lr_schedulers": [],
        "hparams_name": "kwargs",
        "hyper_parameters": AttributeDict(HPARAMS),
    }
    sp_io = {"image": image[0, 0].numpy().astype(np.float32),
             "keypoints": kp.numpy().astype(np.float32),
             "scores": sc.numpy().astype(np.float32),
             "descriptors": desc.numpy().astype(np.float32)}

    # Write into a temporary folder under --out (torch.save names the archive after the
    # file), check what was written, then move each file into place.
    try:
        os.makedirs(args.out, exist_ok=True)
        tmp = tempfile.mkdtemp(prefix=".make_reference_fixtures.", dir=args.out)
    except OSError as e:
        fail(f"--out {args.out}: cannot create ({e.strerror or e})")
    try:
        torch.save(ckpt, os.path.join(tmp, "parity_small.ckpt"))
        np.savez(os.path.join(tmp, "parity_small_io.npz"), **io)
        np.savez(os.path.join(tmp, "superpoint_small_io.npz"), **sp_io)
        shutil.copyfile(args.image, os.path.join(tmp, "superpoint_small_input.png"))
        back = torch.load(os.path.join(tmp, "parity_small.ckpt"), map_location="cpu")
        if (type(back["hyper_parameters"]).__module__ != "lightning.fabric.utilities.data"
                or set(back["state_dict"]) != set(state_dict)
                or not all(torch.equal(back["state_dict"][k], v) for k, v in state_dict.items())):
            fail("parity_small.ckpt does not read back as written")
        for f in OUTPUTS:
            os.replace(os.path.join(tmp, f), os.path.join(args.out, f))
    except OSError as e:
        fail(f"--out {args.out}: cannot write ({e.strerror or e})")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    shapes = lambda d: ", ".join(f"{k} {list(v.shape)}" for k, v in d.items())
    print(f"released code: SRPose {args.srpose_repo}, LightGlue {args.lightglue_repo}; "
          f"torch {torch.__version__}, seed {args.seed}"
          + (f"; stand-ins for {', '.join(stubbed)}" if stubbed else "")
          + (f"; skipped download of {urls[0]}" if urls else ""))
    print(f"wrote {os.path.join(args.out, 'parity_small.ckpt')}: Lightning layout, "
          f"{sum(k.startswith('module.') for k in state_dict)} module + "
          f"{sum(k.startswith('extractor.') for k in state_dict)} extractor tensors + s_r, s_t; "
          f"hyper_parameters {dict(HPARAMS)}")
    print(f"wrote {os.path.join(args.out, 'parity_small_io.npz')}: {shapes(io)}; "
          f"{n_matched} of view 1's keypoints observe view-0 points; float64 forward within "
          f"{pose_err:.1g}")
    print(f"wrote {os.path.join(args.out, 'superpoint_small_io.npz')}: {shapes(sp_io)}; "
          f"{n_cand} NMS maxima, scores {float(sc.min()):.4f}..{float(sc.max()):.4f}, "
          f"top-{MAX_KEYPOINTS} cut margin {cut if cut is None else format(cut, '.2g')}, "
          f"{ties} tied score values; other conv algorithm / float64: same keypoints, "
          f"scores within {score_err:.1g}, descriptors within {desc_err:.1g}")
    print(f"wrote {os.path.join(args.out, 'superpoint_small_input.png')}: copy of {args.image}")


if __name__ == "__main__":
    main(sys.argv[1:])
