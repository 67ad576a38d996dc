#!/usr/bin/python3
"""Train the released SRPose model with the released recipe on a folder of feature pairs.

Usage: /usr/bin/python3 scripts/released_train.py --srpose-repo PATH --data DIR --init IN.ckpt
           --out DIR --epochs E --batch-size B --lr LR --pct-start P [--task scene|object]
           [--val-every N] [--max-steps N] [--bf16 [--bf16-model]] [--threads N]
           [--force]
       /usr/bin/python3 scripts/released_train.py --srpose-repo PATH --make-init OUT.ckpt
           [--n-layers L] [--num-heads H] [--d-model D] [--features F] [--task T]
           [--num-keypoints K] [--seed S] [--force]

--srpose-repo is a checkout of frickyinn/SRPose. Its RelPose (model/relpose.py) and loss
metrics (utils/metrics.py) are imported from there as scripts/make_reference_fixtures.py
imports the model (nothing installed; sklearn and scipy, which utils/metrics.py imports but
the metrics used here do not call, get stand-ins if missing). Lightning is not needed: what
PL_RelPose (model/pl_trainer.py) and Lightning 2.2 do in train.py's trainer.fit is written
out with torch, and the loss lines of training_step are reproduced verbatim (the script
checks that the checkout's pl_trainer.py still holds them):

  per epoch: for each batch (DIR/train/*.npz in file-name order, batches of B, the last one
  smaller if B does not divide the count; no shuffling): RelPose forward in train() mode,
  loss = loss_r + loss_ta + loss_t + loss_tn (torch.nn.HuberLoss), zero_grad, backward,
  AdamW step; then, when DIR/val exists and every N epochs, the validation pass (eval(),
  no_grad, batches of B); then one OneCycleLR step (Lightning's default interval "epoch").
  AdamW(module.parameters(), lr) and OneCycleLR(max_lr=lr, steps_per_epoch=1, epochs=E,
  pct_start=P) with torch's defaults otherwise; s_r and s_t are not optimised.

Each DIR/{train,val}/*.npz holds one pair (float arrays): keypoints0 [N, 2], keypoints1
[M, 2] (pixels), descriptors0 [N, D], descriptors1 [M, D], intrinsics0, intrinsics1
[3, 3], T_0to1 [4, 4] (X1 = R X0 + t), and bbox0 [4] (x0, y0, x1, y1) for the object task;
image_size0/1 may be there too (the released model does not use them). The pairs of a
batch must share N and M: the released model is trained without padding (its detector
always returns its top-k).

The init checkpoint is in the released Lightning layout (module.* weights; extractor.* are
kept as they are); task (unless --task), n_layers, num_heads and features come from its
hyper_parameters, the model width from its weights. Writes into --out (existing files are
kept unless --force):
  released_steps.csv  one row per optimizer step: epoch, step, lr, beta1 (what the step
                      used), loss, loss_r, loss_ta, loss_t, loss_tn
  released_val.csv    one row per validation: epoch, step (steps done), rot_median_deg
                      (the released valid_Rot./Med. Error); no rows without DIR/val
  metrics.csv         both in srpose's metrics.csv columns (step = steps done), so that
                      `srpose compare --curves` overlays this run and srpose's
  final.ckpt          the trained weights, released Lightning layout
  recipe.json         the recipe as run, torch's defaults included

Float columns read back exactly: lr and beta1 (float64) as repr, the rest (float32) as
%.9g. fp32 by default (no autocast). --bf16 is train.py's precision="bf16-mixed" as the
release ran it on a GPU: Lightning runs training_step and validation_step under bf16
autocast, but RelPose.forward turns autocast off for itself (torch.autocast(
device_type="cuda", enabled=self.conf.mp), mp False), so the model computes in float32 and
only the loss lines autocast (R^T R_gt in bf16). Here that is torch.autocast("cpu",
dtype=torch.bfloat16) with the model call outside it; the CPU's autocast op lists are not
CUDA's (torch 1.13's CPU runs acos in bf16 too, CUDA in float32). --bf16-model is the
released code as it runs on a CPU under bf16-mixed: RelPose.forward turns off only CUDA's
autocast, so the CPU's reaches the model (its linear layers and products in bf16). --threads (default 1)
sets torch.set_num_threads; a run gives the same bytes every time on one machine.

--make-init writes an init checkpoint instead (nothing is trained): the released RelPose's
own initialisation under torch.manual_seed(--seed), built as RelPose(features, task,
n_layers, num_heads, descriptor_dim=d_model), in the released Lightning layout without
extractor (make_reference_fixtures.init_checkpoint, which makes the training fixtures'
init.ckpt). --features is one of the released RelPose's (superpoint: 256-d descriptors;
disk, aliked, sift: 128-d); the sizes default to RelPose.default_conf's (3 layers, 4 heads,
width 256), --features to superpoint, --task to scene, --seed to 0. hyper_parameters hold
the sizes, --num-keypoints (the detector's top-k; default 1024, the paper's) and the
paper's lr, epochs and pct_start (a training run records its own). The file is read back
and rebuilt into a RelPose as a training run would before the command succeeds.
"""
import contextlib
import importlib
import inspect
import json
import os
import sys
import warnings
import zipfile

