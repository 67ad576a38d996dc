#!/usr/bin/python3
"""Regenerate the parity fixtures of tests/data/ from the released Python implementation.

Usage: /usr/bin/python3 scripts/make_reference_fixtures.py --srpose-repo PATH
           --lightglue-repo PATH --out DIR [--seed N] [--image PNG] [--force]
       /usr/bin/python3 scripts/make_reference_fixtures.py --train-parity --srpose-repo PATH
           [--out DIR] [--seed N] [--force]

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

--train-parity writes the training fixtures instead, into DIR (default
tests/data/train_parity; needs no LightGlue): scene/ and object/, each with feature pairs
train/NNNN.npz and val/NNNN.npz, a seeded random released RelPose as init.ckpt (released
Lightning layout, no extractor), and what scripts/released_train.py writes when it trains
init.ckpt on them with the released recipe (released_steps.csv, released_val.csv,
final.ckpt, recipe.json); with --force, existing scene/ and object/ folders are replaced.
tests/data/README.md describes each file. Runs on Debian's python3 with python3-torch 1.13.
"""
import argparse
import importlib
import importlib.machinery
import importlib.util
import os
import shutil
import subprocess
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

# --train-parity: per task, pairs of 640 x 480 views with TP_KEYPOINTS keypoints each (one
# count for every view, as the released top-k detector gives), 128-d descriptors ("disk").
# The model is the released RelPose at d_model 64 (PL_RelPose always builds 256; RelPose
# takes descriptor_dim as a conf key) so that each checkpoint stays under 1 MB.
TP_TASKS = ("scene", "object")
TP_FEATURES, TP_D_MODEL, TP_N_LAYERS, TP_NUM_HEADS = "disk", 64, 2, 4
TP_KEYPOINTS, TP_DESCRIPTOR_DIM, TP_TRAIN_PAIRS, TP_VAL_PAIRS = 64, 128, 10, 4
# The recipe released_train.py runs: 10 pairs in batches of 4 make 3 steps an epoch, the
# last one of 2 pairs (the released DataLoader keeps it); 4 epochs give OneCycleLR a warm-up
# epoch (pct_start * epochs - 1 = 0.2 >= 0) and three annealing ones.
TP_RECIPE = {"epochs": 4, "batch_size": 4, "lr": 1e-3, "pct_start": 0.3, "threads": 1}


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
    p.add_argument("--train-parity", action="store_true",
                   help="write the training fixtures (scene/, object/) instead")
    p.add_argument("--srpose-repo", required=True, help="checkout of frickyinn/SRPose")
    p.add_argument("--lightglue-repo", help="checkout of cvg/LightGlue (not with --train-parity)")
    p.add_argument("--out", help="output folder (created; with --train-parity default "
                                 "tests/data/train_parity)")
    p.add_argument("--seed", type=int, default=0, help="seed of weights and inputs (default 0)")
    p.add_argument("--image", default=os.path.join(os.path.dirname(here), "tests", "data",
                                                    "superpoint_small_input.png"),
                   help="8-bit gray PNG for the SuperPoint fixture "
                        "(default tests/data/superpoint_small_input.png)")
    p.add_argument("--force", action="store_true", help="overwrite existing files in --out")
    a = p.parse_args(argv)
    if a.seed < 0 or a.seed >= 2**63:
        p.error(f"argument --seed: {a.seed} is not in [0, 2^63)")
    if a.train_parity:
        if a.lightglue_repo is not None:
            p.error("argument --lightglue-repo: not used with --train-parity")
        if a.out is None:
            a.out = os.path.join(os.path.dirname(here), "tests", "data", "train_parity")
    else:
        for flag, value in (("--lightglue-repo", a.lightglue_repo), ("--out", a.out)):
            if value is None:
                p.error(f"the following arguments are required: {flag}")
    checks = [("--srpose-repo", a.srpose_repo, ("model/relpose.py", "utils/transform.py"))]
    if not a.train_parity:
        checks.append(("--lightglue-repo", a.lightglue_repo,
                       ("lightglue/superpoint.py", "lightglue/utils.py")))
    for flag, repo, files in checks:
        check_checkout(flag, repo, files)
    if not a.train_parity and not os.path.isfile(a.image):
        fail(f"--image {a.image}: no such file")
    if os.path.exists(a.out) and not os.path.isdir(a.out):
        fail(f"--out {a.out}: exists and is not a folder")
    a.srpose_repo = os.path.abspath(a.srpose_repo)
    if a.lightglue_repo is not None:
        a.lightglue_repo = os.path.abspath(a.lightglue_repo)
    return a


