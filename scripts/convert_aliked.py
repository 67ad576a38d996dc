#!/usr/bin/python3
"""Convert ALIKED weights (aliked-t16.pth, aliked-n16.pth, aliked-n16rot.pth, aliked-n32.pth)
into an srpose extractor file.

Usage: /usr/bin/python3 scripts/convert_aliked.py IN.pth OUT.ckpt [MODEL]

IN is the published plain state dict (76 tensors block1.conv1.weight ... desc_head.sf_conv.weight,
BatchNorm running statistics included). MODEL (aliked-t16, aliked-n16, aliked-n16rot,
aliked-n32) is checked against the shapes; without it the variant is read from them
(aliked-n16rot has aliked-n16's shapes). OUT is read by `srpose detect --detector aliked
--checkpoint OUT` with detector.aliked_model = MODEL, and by `detector.weights`.
"""
import sys

import extractor_convert as ec

PROG = "convert_aliked"
# c1, c2, c3, c4, dim, K (SDDH patch), M (SDDH samples), as LightGlue's ALIKED.cfgs
CONFIGS = {
    "aliked-t16": (8, 16, 32, 64, 64, 3, 16),
    "aliked-n16": (16, 32, 64, 128, 128, 3, 16),
    "aliked-n16rot": (16, 32, 64, 128, 128, 3, 16),
    "aliked-n32": (16, 32, 64, 128, 128, 3, 32),
}


def batch_norm(shapes, name, c):
    for part in ("weight", "bias", "running_mean", "running_var"):
        shapes[f"{name}.{part}"] = (c,)
    shapes[f"{name}.num_batches_tracked"] = ()


def block(shapes, name, c_in, c_out, deformable, residual):
    for i, (a, b) in enumerate([(c_in, c_out), (c_out, c_out)], start=1):
        if deformable:
            shapes[f"{name}.conv{i}.offset_conv.weight"] = (18, a, 3, 3)
            shapes[f"{name}.conv{i}.offset_conv.bias"] = (18,)
            shapes[f"{name}.conv{i}.regular_conv.weight"] = (b, a, 3, 3)
        else:
            shapes[f"{name}.conv{i}.weight"] = (b, a, 3, 3)
        batch_norm(shapes, f"{name}.bn{i}", b)
    if residual:
        shapes[f"{name}.downsample.weight"] = (c_out, c_in, 1, 1)
        shapes[f"{name}.downsample.bias"] = (c_out,)


def expected_shapes(model):
    c1, c2, c3, c4, dim, k, m = CONFIGS[model]
    shapes = {}
    block(shapes, "block1", 3, c1, False, False)
    block(shapes, "block2", c1, c2, False, True)
    block(shapes, "block3", c2, c3, True, True)
    block(shapes, "block4", c3, c4, True, True)
    for i, c in enumerate([c1, c2, c3, dim], start=1):
        shapes[f"conv{i}.weight"] = (dim // 4, c, 1, 1)
    for i, (a, b, size) in zip([0, 2, 4, 6], [(dim, 8, 1), (8, 4, 3), (4, 4, 3), (4, 1, 3)]):
        shapes[f"score_head.{i}.weight"] = (b, a, size, size)
    shapes["desc_head.agg_weights"] = (m, dim, dim)
    shapes["desc_head.offset_conv.0.weight"] = (2 * m, dim, k, k)
    shapes["desc_head.offset_conv.0.bias"] = (2 * m,)
    shapes["desc_head.offset_conv.2.weight"] = (2 * m, 2 * m, 1, 1)
    shapes["desc_head.offset_conv.2.bias"] = (2 * m,)
    shapes["desc_head.sf_conv.weight"] = (dim, dim, 1, 1)
    return shapes


def guess_model(state):
    """The variant whose shapes `state` has (aliked-n16 for aliked-n16rot's shapes)."""
    import torch

    for model in ("aliked-t16", "aliked-n16", "aliked-n32"):
        shapes = expected_shapes(model)
        if all(isinstance(state.get(n), torch.Tensor) and tuple(state[n].shape) == s
               for n, s in shapes.items()):
            return model
    return "aliked-n16"  # check_tensors then names what differs from it


def main(argv):
    if len(argv) not in (3, 4):
        print(__doc__.strip().splitlines()[3], file=sys.stderr)
        sys.exit(2)
    src, dst = argv[1], argv[2]
    model = argv[3] if len(argv) == 4 else None
    if model is not None and model not in CONFIGS:
        ec.fail(PROG, f"{model}: unknown model; expected one of {', '.join(CONFIGS)}")
    state = ec.load(PROG, src)
    if not isinstance(state, dict):
        ec.fail(PROG, f"{src}: not an ALIKED state dict (got {type(state).__name__})")
    model = model or guess_model(state)
    tensors = ec.check_tensors(PROG, src, state, expected_shapes(model), model)
    ec.write(PROG, dst, "aliked", model, tensors)


if __name__ == "__main__":
    main(sys.argv)