import make_reference_fixtures as fixtures
import safe_pickle

PROG = "released_train"
OUTPUTS = ("released_steps.csv", "released_val.csv", "metrics.csv", "final.ckpt", "recipe.json")
STEP_COLUMNS = ("epoch", "step", "lr", "beta1", "loss", "loss_r", "loss_ta", "loss_t",
                "loss_tn")
PAIR_KEYS = ("keypoints0", "keypoints1", "descriptors0", "descriptors1", "intrinsics0",
             "intrinsics1", "T_0to1")
# What this script reproduces of model/pl_trainer.py, line by line (whitespace aside; the
# script's criterion is PL_RelPose's self.criterion).
RELEASED_LINES = (
    "self.criterion = torch.nn.HuberLoss()",
    "r_err = rotation_angular_error(pred_r, rotation)",
    "ta_err = translation_angular_error(pred_t, translation)",
    "loss_r = self.criterion(r_err, torch.zeros_like(r_err))",
    "loss_ta = self.criterion(ta_err, torch.zeros_like(ta_err))",
    "loss_tn = self.criterion(pred_t / pred_t.norm(2, dim=-1, keepdim=True), "
    "translation / translation.norm(2, dim=-1, keepdim=True))",
    "loss_t = self.criterion(pred_t, translation)",
    "loss = loss_r + loss_ta + loss_t + loss_tn",
    "optimizer = torch.optim.AdamW(self.module.parameters(), lr=self.hparams.lr)",
    "scheduler = torch.optim.lr_scheduler.OneCycleLR(optimizer, max_lr=self.hparams.lr, "
    "steps_per_epoch=1, epochs=self.hparams.epochs, pct_start=self.hparams.pct_start)",
)


def fail(message):
    fixtures.fail(message, PROG)


# The released RelPose's feature types (RelPose.features; main checks the checkout's).
FEATURES = ("superpoint", "disk", "aliked", "sift")
TRAIN_ONLY = ("--data", "--init", "--out", "--epochs", "--batch-size", "--lr", "--pct-start",
              "--val-every", "--max-steps", "--bf16", "--bf16-model", "--threads")
INIT_ONLY = ("--make-init", "--n-layers", "--num-heads", "--d-model", "--features",
             "--num-keypoints", "--seed")