def check_checkout(flag, repo, files, prog=PROG):
    """Fails unless folder `repo` (given as `flag`) holds each of `files`."""
    if not os.path.isdir(repo):
        fail(f"{flag} {repo}: no such folder", prog)
    for f in files:
        if not os.path.isfile(os.path.join(repo, f)):
            fail(f"{flag} {repo}: has no {f}: not a checkout of the released code", prog)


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


def stand_in(name):
    """An empty module registered as `name`, with a spec: torch 2.x's dynamo looks up the
    spec of every loaded module its trace rules name (sklearn among them)."""
    module = types.ModuleType(name)
    module.__spec__ = importlib.machinery.ModuleSpec(name, None)
    sys.modules[name] = module
    return module


def install_stand_ins():
    """Stand-ins for modules the released files import but the forward passes never use."""
    stubbed = []
    if _missing("kornia"):  # lightglue/utils.py (resize), superpoint.py (RGB input only)
        kornia, color = stand_in("kornia"), stand_in("kornia.color")
        color.rgb_to_grayscale = _not_needed("kornia.color.rgb_to_grayscale")
        color.grayscale_to_rgb = _not_needed("kornia.color.grayscale_to_rgb")
        geometry = stand_in("kornia.geometry")
        transform = stand_in("kornia.geometry.transform")
        transform.resize = _not_needed("kornia.geometry.transform.resize")
        kornia.color, kornia.geometry, geometry.transform = color, geometry, transform
        stubbed.append("kornia")
    if _missing("cv2"):  # lightglue/utils.py: read_image only
        stand_in("cv2").__getattr__ = lambda name: _not_needed(f"cv2.{name}")
        stubbed.append("cv2")
    return stubbed


def _package(name, path):
    """Registers `name` as a package over `path` without running its __init__.py."""
    pkg = stand_in(name)
    pkg.__spec__.submodule_search_locations = [path]
    pkg.__path__ = [path]
    pkg.__package__ = name
    return pkg


def import_released(srpose_repo, lightglue_repo):
    relpose = import_relpose(srpose_repo)
    if "lightglue" in sys.modules:
        del sys.modules["lightglue"]
    sys.path.insert(1, lightglue_repo)
    # LightGlue: lightglue/superpoint.py and its .utils, not the other extractors.
    _package("lightglue", os.path.join(lightglue_repo, "lightglue"))
    superpoint = importlib.import_module("lightglue.superpoint")
    check_origin(superpoint, lightglue_repo)
    return relpose, superpoint


def import_relpose(srpose_repo, prog=PROG):
    """SRPose's model/relpose.py (and the utils/transform.py it needs) from the checkout."""
    for name in ("model", "utils"):
        if name in sys.modules:
            del sys.modules[name]
    sys.path.insert(0, srpose_repo)
    # SRPose: model/relpose.py does `from utils import rotation_matrix_from_ortho6d`; the
    # function lives in utils/transform.py (torch + numpy), re-exported by utils/__init__.py.
    utils = _package("utils", os.path.join(srpose_repo, "utils"))
    transform = importlib.import_module("utils.transform")
    utils.transform = transform
    utils.rotation_matrix_from_ortho6d = transform.rotation_matrix_from_ortho6d
    _package("model", os.path.join(srpose_repo, "model"))
    relpose = importlib.import_module("model.relpose")  # flash_attn: optional there
    check_origin(relpose, srpose_repo, prog)
    return relpose


def check_origin(module, repo, prog=PROG):
    """Fails unless `module` was loaded from the checkout `repo` (not an installed copy)."""
    if not os.path.abspath(module.__file__).startswith(repo + os.sep):
        fail(f"imported {module.__name__} from {module.__file__}, not from {repo}", prog)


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
    if name in sys.modules:  # Lightning's, or a stand-in registered before: one class only
        return sys.modules[name].AttributeDict
    if not _missing("lightning"):
        try:
            return importlib.import_module(name).AttributeDict
        except (ImportError, AttributeError):
            pass
    data = stand_in(name)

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
        if parent not in sys.modules:
            stand_in(parent)
    return AttributeDict


