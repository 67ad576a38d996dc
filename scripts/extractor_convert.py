"""What scripts/convert_disk.py and scripts/convert_aliked.py share: reading a published
weight file, checking its tensors against the expected names and shapes, and writing the
srpose extractor file that `srpose detect --checkpoint` and `detector.weights` read:
{"format": "srpose", "version": 1, "kind": "extractor", "detector": NAME, "model": VARIANT,
 "extractor": {name: tensor}, "config": ""} (torch.save zip).

Every refusal is one line `PROG: FILE: why` on stderr and exit status 1, with nothing written.
"""
import converter_io


def fail(prog, message):
    raise converter_io.Failure(prog, message)


def load(prog, src):
    """The one place that unpickles a published weight file: through the restricted
    unpickler (tensors, storages and OrderedDict only), so a crafted file cannot run code."""
    return converter_io.read_torch(prog, src)


def check_tensors(prog, src, state, shapes, what):
    """Tensors of `state` named in `shapes` (name -> shape), float32 except integer buffers."""
    import torch

    if not isinstance(state, dict):
        fail(prog, f"{src}: not {what} weights (got {type(state).__name__})")
    missing = sorted(set(shapes) - set(state))
    if missing:
        fail(prog, f"{src}: not {what} weights: missing {', '.join(missing[:4])}"
                   f"{' ...' if len(missing) > 4 else ''}")
    unexpected = sorted(set(state) - set(shapes))
    if unexpected:
        fail(prog, f"{src}: not {what} weights: unexpected {', '.join(map(str, unexpected[:4]))}"
                   f"{' ...' if len(unexpected) > 4 else ''}")
    out = {}
    for name, shape in shapes.items():
        value = state[name]
        if not isinstance(value, torch.Tensor) or tuple(value.shape) != tuple(shape):
            got = tuple(value.shape) if isinstance(value, torch.Tensor) else type(value).__name__
            fail(prog, f"{src}: {name} has shape {got}, expected {tuple(shape)}")
        if value.is_floating_point():
            value = value.detach().to(torch.float32)
        elif not name.endswith("num_batches_tracked"):
            fail(prog, f"{src}: {name} is {value.dtype}, expected floating point")
        out[name] = value.clone().contiguous()
    return out


def write(prog, dst, detector, model, tensors):
    out = {"format": "srpose", "version": 1, "kind": "extractor", "detector": detector,
           "model": model, "extractor": tensors, "config": ""}
    converter_io.save_torch(prog, out, dst)
    print(f"wrote {dst}: {len(tensors)} {model} tensors")