def parse_args(argv):
    p = fixtures.OneLineParser(prog=PROG, description=__doc__.strip().splitlines()[0])
    p.add_argument("--srpose-repo", required=True, help="checkout of frickyinn/SRPose")
    p.add_argument("--data", help="folder with train/ (and val/) of .npz pairs")
    p.add_argument("--init", help="released-layout Lightning checkpoint")
    p.add_argument("--out", help="output folder (created)")
    p.add_argument("--epochs", type=int)
    p.add_argument("--batch-size", type=int)
    p.add_argument("--lr", type=float, help="AdamW lr and OneCycleLR max_lr")
    p.add_argument("--pct-start", type=float, help="OneCycleLR pct_start")
    p.add_argument("--task", choices=("scene", "object"),
                   help="override the checkpoint's task (as load_from_checkpoint(task=...)); "
                        "with --make-init the model's task (default scene)")
    p.add_argument("--val-every", type=int,
                   help="validate every N epochs when DATA/val exists (default 1)")
    p.add_argument("--max-steps", type=int,
                   help="stop after N optimizer steps (the rest of that epoch, its "
                        "validation and scheduler step are skipped)")
    p.add_argument("--bf16", action="store_true", default=None,
                   help="bf16-mixed as released: bf16 autocast for the loss lines")
    p.add_argument("--bf16-model", action="store_true", default=None,
                   help="with --bf16: the CPU autocast reaches the model too (the released "
                        "code run on a CPU)")
    p.add_argument("--threads", type=int, help="torch threads (default 1)")
    p.add_argument("--make-init", metavar="OUT.ckpt",
                   help="write the released RelPose's seeded initialisation instead")
    p.add_argument("--n-layers", type=int, help="--make-init: layers (default 3)")
    p.add_argument("--num-heads", type=int, help="--make-init: attention heads (default 4)")
    p.add_argument("--d-model", type=int, help="--make-init: model width (default 256)")
    p.add_argument("--features", choices=FEATURES,
                   help="--make-init: descriptor type (default superpoint)")
    p.add_argument("--num-keypoints", type=int,
                   help="--make-init: top-k recorded in hyper_parameters (default 1024)")
    p.add_argument("--seed", type=int, help="--make-init: torch.manual_seed (default 0)")
    p.add_argument("--force", action="store_true", help="overwrite existing files in --out")
    a = p.parse_args(argv)
    given = lambda flag: getattr(a, flag[2:].replace("-", "_")) is not None
    for flag in TRAIN_ONLY if a.make_init is not None else INIT_ONLY:
        if given(flag):
            p.error(f"argument {flag}: not used " + ("with --make-init" if a.make_init is not None
                                                     else "without --make-init"))
    if a.make_init is not None:
        parse_make_init(p, a)
    else:
        parse_training(p, a, given)
    a.srpose_repo = os.path.abspath(a.srpose_repo)
    return a


def parse_training(p, a, given):
    missing = [f for f in ("--data", "--init", "--out", "--epochs", "--batch-size", "--lr",
                           "--pct-start") if not given(f)]
    if missing:
        p.error(f"the following arguments are required: {', '.join(missing)}")
    a.val_every = 1 if a.val_every is None else a.val_every
    a.threads = 1 if a.threads is None else a.threads
    a.bf16, a.bf16_model = bool(a.bf16), bool(a.bf16_model)
    if a.bf16_model and not a.bf16:
        p.error("argument --bf16-model: needs --bf16")
    for flag, value in (("--epochs", a.epochs), ("--batch-size", a.batch_size),
                        ("--val-every", a.val_every), ("--threads", a.threads),
                        ("--max-steps", 1 if a.max_steps is None else a.max_steps)):
        if value < 1:
            p.error(f"argument {flag}: {value} is not a positive integer")
    if not a.lr > 0:
        p.error(f"argument --lr: {a.lr} is not positive")
    if not 0 <= a.pct_start <= 1:
        p.error(f"argument --pct-start: {a.pct_start} is not in [0, 1]")
    fixtures.check_checkout("--srpose-repo", a.srpose_repo,
                            ("model/relpose.py", "model/pl_trainer.py", "utils/metrics.py",
                             "utils/transform.py"), PROG)
    if not os.path.isdir(os.path.join(a.data, "train")):
        fail(f"--data {a.data}: has no train/ folder")
    if not os.path.isfile(a.init):
        fail(f"--init {a.init}: no such file")
    if os.path.exists(a.out) and not os.path.isdir(a.out):
        fail(f"--out {a.out}: exists and is not a folder")