def released_state_dict(parts, torch):
    """PL_RelPose's state_dict: the (prefix, module) parts in order ("extractor.",
    "module."), then its two unused loss-weight parameters s_r and s_t (both 0)."""
    state_dict = {}
    for prefix, m in parts:
        for k, v in m.state_dict().items():
            state_dict[prefix + k] = v.detach().clone().contiguous()
    state_dict["s_r"] = torch.zeros(1)
    state_dict["s_t"] = torch.zeros(1)
    return state_dict


def lightning_checkpoint(state_dict, hparams, n_params, epoch, global_step):
    """What Lightning 2.2 saves for PL_RelPose, less the optimizer's moments: AdamW's one
    param group over the RelPose's n_params parameters (configure_optimizers optimises
    self.module only), no scheduler state, hyper_parameters as Lightning's AttributeDict."""
    return {
        "epoch": epoch,
        "global_step": global_step,
        "pytorch-lightning_version": "2.2.1",
        "state_dict": state_dict,
        "loops": {},
        "callbacks": {},
        "optimizer_states": [{"state": {}, "param_groups": [
            {"lr": hparams["lr"], "params": list(range(n_params))}]}],
        "lr_schedulers": [],
        "hparams_name": "kwargs",
        "hyper_parameters": attribute_dict_class()(hparams),
    }


def refuse_existing(out, names, force, prog=PROG):
    """Fails if any of `names` exists in `out`, unless `force`."""
    existing = [f for f in names if os.path.lexists(os.path.join(out, f))]
    if existing and not force:
        fail(f"--out {out}: already holds {', '.join(existing)} (use --force to overwrite)",
             prog)


def write_outputs(out, names, write, prog=PROG):
    """Calls write(tmp) to make `names` (files or folders) in a temporary folder under `out`,
    then moves each into place, replacing what is there: a failure leaves `out` as it was.
    Files keep their final names throughout, since torch.save names the archive after the
    file."""
    try:
        os.makedirs(out, exist_ok=True)
        tmp = tempfile.mkdtemp(prefix=f".{prog}.", dir=out)
    except OSError as e:
        fail(f"--out {out}: cannot create ({e.strerror or e})", prog)
    try:
        write(tmp)
        for f in names:
            target = os.path.join(out, f)
            if os.path.isdir(target) and not os.path.islink(target):
                shutil.rmtree(target)  # os.replace cannot replace a folder that holds files
            os.replace(os.path.join(tmp, f), target)
    except OSError as e:
        fail(f"--out {out}: cannot write ({e.strerror or e})", prog)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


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


def unit(x, np):
    """x with each row scaled to unit L2 norm."""
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def random_intrinsics(rng, np):
    """K of a 640 x 480 view: fx, fy 480 to 700 px, the principal point within 8 px of the
    centre."""
    f = rng.uniform(480.0, 700.0)
    return np.array([[f * rng.uniform(0.99, 1.01), 0.0, IMAGE_W / 2 + rng.uniform(-8, 8)],
                     [0.0, f, IMAGE_H / 2 + rng.uniform(-8, 8)],
                     [0.0, 0.0, 1.0]])


def axis_angle(axis, angle, np):
    """The rotation by `angle` radians about the unit vector `axis` (Rodrigues)."""
    A = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * A + (1 - np.cos(angle)) * A @ A


def make_pose_inputs(rng, np):
    """Plausible two-view features: 640 x 480 views, K of a 50 to 67 degree field of view,
    about two thirds of view 1's keypoints are view-0 points seen after a small camera
    motion, with noisy copies of their descriptors; all descriptors unit L2 norm; keypoints
    (x, y) pixels inside [0, 639] x [0, 479]."""
    K0, K1 = random_intrinsics(rng, np), random_intrinsics(rng, np)
    kp0 = np.stack([rng.uniform(0, IMAGE_W - 1, N0), rng.uniform(0, IMAGE_H - 1, N0)], -1)
    d0 = unit(rng.standard_normal((N0, 256)), np)
    # A small motion X1 = R X0 + t (about 8 degrees, 0.3 units) of points 3 to 10 units away.
    axis = unit(rng.standard_normal(3), np)
    R = axis_angle(axis, np.deg2rad(rng.uniform(5.0, 10.0)), np)
    t = unit(rng.standard_normal(3), np) * 0.3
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
        (len(matched), 256)), np), np), rng.standard_normal((n_new, 256))]), np)
    order = rng.permutation(N1)
    f32 = lambda a: np.ascontiguousarray(a, dtype=np.float32)[None]
    return {"keypoints0": f32(kp0), "descriptors0": f32(d0),
            "keypoints1": f32(kp1[order]), "descriptors1": f32(d1[order]),
            "intrinsics0": f32(K0), "intrinsics1": f32(K1)}, len(matched)


