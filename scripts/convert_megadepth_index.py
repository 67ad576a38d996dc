#!/usr/bin/python3
"""Re-exports MegaDepth scene-info pickles (LoFTR index, docs/DATA.md 3.1) as JSON.

The scene-info ".npz" files of the LoFTR / SRPose index are Python pickles of a dict with
image_paths, depth_paths, intrinsics, poses and pair_infos. srpose's C++ loader reads the
JSON written here instead: for every <name>.npz of FOLDER, <name>.json is written next to it
(or under --out), with the five fields as plain lists (None -> null, matrices row-major,
pair_infos as [idx0, idx1, overlap]; central_matches is dropped). Floats are written with
repr, so the values round-trip exactly. The files are read with scripts/safe_pickle.py (numpy
arrays, dtypes and scalars only: a crafted pickle cannot run code), and no .json is replaced
unless every scene info converted.

Usage: /usr/bin/python3 scripts/convert_megadepth_index.py FOLDER [FOLDER ...] [--out DIR]
Needs only numpy.
"""
import argparse
import os
import sys

import numpy as np

import converter_io
import safe_pickle


def _matrix(value, shape, what):
    if value is None:
        return None
    array = np.asarray(value, dtype=np.float64)
    if array.shape != shape:
        raise ValueError(f"{what}: expected shape {shape}, got {array.shape}")
    return [float(x) for x in array.reshape(-1)]


def _path(value):
    return None if value is None else str(value)


def convert_one(path):
    info = safe_pickle.load_numpy(path)  # a pickle's object, or an npz's dict of arrays
    if not isinstance(info, dict):
        raise ValueError(f"holds a {type(info).__name__}, not a dict")
    out = {
        "image_paths": [_path(p) for p in info["image_paths"]],
        "depth_paths": [_path(p) for p in info["depth_paths"]],
        "intrinsics": [_matrix(k, (3, 3), f"{path}: intrinsics[{i}]")
                       for i, k in enumerate(info["intrinsics"])],
        "poses": [_matrix(p, (4, 4), f"{path}: poses[{i}]") for i, p in enumerate(info["poses"])],
        "pair_infos": [],
    }
    for k, pair in enumerate(info["pair_infos"]):
        idx = np.asarray(pair[0]).reshape(-1)
        if idx.shape[0] != 2:
            raise ValueError(f"{path}: pair_infos[{k}] indices must have 2 entries")
        out["pair_infos"].append([int(idx[0]), int(idx[1]), float(pair[1])])
    return out


PROG = "convert_megadepth_index"


def fail(message):
    raise converter_io.Failure(PROG, message)


def convert_all(args, pending):
    count = 0
    for folder in args.folders:
        if not os.path.isdir(folder):
            fail(f"{folder}: no such folder")
        names = sorted(n for n in os.listdir(folder) if n.endswith(".npz"))
        for name in names:
            source = os.path.join(folder, name)
            try:
                data = convert_one(source)
            except safe_pickle.Refused as e:
                fail(str(e))
            except Exception as e:  # any unreadable scene info ends with one line
                first = str(e).splitlines()[0] if str(e) else ""
                fail(f"{source}: not a scene-info pickle ({type(e).__name__}: {first})")
            target_dir = args.out or folder
            try:
                os.makedirs(target_dir, exist_ok=True)
            except OSError as e:
                fail(f"{target_dir}: cannot create the output folder ({e.strerror})")
            pending.write(os.path.join(target_dir, name[:-4] + ".json"), data)
            count += 1
    return count


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("folders", nargs="+", help="folders of scene-info .npz pickles")
    parser.add_argument("--out", help="output folder (default: next to each input)")
    args = parser.parse_args(argv)
    done = False
    created = args.out is not None and not os.path.isdir(args.out)
    try:
        with converter_io.PendingJson(PROG) as pending:  # also on fail(): no half-converted index
            count = convert_all(args, pending)
            pending.commit()
        done = True
    finally:  # no new empty --out folder either
        if created and not done and os.path.isdir(args.out) and not os.listdir(args.out):
            os.rmdir(args.out)
    print(f"converted {count} scene infos")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