def parse_make_init(p, a):
    """Fills the defaults (RelPose.default_conf's sizes, RelPose's own default features,
    the paper's top-k) and checks the values."""
    defaults = {"n_layers": 3, "num_heads": 4, "d_model": 256, "features": "superpoint",
                "task": "scene", "num_keypoints": fixtures.HPARAMS["num_keypoints"], "seed": 0}
    for key, value in defaults.items():
        if getattr(a, key) is None:
            setattr(a, key, value)
    for flag, value in (("--n-layers", a.n_layers), ("--num-heads", a.num_heads),
                        ("--d-model", a.d_model), ("--num-keypoints", a.num_keypoints)):
        if value < 1:
            p.error(f"argument {flag}: {value} is not a positive integer")
    if a.d_model % a.num_heads:
        p.error(f"argument --d-model: {a.d_model} is not a multiple of --num-heads {a.num_heads}")
    if a.seed < 0 or a.seed >= 2**63:
        p.error(f"argument --seed: {a.seed} is not in [0, 2^63)")
    fixtures.check_checkout("--srpose-repo", a.srpose_repo,
                            ("model/relpose.py", "utils/transform.py"), PROG)
    if os.path.isdir(a.make_init):
        fail(f"--make-init {a.make_init}: is a folder")


# ---------------------------------------------------------------------------------------------
# The released code.

def check_released_recipe(srpose_repo):
    """Fails unless model/pl_trainer.py holds every line this script reproduces."""
    path = os.path.join(srpose_repo, "model", "pl_trainer.py")
    with open(path, encoding="utf-8") as f:
        lines = {"".join(line.split()) for line in f}
    for line in RELEASED_LINES:
        if "".join(line.split()) not in lines:
            fail(f"{path}: has no line '{line}': not the release this script reproduces")


def import_released_training(srpose_repo):
    """model/relpose.py and utils/metrics.py from the checkout. utils/metrics.py imports
    sklearn and scipy.spatial for metrics this script does not call: empty stand-ins where
    they are missing."""
    if fixtures._missing("sklearn"):
        fixtures.stand_in("sklearn")
    if fixtures._missing("scipy"):
        fixtures.stand_in("scipy").spatial = fixtures.stand_in("scipy.spatial")
    relpose = fixtures.import_relpose(srpose_repo, PROG)
    metrics = importlib.import_module("utils.metrics")
    fixtures.check_origin(metrics, srpose_repo, PROG)
    return relpose, metrics


def load_init(path):
    """(module state, other state_dict entries, hyper_parameters) of a released checkpoint."""
    try:
        ckpt = safe_pickle.load_torch(path, allow=safe_pickle.TORCH | safe_pickle.LIGHTNING)
    except safe_pickle.Refused as e:
        fail(str(e))
    except Exception as e:  # any unreadable input ends with one line
        fail(f"--init {path}: cannot read as a torch checkpoint ({type(e).__name__}: {e})")
    if not isinstance(ckpt, dict) or not isinstance(ckpt.get("state_dict"), dict):
        fail(f"--init {path}: has no 'state_dict': not a Lightning checkpoint")
    hparams = dict(ckpt.get("hyper_parameters") or {})
    for key in ("task", "n_layers", "num_heads", "features"):
        if key not in hparams:
            fail(f"--init {path}: hyper_parameters lack '{key}' (found: {sorted(hparams)})")
    state = ckpt["state_dict"]
    module = {k[len("module."):]: v for k, v in state.items() if k.startswith("module.")}
    others = {k: v for k, v in state.items() if not k.startswith("module.")}
    if "posenc.weight" not in module:
        fail(f"--init {path}: state_dict has no 'module.posenc.weight': not an SRPose checkpoint")
    return module, others, hparams