# ---------------------------------------------------------------------------------------------
# --train-parity: feature pairs, a random released RelPose, and the released recipe run on them.

def make_train_pair(rng, np, task):
    """One pair in the format of srpose's `features` dataset (tests/data/README.md):
    TP_KEYPOINTS keypoints a view, n_seen of them points that both cameras see after a 3 to
    30 degree, 0.2 to 1 unit motion X1 = R X0 + t (at their projections, view 1's with 0.7 px
    noise, and with noisy copies of view 0's descriptors), the others anywhere in the view
    with descriptors of their own; each view in its own random order. Scene: the seen points
    cover view 0, 2 to 8 units away. Object: they are a blob 40 to 100 px across in view 0,
    about 3 units away, n_seen varies (12 to 40), and bbox0 is their box widened by 4 px."""
    K0, K1 = random_intrinsics(rng, np), random_intrinsics(rng, np)
    n_seen = TP_KEYPOINTS * 5 // 8 if task == "scene" else int(rng.integers(12, 41))
    anywhere = lambda n: np.stack([rng.uniform(0, IMAGE_W - 1, n),
                                   rng.uniform(0, IMAGE_H - 1, n)], -1)
    while True:  # draw motions until one keeps n_seen of 400 candidate points in view 1
        R = axis_angle(unit(rng.standard_normal(3), np), np.deg2rad(rng.uniform(3.0, 30.0)), np)
        t = unit(rng.standard_normal(3), np) * rng.uniform(0.2, 1.0)
        if task == "scene":
            px, depth = anywhere(400), rng.uniform(2.0, 8.0, 400)
        else:
            radius = rng.uniform(20.0, 50.0) * np.sqrt(rng.uniform(0.0, 1.0, 400))
            phi = rng.uniform(0.0, 2 * np.pi, 400)
            centre = np.array([rng.uniform(160.0, 480.0), rng.uniform(120.0, 360.0)])
            px = centre + radius[:, None] * np.stack([np.cos(phi), np.sin(phi)], -1)
            depth = rng.uniform(2.5, 3.5) + rng.uniform(-0.1, 0.1, 400)
        x1 = K1 @ (R @ ((np.linalg.inv(K0) @ np.c_[px, np.ones(400)].T) * depth) + t[:, None])
        proj = (x1[:2] / x1[2]).T
        seen = np.flatnonzero((x1[2] > 0.1) & (proj[:, 0] >= 0) & (proj[:, 0] <= IMAGE_W - 1)
                              & (proj[:, 1] >= 0) & (proj[:, 1] <= IMAGE_H - 1))[:n_seen]
        if len(seen) == n_seen:
            break
    n_other = TP_KEYPOINTS - n_seen
    kp0 = np.concatenate([px[seen], anywhere(n_other)])
    kp1 = np.clip(np.concatenate([proj[seen] + rng.normal(0, 0.7, (n_seen, 2)),
                                  anywhere(n_other)]), 0, [IMAGE_W - 1, IMAGE_H - 1])
    d0 = unit(rng.standard_normal((TP_KEYPOINTS, TP_DESCRIPTOR_DIM)), np)
    d1 = unit(np.concatenate([
        unit(d0[:n_seen] + 0.5 * unit(rng.standard_normal((n_seen, TP_DESCRIPTOR_DIM)), np), np),
        rng.standard_normal((n_other, TP_DESCRIPTOR_DIM))]), np)
    o0, o1 = rng.permutation(TP_KEYPOINTS), rng.permutation(TP_KEYPOINTS)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    f32 = lambda a: np.ascontiguousarray(a, dtype=np.float32)
    size = f32([IMAGE_W, IMAGE_H])
    pair = {"keypoints0": f32(kp0[o0]), "keypoints1": f32(kp1[o1]),
            "descriptors0": f32(d0[o0]), "descriptors1": f32(d1[o1]),
            "intrinsics0": f32(K0), "intrinsics1": f32(K1),
            "image_size0": size, "image_size1": size.copy(), "T_0to1": f32(T)}
    if task == "object":
        lo = np.maximum(px[seen].min(0) - 4, 0)
        hi = np.minimum(px[seen].max(0) + 4, [IMAGE_W - 1, IMAGE_H - 1])
        pair["bbox0"] = f32(np.concatenate([lo, hi]))
    return pair


