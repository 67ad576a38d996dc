#!/usr/bin/python3
"""Convert DISK weights (kornia's depth-save.pth / epipolar-save.pth) into an srpose extractor file.

Usage: /usr/bin/python3 scripts/convert_disk.py IN.pth OUT.ckpt

IN is the published file, a dict whose entry "extractor" holds the state dict of
kornia.feature.DISK(desc_dim=128) (26 tensors unet.path_down.0.1.3.weight ...); a plain
state dict of those tensors is taken too. Names and shapes are checked against the U-Net
(down 16, 32, 64, 64, 64; up 64, 64, 64, 129; 5x5 convs). OUT is read by
`srpose detect --detector disk --checkpoint OUT` and `detector.weights`.
"""
import sys

import extractor_convert as ec

PROG = "convert_disk"
DOWN = [16, 32, 64, 64, 64]
UP = [64, 64, 64, 129]
KERNEL = 5


def expected_shapes():
    shapes = {}
    c_in = 3
    for i, c_out in enumerate(DOWN):
        if i > 0:  # InstanceNorm has no tensors; the PReLU has one slope per input channel
            shapes[f"unet.path_down.{i}.1.1.weight"] = (c_in,)
        shapes[f"unet.path_down.{i}.1.3.weight"] = (c_out, c_in, KERNEL, KERNEL)
        shapes[f"unet.path_down.{i}.1.3.bias"] = (c_out,)
        c_in = c_out
    for i, c_out in enumerate(UP):
        cat = c_in + DOWN[len(DOWN) - 2 - i]
        shapes[f"unet.path_up.{i}.conv.1.weight"] = (cat,)
        shapes[f"unet.path_up.{i}.conv.3.weight"] = (c_out, cat, KERNEL, KERNEL)
        shapes[f"unet.path_up.{i}.conv.3.bias"] = (c_out,)
        c_in = c_out
    return shapes


def main(argv):
    if len(argv) != 3:
        print(__doc__.strip().splitlines()[2], file=sys.stderr)
        sys.exit(2)
    src, dst = argv[1], argv[2]
    source = ec.load(PROG, src)
    state = source.get("extractor", source) if isinstance(source, dict) else source
    tensors = ec.check_tensors(PROG, src, state, expected_shapes(), "DISK")
    ec.write(PROG, dst, "disk", "disk", tensors)


if __name__ == "__main__":
    main(sys.argv)