def build_module(relpose, state, hparams, task, path):
    """The released RelPose as PL_RelPose builds it, with the checkpoint's weights. Its
    width comes from the weights (head_dim x heads): PL_RelPose always builds the default
    256, RelPose also takes descriptor_dim as a conf key (the fixtures use 64)."""
    d_model = int(state["posenc.weight"].shape[0]) * int(hparams["num_heads"])
    conf = {"features": hparams["features"], "task": task, "n_layers": int(hparams["n_layers"]),
            "num_heads": int(hparams["num_heads"])}
    if d_model != relpose.RelPose.default_conf["descriptor_dim"]:
        conf["descriptor_dim"] = d_model
    try:
        module = relpose.RelPose(**conf)
        module.load_state_dict(state)
    except (ValueError, RuntimeError) as e:
        fail(f"--init {path}: does not fit RelPose({conf}) ({str(e).splitlines()[0]})")
    return module, d_model


# ---------------------------------------------------------------------------------------------
# Data: one .npz a pair, batches in file-name order.

def load_pairs(folder, task, descriptor_dim):
    names = sorted(f for f in os.listdir(folder) if f.endswith(".npz"))
    if not names:
        fail(f"{folder}: holds no .npz pairs")
    return [load_pair(os.path.join(folder, n), task, descriptor_dim) for n in names]


def load_pair(path, task, descriptor_dim):
    import numpy as np
    import torch

    keys = PAIR_KEYS + (("bbox0",) if task == "object" else ())
    try:
        with np.load(path) as z:  # allow_pickle stays off: arrays only
            arrays = {k: z[k] for k in keys if k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile) as e:
        fail(f"{path}: cannot read as .npz ({e})")
    for key in keys:
        if key not in arrays:
            fail(f"{path}: has no '{key}'" + (" (the object task needs it)"
                                              if key == "bbox0" else ""))
    count = lambda key: arrays[key].shape[0] if arrays[key].ndim else -1
    n, m = count("keypoints0"), count("keypoints1")
    shapes = {"keypoints0": (n, 2), "keypoints1": (m, 2), "descriptors0": (n, descriptor_dim),
              "descriptors1": (m, descriptor_dim), "intrinsics0": (3, 3),
              "intrinsics1": (3, 3), "T_0to1": (4, 4), "bbox0": (4,)}
    for key, a in arrays.items():
        if a.shape != shapes[key] or a.dtype.kind != "f" or not np.isfinite(a).all():
            fail(f"{path}: '{key}' is {a.dtype} {list(a.shape)}, not finite floats "
                 f"{list(shapes[key])}")
    return {k: torch.from_numpy(np.ascontiguousarray(v, dtype=np.float32))
            for k, v in arrays.items()}


def batches(pairs, batch_size):
    """The DataLoader's batches (no shuffling, the last one kept), as the released
    datasets' collated samples: rotation, translation from T_0to1."""
    import torch

    for b in range(0, len(pairs), batch_size):
        chunk = pairs[b:b + batch_size]
        for key in ("keypoints0", "keypoints1"):
            counts = sorted({p[key].shape[0] for p in chunk})
            if len(counts) > 1:
                fail(f"pairs {b} to {b + len(chunk) - 1}: {key} counts {counts} in one batch: "
                     "the released model is trained without padding")
        stack = lambda key: torch.stack([p[key] for p in chunk])
        batch = {k: stack(k) for k in chunk[0]}
        batch["rotation"] = torch.stack([p["T_0to1"][:3, :3] for p in chunk])
        batch["translation"] = torch.stack([p["T_0to1"][:3, 3] for p in chunk])
        yield batch


# ---------------------------------------------------------------------------------------------
# Training as PL_RelPose + Lightning do it.