def in_box_counts(pairs, np):
    """Per pair, how many view-0 keypoints the released prompt keeps (inside bbox0, edges
    included), and whether keypoint 0 is one of them."""
    counts, first = [], []
    for p in pairs:
        (x, y), (x0, y0, x1, y1) = p["keypoints0"].T, p["bbox0"]
        inside = (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)
        counts.append(int(inside.sum()))
        first.append(bool(inside[0]))
    return counts, first


def check_prompts(splits, batch_size, seed, np):
    """The object fixtures must exercise the released prompt's quirks: every batch mixes
    in-box counts (the shorter rows are padded with keypoint 0, which the released code
    zeroes and does not mask in attention), and keypoint 0 is inside some boxes, outside
    others."""
    firsts = []
    for pairs in splits:
        counts, first = in_box_counts(pairs, np)
        firsts += first
        for b in range(0, len(pairs), batch_size):
            if len(set(counts[b:b + batch_size])) == 1:
                fail(f"seed {seed}: a batch of object pairs has one in-box count; "
                     "try another --seed")
    if len(set(firsts)) != 2:
        fail(f"seed {seed}: keypoint 0 is always {'in' if firsts[0] else 'out'}side the box; "
             "try another --seed")


def released_hparams(task, n_layers, num_heads, features, lr, epochs, pct_start,
                     num_keypoints):
    """hyper_parameters as PL_RelPose.save_hyperparameters() stores them (its argument
    order)."""
    return {"task": task, "lr": lr, "epochs": epochs, "pct_start": pct_start,
            "num_keypoints": num_keypoints, "n_layers": n_layers, "num_heads": num_heads,
            "features": features}


