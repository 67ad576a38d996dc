#!/usr/bin/python3
"""Re-exports HO3D v3 meta pickles (Python-2 pickles, docs/DATA.md 5.1) as one JSON per sequence.

For every sequence folder <ROOT>/<split>/<SEQ>/ with a meta/ folder of <frame>.pkl files,
writes <ROOT>/<split>/<SEQ>/meta.json, which srpose's HO3D loader reads:
{"<frame>": {"camMat": 9 numbers row-major or null, "objRot": 3, "objTrans": 3,
"objCorners3DRest": 24 (8x3 row-major) or null, "objName": str or null}, ...}.
Other keys (hand pose, ...) are dropped. Floats are written with repr (exact round trip).

The pickles are read with scripts/safe_pickle.py (numpy arrays, dtypes and scalars only: a
crafted pickle cannot run code), and no meta.json is replaced unless every pickle converted.

Usage: /usr/bin/python3 scripts/convert_ho3d_meta.py ROOT [--splits train evaluation]
Needs only numpy.
"""
import argparse
import os
import sys

import numpy as np

import converter_io
import safe_pickle


def _flat(value, count, what):
    if value is None:
        return None
    array = np.asarray(value, dtype=np.float64).reshape(-1)
    if array.shape[0] != count:
        raise ValueError(f"{what}: expected {count} numbers, got {array.shape[0]}")
    return [float(x) for x in array]


def convert_frame(path):
    meta = safe_pickle.load_pickle(path, encoding="latin1")
    name = meta.get("objName")
    return {
        "camMat": _flat(meta.get("camMat"), 9, f"{path}: camMat"),
        "objRot": _flat(meta.get("objRot"), 3, f"{path}: objRot"),
        "objTrans": _flat(meta.get("objTrans"), 3, f"{path}: objTrans"),
        "objCorners3DRest": _flat(meta.get("objCorners3DRest"), 24, f"{path}: objCorners3DRest"),
        "objName": None if name is None else str(name),
    }


PROG = "convert_ho3d_meta"


def fail(message):
    raise converter_io.Failure(PROG, message)


def convert_all(args, pending):
    count = 0
    for split in args.splits:
        split_dir = os.path.join(args.root, split)
        if not os.path.isdir(split_dir):
            continue
        for seq in sorted(os.listdir(split_dir)):
            meta_dir = os.path.join(split_dir, seq, "meta")
            if not os.path.isdir(meta_dir):
                continue
            frames = {}
            for name in sorted(n for n in os.listdir(meta_dir) if n.endswith(".pkl")):
                source = os.path.join(meta_dir, name)
                try:
                    frames[name[:-4]] = convert_frame(source)
                except safe_pickle.Refused as e:
                    fail(str(e))
                except Exception as e:  # any unreadable pickle ends with one line
                    first = str(e).splitlines()[0] if str(e) else ""
                    fail(f"{source}: not an HO3D meta pickle ({type(e).__name__}: {first})")
            pending.write(os.path.join(split_dir, seq, "meta.json"), frames)
            count += 1
    return count


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("root", help="HO3D v3 folder (with train/, evaluation/)")
    parser.add_argument("--splits", nargs="+", default=["train", "evaluation"])
    args = parser.parse_args(argv)
    if not os.path.isdir(args.root):
        fail(f"{args.root}: no such folder")
    with converter_io.PendingJson(PROG) as pending:  # also on fail(): no half-converted tree
        count = convert_all(args, pending)
        pending.commit()
    print(f"converted {count} sequences")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