def shared_forward_step(module, criterion, metrics, batch, task, model_autocast=False):
    """PL_RelPose._shared_forward_step after its (frozen) extractor: the loss and its terms,
    and the rotation errors (radians) for the validation metric."""
    import torch

    rotation, translation = batch["rotation"], batch["translation"]
    # Fresh tensors every step, as the extractor gives them: the released object-task forward
    # zeroes keypoint 0 of view 0 in place (keypoints and descriptors).
    image0 = {"keypoints": batch["keypoints0"].clone(),
              "descriptors": batch["descriptors0"].clone(), "intrinsics": batch["intrinsics0"]}
    image1 = {"keypoints": batch["keypoints1"].clone(),
              "descriptors": batch["descriptors1"].clone(), "intrinsics": batch["intrinsics1"]}
    if task == "object":
        image0["bbox"] = batch["bbox0"]
    # RelPose.forward leaves CUDA autocast for itself (see --bf16); the CPU's, likewise,
    # unless --bf16-model asks for the model as a CPU run of the released code computes it.
    with contextlib.nullcontext() if model_autocast else torch.autocast("cpu", enabled=False):
        pred_r, pred_t = module({"image0": image0, "image1": image1})

    # The lines of PL_RelPose._shared_forward_step (RELEASED_LINES), the metrics its own.
    r_err = metrics.rotation_angular_error(pred_r, rotation)
    ta_err = metrics.translation_angular_error(pred_t, translation)
    loss_r = criterion(r_err, torch.zeros_like(r_err))
    loss_ta = criterion(ta_err, torch.zeros_like(ta_err))
    loss_tn = criterion(pred_t / pred_t.norm(2, dim=-1, keepdim=True),
                        translation / translation.norm(2, dim=-1, keepdim=True))
    loss_t = criterion(pred_t, translation)
    loss = loss_r + loss_ta + loss_t + loss_tn
    return (loss, loss_r, loss_ta, loss_t, loss_tn), r_err.detach()


def precision(bf16, device_type="cpu"):
    """Lightning's bf16-mixed: autocast around training_step and validation_step."""
    import torch

    return (torch.autocast(device_type, dtype=torch.bfloat16) if bf16
            else contextlib.nullcontext())


def validate(module, criterion, metrics, pairs, a, task):
    """The released valid_Rot./Med. Error: torch.median (the lower middle value for an even
    count) of the clipped rotation errors in degrees."""
    import torch

    module.eval()
    errors = []
    with torch.no_grad(), precision(a.bf16):
        for batch in batches(pairs, a.batch_size):
            errors.append(shared_forward_step(module, criterion, metrics, batch, task,
                                              a.bf16_model)[1])
    return float(torch.hstack(errors).rad2deg().median())


def train(module, metrics, train_pairs, val_pairs, a, task):
    """Lightning's fit loop with automatic optimisation; returns the step rows, the
    validation rows, the optimizer and the scheduler."""
    import torch

    criterion = torch.nn.HuberLoss()
    optimizer = torch.optim.AdamW(module.parameters(), lr=a.lr)
    scheduler = torch.optim.lr_scheduler.OneCycleLR(optimizer, max_lr=a.lr, steps_per_epoch=1,
                                                    epochs=a.epochs, pct_start=a.pct_start)
    steps, vals, step = [], [], 0
    for epoch in range(a.epochs):
        module.train()
        for batch in batches(train_pairs, a.batch_size):
            group = optimizer.param_groups[0]
            lr, beta1 = group["lr"], group["betas"][0]
            with precision(a.bf16):
                terms, _ = shared_forward_step(module, criterion, metrics, batch, task,
                                               a.bf16_model)
            # Lightning's closure: training_step, zero_grad (torch 2's set_to_none), backward;
            # then optimizer.step.
            optimizer.zero_grad(set_to_none=True)
            terms[0].backward()
            optimizer.step()
            steps.append((epoch, step, lr, beta1) + tuple(float(t.detach()) for t in terms))
            step += 1
            if step == a.max_steps:
                return steps, vals, optimizer, scheduler
        if val_pairs and (epoch + 1) % a.val_every == 0:
            vals.append((epoch, step, validate(module, criterion, metrics, val_pairs, a, task)))
        scheduler.step()  # interval "epoch": after the epoch's training and validation
    return steps, vals, optimizer, scheduler


# ---------------------------------------------------------------------------------------------
# Outputs.

