#!/usr/bin/python3
"""Convert SuperPoint weights (the original superpoint_v1.pth) into an srpose extractor file.

Usage: /usr/bin/python3 scripts/convert_superpoint.py IN.pth OUT.ckpt

IN holds the 24 SuperPoint tensors conv1a.weight ... convDb.bias, as a plain state dict
(superpoint_v1.pth) or under a "state_dict" / "model" entry; an "extractor." or "module."
prefix is dropped. Shapes are checked against docs/MODEL.md. IN is read with scripts/safe_pickle.py
(tensors, storages and OrderedDict only: a crafted file cannot run code). OUT is a torch.save zip of
{"format": "srpose", "version": 1, "kind": "extractor", "extractor": {...}, "config": ""}
that `srpose detect --checkpoint OUT` and the `detector.weights` key read.
"""
import sys

import converter_io
import safe_pickle

# name -> (out channels, in channels, kernel), docs/MODEL.md "SuperPoint".
LAYERS = {
    "conv1a": (64, 1, 3), "conv1b": (64, 64, 3),
    "conv2a": (64, 64, 3), "conv2b": (64, 64, 3),
    "conv3a": (128, 64, 3), "conv3b": (128, 128, 3),
    "conv4a": (128, 128, 3), "conv4b": (128, 128, 3),
    "convPa": (256, 128, 3), "convPb": (65, 256, 1),
    "convDa": (256, 128, 3), "convDb": (256, 256, 1),
}
PREFIXES = ("extractor.", "module.")


PROG = "convert_superpoint"


def fail(message):
    raise converter_io.Failure(PROG, message)


def expected_shapes():
    shapes = {}
    for name, (out_c, in_c, k) in LAYERS.items():
        shapes[f"{name}.weight"] = (out_c, in_c, k, k)
        shapes[f"{name}.bias"] = (out_c,)
    return shapes


def state_dict_of(source, src):
    if isinstance(source, dict):
        for key in ("state_dict", "model"):
            if isinstance(source.get(key), dict):
                source = source[key]
                break
    if not isinstance(source, dict):
        fail(f"{src}: not a state dict (got {type(source).__name__})")
    state = {}
    for key, value in source.items():
        name = str(key)
        for prefix in PREFIXES:
            if name.startswith(prefix):
                name = name[len(prefix):]
        state[name] = value
    return state


def convert(state, src):
    import torch

    shapes = expected_shapes()
    missing = sorted(set(shapes) - set(state))
    if missing:
        fail(f"{src}: missing SuperPoint tensors: {', '.join(missing[:6])}"
             f"{' ...' if len(missing) > 6 else ''}")
    extractor = {}
    for name, shape in shapes.items():
        value = state[name]
        if not isinstance(value, torch.Tensor) or tuple(value.shape) != shape:
            got = tuple(value.shape) if isinstance(value, torch.Tensor) else type(value).__name__
            fail(f"{src}: {name} has shape {got}, expected {shape}")
        extractor[name] = value.detach().to(torch.float32).clone().contiguous()
    ignored = sorted(set(state) - set(shapes))
    return {"format": "srpose", "version": 1, "kind": "extractor", "extractor": extractor,
            "config": ""}, ignored


def main(argv):
    if len(argv) != 3:
        print(__doc__.strip().splitlines()[2], file=sys.stderr)
        sys.exit(2)
    src, dst = argv[1], argv[2]
    source = converter_io.read_torch(PROG, src)
    try:
        out, ignored = convert(state_dict_of(source, src), src)
    except (AttributeError, KeyError, TypeError, ValueError, IndexError) as e:  # odd content
        fail(f"{src}: not a SuperPoint state dict ({type(e).__name__}: {e})")
    converter_io.save_torch(PROG, out, dst)
    note = f" (ignored {len(ignored)} other tensors)" if ignored else ""
    print(f"wrote {dst}: {len(out['extractor'])} SuperPoint tensors{note}")


if __name__ == "__main__":
    main(sys.argv)