def init_checkpoint(relpose, hparams, d_model, seed, torch):
    """The released RelPose of `hparams` (released_hparams: task, n_layers, num_heads,
    features) at width d_model, with its own initialisation under torch.manual_seed(seed), in
    the released layout without extractor (the features dataset needs none, and
    convert_official_checkpoint.py does not ask for one)."""
    import warnings

    torch.manual_seed(seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "FlashAttention is not available" on torch < 2
        module = relpose.RelPose(features=hparams["features"], task=hparams["task"],
                                 n_layers=hparams["n_layers"], num_heads=hparams["num_heads"],
                                 descriptor_dim=d_model)
    return lightning_checkpoint(released_state_dict((("module.", module),), torch), hparams,
                                len(list(module.parameters())), epoch=0, global_step=0)


def train_parity_init(relpose, task, seed, torch):
    """init_checkpoint of the --train-parity model (TP_*) for `task`, TP_RECIPE's hparams."""
    r = TP_RECIPE
    hparams = released_hparams(task, TP_N_LAYERS, TP_NUM_HEADS, TP_FEATURES, r["lr"],
                               r["epochs"], r["pct_start"], TP_KEYPOINTS)
    return init_checkpoint(relpose, hparams, TP_D_MODEL, seed, torch)


def released_train_command(srpose_repo, folder):
    """The scripts/released_train.py command line that trains folder/init.ckpt on
    folder/train (validating on folder/val) with TP_RECIPE and writes into folder."""
    here = os.path.dirname(os.path.abspath(__file__))
    r = TP_RECIPE
    return [sys.executable, os.path.join(here, "released_train.py"),
            "--srpose-repo", srpose_repo, "--data", folder,
            "--init", os.path.join(folder, "init.ckpt"), "--out", folder,
            "--epochs", str(r["epochs"]), "--batch-size", str(r["batch_size"]),
            "--lr", repr(r["lr"]), "--pct-start", repr(r["pct_start"]),
            "--threads", str(r["threads"])]


def write_task_fixtures(folder, task, args, relpose, np, torch):
    """folder/: the pairs, init.ckpt, and what released_train.py makes of them; returns the
    pairs."""
    rng = np.random.default_rng([args.seed, TP_TASKS.index(task)])
    splits = {name: [make_train_pair(rng, np, task) for _ in range(n)]
              for name, n in (("train", TP_TRAIN_PAIRS), ("val", TP_VAL_PAIRS))}
    if task == "object":
        check_prompts(splits.values(), TP_RECIPE["batch_size"], args.seed, np)
    for name, pairs in splits.items():
        os.makedirs(os.path.join(folder, name))
        for k, pair in enumerate(pairs):
            np.savez(os.path.join(folder, name, f"{k:04d}.npz"), **pair)
    torch.save(train_parity_init(relpose, task, args.seed, torch),
               os.path.join(folder, "init.ckpt"))
    done = subprocess.run(released_train_command(args.srpose_repo, folder))
    if done.returncode != 0:
        fail(f"scripts/released_train.py failed on the {task} pairs "
             f"(exit status {done.returncode})")
    return splits


def write_train_parity(args, np, torch):
    relpose = import_relpose(args.srpose_repo)
    refuse_existing(args.out, TP_TASKS, args.force)
    torch.set_num_threads(1)
    splits = {}

    def write(tmp):
        for task in TP_TASKS:
            splits[task] = write_task_fixtures(os.path.join(tmp, task), task, args, relpose,
                                               np, torch)

    write_outputs(args.out, TP_TASKS, write)
    print(f"released code: SRPose {args.srpose_repo}; torch {torch.__version__}, seed {args.seed}")
    for task in TP_TASKS:
        print(f"wrote {os.path.join(args.out, task)}: {TP_TRAIN_PAIRS} train + {TP_VAL_PAIRS} val "
              "pairs, init.ckpt, released_steps.csv, released_val.csv, metrics.csv, final.ckpt, "
              "recipe.json")
    counts = {name: in_box_counts(pairs, np)[0] for name, pairs in splits["object"].items()}
    print(f"object: view-0 keypoints inside bbox0: train {counts['train']}, val {counts['val']}")


# ---------------------------------------------------------------------------------------------

def main(argv):
    args = parse_args(argv)
    try:
        import numpy as np
        import torch
    except ImportError as e:
        fail(f"{e}; run with Debian's /usr/bin/python3 (python3-torch, python3-numpy)")
    if args.train_parity:
        write_train_parity(args, np, torch)
        return
    try:
        from PIL import Image
    except ImportError:
        Image = None

    refuse_existing(args.out, OUTPUTS, args.force)

    # The image as the released pipeline feeds it: uint8 -> float / 255, [1, 1, H, W].
    if Image is not None:
        with Image.open(args.image) as im:
            mode, gray = im.mode, np.array(im)
    else:
        try:
            import cv2
        except ImportError:
            fail(f"--image {args.image}: reading it needs PIL (python3-pil) or cv2 "
                 "(python3-opencv)")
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
    state_dict = released_state_dict((("extractor.", extractor), ("module.", module)), torch)
    ckpt = lightning_checkpoint(state_dict, HPARAMS, len(list(module.parameters())),
                                epoch=3, global_step=1200)
    sp_io = {"image": image[0, 0].numpy().astype(np.float32),
             "keypoints": kp.numpy().astype(np.float32),
             "scores": sc.numpy().astype(np.float32),
             "descriptors": desc.numpy().astype(np.float32)}

    def write(tmp):  # and check that the checkpoint reads back as written
        torch.save(ckpt, os.path.join(tmp, "parity_small.ckpt"))
        np.savez(os.path.join(tmp, "parity_small_io.npz"), **io)
        np.savez(os.path.join(tmp, "superpoint_small_io.npz"), **sp_io)
        shutil.copyfile(args.image, os.path.join(tmp, "superpoint_small_input.png"))
        back = torch.load(os.path.join(tmp, "parity_small.ckpt"), map_location="cpu")
        if (type(back["hyper_parameters"]).__module__ != "lightning.fabric.utilities.data"
                or set(back["state_dict"]) != set(state_dict)
                or not all(torch.equal(back["state_dict"][k], v) for k, v in state_dict.items())):
            fail("parity_small.ckpt does not read back as written")

    write_outputs(args.out, OUTPUTS, write)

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