def csv_text(columns, rows, float64_columns):
    """Rows as CSV; floats read back exactly: float64 columns as repr, float32 as %.9g."""
    lines = [",".join(columns)]
    for row in rows:
        lines.append(",".join(
            str(v) if isinstance(v, int) else repr(v) if c in float64_columns else "%.9g" % v
            for c, v in zip(columns, row)))
    return "\n".join(lines) + "\n"


def srpose_metrics_csv(steps, vals):
    """The step and validation rows under srpose's metrics.csv header (train/metrics_log.h)."""
    columns = ("phase", "epoch", "step", "lr", "loss", "loss_rotation_angle",
               "loss_translation_angle", "loss_translation", "loss_translation_direction",
               "val_median_rot_deg")
    rows = [("train", e, s + 1, lr, *terms, "") for e, s, lr, _, *terms in steps]
    rows += [("val", e, s, "", "", "", "", "", "", "%.9g" % rot) for e, s, rot in vals]
    rows.sort(key=lambda r: (r[2], r[0] == "val"))
    lines = [",".join(columns)] + [",".join(
        v if isinstance(v, str) else str(v) if isinstance(v, int) else
        repr(v) if c == "lr" else "%.9g" % v for c, v in zip(columns, r)) for r in rows]
    return "\n".join(lines) + "\n"


def recipe(a, hparams, task, d_model, descriptor_dim, optimizer, n_train, n_val, steps):
    """The recipe as run: the arguments, and torch's defaults that the released code keeps."""
    import torch

    one_cycle = {k: v.default for k, v in inspect.signature(
        torch.optim.lr_scheduler.OneCycleLR).parameters.items()
        if k in ("div_factor", "final_div_factor", "three_phase", "anneal_strategy",
                 "cycle_momentum", "base_momentum", "max_momentum")}
    adamw = {k: optimizer.defaults[k] for k in ("weight_decay", "betas", "eps", "amsgrad")}
    return {
        "task": task, "features": hparams["features"], "n_layers": int(hparams["n_layers"]),
        "num_heads": int(hparams["num_heads"]), "d_model": d_model,
        "descriptor_dim": descriptor_dim,
        "epochs": a.epochs, "batch_size": a.batch_size, "lr": a.lr, "pct_start": a.pct_start,
        "optimizer": "AdamW", **adamw,
        "scheduler": "OneCycleLR", "steps_per_epoch": 1, "scheduler_interval": "epoch",
        **one_cycle,
        "loss": "loss_r + loss_ta + loss_t + loss_tn (HuberLoss, delta 1, mean)",
        "precision": ("fp32" if not a.bf16 else "bf16-mixed (CPU autocast, model in it)"
                      if a.bf16_model else "bf16-mixed (CPU autocast, model outside it)"),
        "threads": a.threads, "shuffle": False, "drop_last": False,
        "train_pairs": n_train, "val_pairs": n_val, "val_every": a.val_every,
        "max_steps": a.max_steps, "steps": steps,
    }


def make_init(a, torch):
    """--make-init: the seeded released RelPose, written atomically, then read back the way
    a training run reads --init."""
    if os.path.lexists(a.make_init) and not a.force:
        fail(f"--make-init {a.make_init}: already exists (use --force to overwrite)")
    out_dir, name = os.path.split(os.path.abspath(a.make_init))
    relpose = fixtures.import_relpose(a.srpose_repo, PROG)
    if a.features not in relpose.RelPose.features:
        fail(f"--features {a.features}: the checkout's RelPose takes "
             f"{', '.join(relpose.RelPose.features)}")
    paper = fixtures.HPARAMS
    hparams = fixtures.released_hparams(a.task, a.n_layers, a.num_heads, a.features,
                                        paper["lr"], paper["epochs"], paper["pct_start"],
                                        a.num_keypoints)
    try:
        ckpt = fixtures.init_checkpoint(relpose, hparams, a.d_model, a.seed, torch)
    except (ValueError, RuntimeError, AssertionError) as e:  # sizes RelPose refuses
        fail(f"RelPose({hparams}, descriptor_dim={a.d_model}) cannot be built "
             f"({str(e).splitlines()[0] if str(e) else type(e).__name__})")
    fixtures.write_outputs(out_dir, (name,),
                           lambda tmp: torch.save(ckpt, os.path.join(tmp, name)), PROG)
    state, _, read = load_init(a.make_init)
    module, d_model = build_module(relpose, state, read, str(read["task"]), a.make_init)
    n = sum(p.numel() for p in module.parameters())
    print(f"wrote {a.make_init}: released RelPose, {a.task}, {a.n_layers} layers, "
          f"{a.num_heads} heads, d_model {d_model}, {a.features} "
          f"({module.conf.input_dim}-d descriptors), {n} parameters, seed {a.seed}")


