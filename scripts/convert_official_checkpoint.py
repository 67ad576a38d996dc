#!/usr/bin/python3
"""Convert a released SRPose Lightning checkpoint into a file `srpose` loads directly.

Usage: /usr/bin/python3 scripts/convert_official_checkpoint.py IN.ckpt OUT.ckpt

Runs on Debian's python3 with python3-torch; Lightning is not needed. The input is read with
scripts/safe_pickle.py (tensors, storages, OrderedDict and Lightning's AttributeDict, read as a
dict; any other pickle global is refused, so a crafted file cannot run code). The output is a torch.save zip of
{"format": "srpose", "version": 1, "hyper_parameters": {...}, "model": {...},
 "extractor": {...}, "config": ""} (see src/srpose/model/checkpoint.h).
"""
import sys

import converter_io
import safe_pickle

DESCRIPTOR_DIMS = {"superpoint": 256, "sift": 128, "disk": 128, "aliked": 128}


PROG = "convert_official_checkpoint"


def fail(message):
    raise converter_io.Failure(PROG, message)


def convert(source, src):
    import torch

    if not isinstance(source, dict) or "state_dict" not in source:
        fail(f"{src}: has no 'state_dict': not a Lightning checkpoint")
    state = source["state_dict"]
    hparams = dict(source.get("hyper_parameters") or {})
    for key in ("task", "n_layers", "num_heads", "features"):
        if key not in hparams:
            fail(f"{src}: hyper_parameters lack '{key}' (found: {sorted(hparams)})")
    model = {k[len("module."):]: v.detach().clone().contiguous()
             for k, v in state.items() if k.startswith("module.")}
    extractor = {k[len("extractor."):]: v.detach().clone().contiguous()
                 for k, v in state.items() if k.startswith("extractor.")}
    if "posenc.weight" not in model:
        fail(f"{src}: state_dict has no 'module.posenc.weight': not an SRPose checkpoint")
    d_model = int(model["posenc.weight"].shape[0]) * int(hparams["num_heads"])
    if "input_proj.weight" in model:
        descriptor_dim = int(model["input_proj.weight"].shape[1])
    else:
        descriptor_dim = DESCRIPTOR_DIMS.get(str(hparams["features"]), d_model)
    hyper = {
        "task": str(hparams["task"]),
        "n_layers": int(hparams["n_layers"]),
        "num_heads": int(hparams["num_heads"]),
        "d_model": d_model,
        "descriptor_dim": descriptor_dim,
        "features": str(hparams["features"]),
        "num_keypoints": int(hparams.get("num_keypoints", 1024)),
        "guidance": True,
        "cross_attention": True,
        "position_encoding": True,
        "intrinsic_calibration": True,
    }
    return {"format": "srpose", "version": 1, "hyper_parameters": hyper, "model": model,
            "extractor": extractor, "config": ""}


def main(argv):
    if len(argv) != 3:
        print(__doc__.strip().splitlines()[2], file=sys.stderr)
        sys.exit(2)
    src, dst = argv[1], argv[2]
    source = converter_io.read_torch(PROG, src, safe_pickle.TORCH | safe_pickle.LIGHTNING,
                                     "a torch checkpoint")
    try:
        out = convert(source, src)
    except (AttributeError, KeyError, TypeError, ValueError, IndexError) as e:  # odd content
        fail(f"{src}: not a convertible SRPose checkpoint ({type(e).__name__}: {e})")
    converter_io.save_torch(PROG, out, dst)
    hp = out["hyper_parameters"]
    print(f"wrote {dst}: task {hp['task']}, {hp['n_layers']} layers, {hp['num_heads']} heads, "
          f"features {hp['features']} ({hp['descriptor_dim']}-d), {len(out['model'])} model and "
          f"{len(out['extractor'])} extractor tensors")


if __name__ == "__main__":
    main(sys.argv)