def main(argv):
    a = parse_args(argv)
    try:
        import torch
    except ImportError as e:
        fail(f"{e}; run with Debian's /usr/bin/python3 (python3-torch, python3-numpy)")
    warnings.filterwarnings("ignore", message="FlashAttention is not available")
    if a.make_init is not None:
        return make_init(a, torch)
    fixtures.refuse_existing(a.out, OUTPUTS, a.force, PROG)
    # RelPose.forward enters torch.autocast(device_type="cuda", enabled=False): on a
    # CPU-only build that warns on every call.
    warnings.filterwarnings("ignore", message="User provided device_type of 'cuda'")
    torch.set_num_threads(a.threads)

    check_released_recipe(a.srpose_repo)
    relpose, metrics = import_released_training(a.srpose_repo)
    state, others, hparams = load_init(a.init)
    task = a.task or str(hparams["task"])
    module, d_model = build_module(relpose, state, hparams, task, a.init)
    descriptor_dim = module.conf.input_dim
    train_pairs = load_pairs(os.path.join(a.data, "train"), task, descriptor_dim)
    val_dir = os.path.join(a.data, "val")
    val_pairs = load_pairs(val_dir, task, descriptor_dim) if os.path.isdir(val_dir) else []

    try:
        steps, vals, optimizer, _ = train(module, metrics, train_pairs, val_pairs, a, task)
    except RuntimeError as e:  # the released forward refusing the inputs, say
        fail(f"training failed: {str(e).splitlines()[0] if str(e) else type(e).__name__}")

    hparams.update(task=task, lr=a.lr, epochs=a.epochs, pct_start=a.pct_start)
    state_dict = {k: v for k, v in others.items() if k.startswith("extractor.")}
    state_dict.update(fixtures.released_state_dict((("module.", module),), torch))
    ckpt = fixtures.lightning_checkpoint(state_dict, hparams, len(list(module.parameters())),
                                         epoch=steps[-1][0], global_step=len(steps))
    outputs = {
        "released_steps.csv": csv_text(STEP_COLUMNS, steps, ("lr", "beta1")),
        "released_val.csv": csv_text(("epoch", "step", "rot_median_deg"), vals, ()),
        "metrics.csv": srpose_metrics_csv(steps, vals),
        "recipe.json": json.dumps(recipe(a, hparams, task, d_model, descriptor_dim, optimizer,
                                         len(train_pairs), len(val_pairs), len(steps)),
                                  indent=2) + "\n",
    }

    def write(tmp):
        torch.save(ckpt, os.path.join(tmp, "final.ckpt"))
        for name, text in outputs.items():
            with open(os.path.join(tmp, name), "w") as f:
                f.write(text)

    fixtures.write_outputs(a.out, OUTPUTS, write, PROG)
    print(f"trained {task} RelPose ({hparams['n_layers']} layers, {hparams['num_heads']} heads, "
          f"d_model {d_model}, {hparams['features']}) for {len(steps)} steps on "
          f"{len(train_pairs)} pairs: loss {steps[0][4]:.6g} -> {steps[-1][4]:.6g}"
          + (f"; validation rot. median {vals[-1][2]:.4g} deg" if vals else "")
          + f"; wrote {', '.join(OUTPUTS)} into {a.out}")


if __name__ == "__main__":
    main(sys.argv[1:])
