#!/usr/bin/python3
"""scripts/safe_pickle.py and the four converters that read pickles through it (issue 21).

Each crafted file below would create MARKER if it were unpickled by pickle.load, np.load or
torch.load (test_payloads_are_live shows it). Every converter must refuse it with exit
status 1 and one stderr line naming the file and the global, create no MARKER and write no
output. The legitimate files, written here with torch.save, pickle and numpy the way the
released ones are, still convert.
"""
import collections
import json
import os
import pickle
import subprocess
import sys
import tempfile
import types
import unittest

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPTS = os.path.join(HERE, "..", "..", "scripts")
sys.path.insert(0, SCRIPTS)
import safe_pickle  # noqa: E402


class System:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


class Exec(System):
    def __reduce__(self):
        return (exec, (f"open({self.marker!r}, 'w').close()",))


class Popen(System):
    def __reduce__(self):
        return (subprocess.Popen, (["touch", self.marker],))


PAYLOADS = {"posix.system": System, "builtins.exec": Exec, "subprocess.Popen": Popen}


def lightning_attribute_dict():
    """Lightning's AttributeDict under its own module name, as a released checkpoint has it."""
    name = "lightning.fabric.utilities.data"
    if name not in sys.modules:
        module = types.ModuleType(name)

        class AttributeDict(dict):
            pass

        AttributeDict.__module__, AttributeDict.__qualname__ = name, "AttributeDict"
        module.AttributeDict = AttributeDict
        for parent in ("lightning", "lightning.fabric", "lightning.fabric.utilities"):
            sys.modules.setdefault(parent, types.ModuleType(parent))
        sys.modules[name] = module
    return sys.modules[name].AttributeDict


def superpoint_state():
    torch.manual_seed(0)
    layers = {"conv1a": (64, 1, 3), "conv1b": (64, 64, 3), "conv2a": (64, 64, 3),
              "conv2b": (64, 64, 3), "conv3a": (128, 64, 3), "conv3b": (128, 128, 3),
              "conv4a": (128, 128, 3), "conv4b": (128, 128, 3), "convPa": (256, 128, 3),
              "convPb": (65, 256, 1), "convDa": (256, 128, 3), "convDb": (256, 256, 1)}
    state = collections.OrderedDict()
    for name, (out_c, in_c, k) in layers.items():
        state[f"{name}.weight"] = torch.randn(out_c, in_c, k, k)
        state[f"{name}.bias"] = torch.randn(out_c)
    state._metadata = {"": {"version": 1}}
    return state


def lightning_checkpoint():
    torch.manual_seed(1)
    state = collections.OrderedDict([
        ("module.posenc.weight", torch.randn(8, 2)), ("module.posenc.bias", torch.randn(8)),
        ("module.input_proj.weight", torch.randn(16, 128)), ("s_r", torch.zeros(1)),
        ("extractor.conv1a.bias", torch.randn(64))])
    hparams = lightning_attribute_dict()(task="scene", n_layers=1, num_heads=2, features="sift")
    return {"epoch": 3, "state_dict": state, "hyper_parameters": hparams,
            "pytorch-lightning_version": "2.1.0"}


def scene_info():
    def objects(items):
        array = np.empty(len(items), dtype=object)
        for i, item in enumerate(items):
            array[i] = item
        return array

    rng = np.random.default_rng(2)
    return {"image_paths": objects(["a.jpg", None, "b.jpg"]),
            "depth_paths": objects(["a.h5", None, "b.h5"]),
            "intrinsics": objects([np.eye(3) * 500, None, rng.random((3, 3))]),
            "poses": objects([np.eye(4), None, rng.random((4, 4))]),
            "pair_infos": [(np.array([0, 2]), np.float64(0.25), np.zeros(4)),
                           (np.array([2, 0]), 0.5, np.zeros(4))]}


def ho3d_meta():
    return {"camMat": np.array([[614.6, 0, 320.2], [0, 615.1, 241.3], [0, 0, 1]]),
            "objRot": np.array([[0.1], [0.2], [0.3]]), "objTrans": np.array([0.1, 0.2, -0.5]),
            "objCorners3DRest": np.arange(24.0).reshape(8, 3), "objName": "003_cracker_box",
            "handPose": np.zeros(48)}


def write(path, data):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "wb") as f:
        f.write(data)


class Case(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.dir = self.tmp.name
        self.marker = os.path.join(self.dir, "MARKER")

    def tearDown(self):
        self.tmp.cleanup()

    def path(self, *parts):
        return os.path.join(self.dir, *parts)

    def run_script(self, script, *args):
        return subprocess.run(["/usr/bin/python3", os.path.join(SCRIPTS, script), *args],
                              capture_output=True, text=True, cwd=self.dir)

    def assert_refused(self, result, bad_file, name, outputs):
        self.assertEqual(result.returncode, 1, result.stderr)
        self.assertEqual(result.stderr.count("\n"), 1, result.stderr)
        self.assertIn(f"{bad_file}: refused pickle global {name}", result.stderr)
        self.assertNotIn("Traceback", result.stderr)
        self.assertFalse(os.path.exists(self.marker), "the payload ran")
        for output in outputs:
            self.assertFalse(os.path.exists(output), output)
        for _, _, files in os.walk(self.dir):
            self.assertEqual([f for f in files if ".tmp." in f], [])


class SafePickleTest(Case):
    def test_payloads_are_live(self):
        # The crafted pickles really run their code under pickle.load (so the refusals
        # below are not vacuous).
        for payload in PAYLOADS.values():
            result = pickle.loads(pickle.dumps(payload(self.marker), protocol=2))
            if isinstance(result, subprocess.Popen):
                result.wait()
            self.assertTrue(os.path.exists(self.marker), payload.__name__)
            os.unlink(self.marker)

    def test_torch_zip_and_legacy_files_read_back_exactly(self):
        x = torch.randn(4, 5)
        state = collections.OrderedDict([
            ("f", x), ("view", x[1:, 2:]), ("t", x.t()), ("i", torch.arange(6).reshape(2, 3)),
            ("b", torch.tensor([True, False])), ("h", torch.randn(3).half()),
            ("bf", torch.randn(3).bfloat16()), ("c", torch.randn(2, dtype=torch.complex64)),
            ("d", torch.randn(2, dtype=torch.float64)), ("empty", torch.zeros(0, 3)),
            ("n", {"k": [1, 2.5, "s", None, True]})])
        state._metadata = {"": {"version": 1}}
        for zip_format in (True, False):
            path = self.path("zip.pt" if zip_format else "legacy.pt")
            torch.save(state, path, _use_new_zipfile_serialization=zip_format)
            got = safe_pickle.load_torch(path)
            self.assertEqual(list(got), list(state))
            self.assertEqual(got._metadata, state._metadata)
            self.assertEqual(got["n"], state["n"])
            for key, want in state.items():
                if isinstance(want, torch.Tensor):
                    self.assertEqual(got[key].dtype, want.dtype, key)
                    self.assertEqual(got[key].stride(), want.stride(), key)
                    self.assertTrue(torch.equal(got[key], want), key)
            # Views keep sharing their storage.
            self.assertEqual(got["view"].storage().data_ptr(), got["f"].storage().data_ptr())

    def test_numpy_pickles_npy_and_npz_read_back_exactly(self):
        info = scene_info()
        info["fortran"] = np.asfortranarray(np.arange(6.0).reshape(2, 3))
        info["unicode"] = np.array(["ab", "c"])
        for protocol in range(6):
            path = self.path(f"p{protocol}.pkl")
            write(path, pickle.dumps(info, protocol=protocol))
            self.assert_same(safe_pickle.load_pickle(path, encoding="latin1"), info)
            self.assert_same(safe_pickle.load_numpy(path), info)
        np.save(self.path("o.npy"), info["intrinsics"], allow_pickle=True)
        self.assert_same(safe_pickle.load_numpy(self.path("o.npy")), info["intrinsics"])
        np.save(self.path("f.npy"), info["fortran"])
        got = safe_pickle.load_numpy(self.path("f.npy"))
        self.assert_same(got, info["fortran"])
        self.assertTrue(got.flags.f_contiguous)
        arrays = {"poses": info["poses"], "unicode": info["unicode"]}
        for save in (np.savez, np.savez_compressed):
            save(self.path("z.npz"), **arrays)
            self.assert_same(safe_pickle.load_numpy(self.path("z.npz")), arrays)

    def assert_same(self, got, want):
        self.assertIs(type(got), type(want))
        if isinstance(want, dict):
            self.assertEqual(list(got), list(want))
            for key in want:
                self.assert_same(got[key], want[key])
        elif isinstance(want, (list, tuple)):
            self.assertEqual(len(got), len(want))
            for a, b in zip(got, want):
                self.assert_same(a, b)
        elif isinstance(want, np.ndarray) and want.dtype == object:
            self.assertEqual(got.shape, want.shape)
            for a, b in zip(got.ravel(), want.ravel()):
                self.assert_same(a, b)
        elif isinstance(want, np.ndarray):
            self.assertEqual((got.dtype, got.shape), (want.dtype, want.shape))
            self.assertTrue(np.array_equal(got, want))
        else:
            self.assertEqual(got, want)

    def test_each_payload_is_refused_by_name_in_every_format(self):
        for name, payload in PAYLOADS.items():
            evil = {"state_dict": {"w": torch.zeros(2), "nested": [{"x": payload(self.marker)}]}}
            for zip_format in (True, False):
                path = self.path("evil.pt")
                torch.save(evil, path, _use_new_zipfile_serialization=zip_format)
                with self.assertRaisesRegex(safe_pickle.Refused,
                                            f"^{path}: refused pickle global {name}$"):
                    safe_pickle.load_torch(path)
            for protocol in (0, 2, 4):
                path = self.path("evil.pkl")
                write(path, pickle.dumps({"a": np.zeros(2), "b": payload(self.marker)}, protocol))
                with self.assertRaisesRegex(safe_pickle.Refused, f"global {name}$"):
                    safe_pickle.load_pickle(path)
            np.save(self.path("evil.npy"), np.array([payload(self.marker)], dtype=object))
            with self.assertRaisesRegex(safe_pickle.Refused, f"global {name}$"):
                safe_pickle.load_numpy(self.path("evil.npy"))
        self.assertFalse(os.path.exists(self.marker))

    def test_reads_what_srpose_writes(self):
        # A checkpoint srpose's C++ side wrote (torch::pickle_save: type-tagged dicts).
        ckpt = os.path.join(HERE, "..", "fuzz", "corpus", "checkpoint", "srpose_scene.ckpt")
        got = safe_pickle.load_torch(ckpt)
        self.assertEqual(got["format"], "srpose")
        self.assertTrue(all(isinstance(t, torch.Tensor) for t in got["model"].values()))

    def test_a_format_allows_only_its_own_globals(self):
        path = self.path("np_in_torch.pt")
        torch.save({"a": np.zeros(2)}, path)
        with self.assertRaisesRegex(safe_pickle.Refused, "global numpy.core.multiarray._reconstruct"):
            safe_pickle.load_torch(path)
        path = self.path("lightning.pt")
        torch.save(lightning_checkpoint(), path)
        with self.assertRaisesRegex(safe_pickle.Refused,
                                    "global lightning.fabric.utilities.data.AttributeDict"):
            safe_pickle.load_torch(path)
        got = safe_pickle.load_torch(path, allow=safe_pickle.TORCH | safe_pickle.LIGHTNING)
        self.assertIs(type(got["hyper_parameters"]), dict)
        self.assertEqual(got["hyper_parameters"]["num_heads"], 2)

    def test_allowed_globals_cannot_be_misused(self):
        cases = {
            # numpy.ndarray is only an argument of _reconstruct; calling it would allocate.
            b"\x80\x02cnumpy\nndarray\nJ\x00\x00\x00\x40\x85R.": "refused pickle call of numpy.ndarray",
            # A storage type is a marker, never called (torch.FloatStorage(n) allocates).
            b"\x80\x02ctorch\nFloatStorage\nJ\x00\x00\x00\x40\x85R.": "call of torch.FloatStorage",
            # NEWOBJ / INST / OBJ only where a format needs them.
            b"\x80\x02ccollections\nOrderedDict\n)\x81.": "NEWOBJ of collections.OrderedDict",
            b"\x80\x02(K\x01inumpy\nndarray\n.": "call of numpy.ndarray",
            b"\x80\x02(cnumpy\nndarray\nK\x01o.": "call of numpy.ndarray",
            # BUILD only on the types whose state a format restores.
            b"\x80\x02]}b.": "BUILD of list",
        }
        for data, message in cases.items():
            path = self.path("x.pkl")
            write(path, data)
            with self.assertRaisesRegex(safe_pickle.Refused, message):
                safe_pickle.load_pickle(path, allow=safe_pickle.NUMPY | safe_pickle.TORCH)

    def test_crafted_sizes_never_allocate_more_than_the_file(self):
        # The memo is a dict (CPython's C unpickler would size an array by the index).
        write(self.path("memo.pkl"), b"\x80\x02N\x72\xff\xff\xff\xff.")
        self.assertIsNone(safe_pickle.load_pickle(self.path("memo.pkl")))
        cases = [
            b"\x80\x05\x96\x00\x00\x00\x00\x00\x01\x00\x00.",  # BYTEARRAY8 of 2^40
            b"\x80\x04\x8e\x00\x00\x00\x00\x00\x01\x00\x00.",  # BINBYTES8 of 2^40
            b"\x80\x02cbuiltins\nbytes\nJ\x00\x00\x00\x40\x85R.",  # bytes(2^30)
            # 2^40 elements of a 0-byte dtype.
            pickle.dumps(np.empty(1 << 40, dtype="V0"), protocol=2),
        ]
        for data in cases:
            path = self.path("x.pkl")
            write(path, data)
            with self.assertRaises((ValueError, pickle.UnpicklingError, EOFError), msg=data[:20]):
                safe_pickle.load_pickle(path)
        # A stride-0 tensor of 2^40 elements over one float.
        torch.save(torch.zeros(1).expand(1 << 40), self.path("expanded.pt"))
        with self.assertRaisesRegex(ValueError, "does not fit its storage"):
            safe_pickle.load_torch(self.path("expanded.pt"))


class ConverterTest(Case):
    """Each converter: every payload refused, legitimate input still converted."""

    def refuse_each(self, make_bad_file, script, args, outputs):
        for name, payload in PAYLOADS.items():
            with self.subTest(name):
                bad = make_bad_file(payload(self.marker))
                self.assert_refused(self.run_script(script, *args), bad, name, outputs)

    def test_official_checkpoint(self):
        src, dst = self.path("evil.ckpt"), self.path("out.ckpt")

        def nested_in_state_dict(payload):
            ckpt = lightning_checkpoint()
            ckpt["state_dict"]["module.posenc.bias"] = {"deep": [payload]}
            torch.save(ckpt, src)
            return src

        def top_level(payload):
            torch.save(payload, src)
            return src

        for make in (nested_in_state_dict, top_level):
            self.refuse_each(make, "convert_official_checkpoint.py", [src, dst], [dst])
        torch.save(lightning_checkpoint(), src)
        r = self.run_script("convert_official_checkpoint.py", src, dst)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("features sift (128-d), 3 model and 1 extractor tensors", r.stdout)
        out = safe_pickle.load_torch(dst)
        want = lightning_checkpoint()["state_dict"]
        self.assertEqual(out["hyper_parameters"]["d_model"], 16)
        self.assertTrue(torch.equal(out["model"]["posenc.weight"], want["module.posenc.weight"]))
        self.assertTrue(torch.equal(out["extractor"]["conv1a.bias"], want["extractor.conv1a.bias"]))

    def test_superpoint(self):
        src, dst = self.path("evil.pth"), self.path("out.ckpt")
        for zip_format in (True, False):
            def nested_in_state_dict(payload):
                state = superpoint_state()
                state["convDb.bias"] = (payload,)
                torch.save(state, src, _use_new_zipfile_serialization=zip_format)
                return src

            self.refuse_each(nested_in_state_dict, "convert_superpoint.py", [src, dst], [dst])
            # superpoint_v1.pth is a legacy (pre-zip) torch file: both formats convert.
            torch.save(superpoint_state(), src, _use_new_zipfile_serialization=zip_format)
            r = self.run_script("convert_superpoint.py", src, dst)
            self.assertEqual(r.returncode, 0, r.stderr)
            got = safe_pickle.load_torch(dst)["extractor"]
            for name, tensor in superpoint_state().items():
                self.assertTrue(torch.equal(got[name], tensor), name)
            os.unlink(dst)

    def detector_weights(self, name):
        path = os.path.join(HERE, "..", "data", "detectors", name)
        return safe_pickle.load_torch(path)["extractor"]

    def test_disk_and_aliked_weights(self):
        # kornia's depth-save.pth holds the state dict under "extractor"; ALIKED's files are
        # plain state dicts.
        cases = [("convert_disk.py", "disk.ckpt", lambda s: {"extractor": s}),
                 ("convert_aliked.py", "aliked_t16.ckpt", lambda s: s)]
        for script, fixture, layout in cases:
            src, dst = self.path("evil.pth"), self.path("out.ckpt")
            state = self.detector_weights(fixture)
            first = sorted(state)[0]

            def nested_in_state_dict(payload):
                bad = dict(state)
                bad[first] = {"deep": [payload]}
                torch.save(layout(bad), src)
                return src

            self.refuse_each(nested_in_state_dict, script, [src, dst], [dst])
            torch.save(layout(state), src)
            r = self.run_script(script, src, dst)
            self.assertEqual(r.returncode, 0, r.stderr)
            got = safe_pickle.load_torch(dst)["extractor"]
            self.assertTrue(torch.equal(got[first], state[first]), script)
            os.unlink(dst)

    def test_megadepth_index(self):
        folder, out = self.path("index"), self.path("json")
        good, bad = os.path.join(folder, "0001.npz"), os.path.join(folder, "0002.npz")
        write(good, pickle.dumps(scene_info(), protocol=4))

        def as_pickle(payload):
            info = scene_info()
            info["pair_infos"].append((np.array([0, 2]), payload, np.zeros(4)))
            write(bad, pickle.dumps(info, protocol=4))
            return bad

        def as_npz(payload):
            info = scene_info()
            info["poses"][1] = payload
            del info["pair_infos"]
            np.savez(bad, **info)
            return f"{bad}:poses.npy"

        outputs = [os.path.join(out, "0001.json"), os.path.join(out, "0002.json")]
        for make in (as_pickle, as_npz):
            self.refuse_each(make, "convert_megadepth_index.py", [folder, "--out", out], outputs)
        os.unlink(bad)
        r = self.run_script("convert_megadepth_index.py", folder, "--out", out)
        self.assertEqual(r.returncode, 0, r.stderr)
        with open(outputs[0]) as f:
            got = json.load(f)
        self.assertEqual(got["image_paths"], ["a.jpg", None, "b.jpg"])
        self.assertEqual(got["pair_infos"], [[0, 2, 0.25], [2, 0, 0.5]])
        self.assertEqual(got["intrinsics"][0], [500.0, 0, 0, 0, 500.0, 0, 0, 0, 500.0])

    def test_ho3d_meta(self):
        root = self.path("ho3d")
        good = os.path.join(root, "train", "ABF10", "meta", "0000.pkl")
        bad = os.path.join(root, "train", "MC1", "meta", "0000.pkl")
        write(good, pickle.dumps(ho3d_meta(), protocol=2))

        def in_meta(payload):
            meta = ho3d_meta()
            meta["handPose"] = [payload]
            write(bad, pickle.dumps(meta, protocol=2))
            return bad

        outputs = [os.path.join(root, "train", seq, "meta.json") for seq in ("ABF10", "MC1")]
        self.refuse_each(in_meta, "convert_ho3d_meta.py", [root], outputs)
        os.unlink(bad)
        r = self.run_script("convert_ho3d_meta.py", root)
        self.assertEqual(r.returncode, 0, r.stderr)
        with open(outputs[0]) as f:
            got = json.load(f)["0000"]
        self.assertEqual(got["camMat"], [614.6, 0, 320.2, 0, 615.1, 241.3, 0, 0, 1])
        self.assertEqual(got["objName"], "003_cracker_box")

    def test_deep_nesting_ends_with_one_line(self):
        # 10^6 nested lists (3 MB): the unpickler is iterative and the result is refused.
        root = self.path("ho3d")
        meta = os.path.join(root, "train", "S", "meta", "0000.pkl")
        write(meta, b"\x80\x02" + b"]" * 10**6 + b"a" * (10**6 - 1) + b".")
        r = self.run_script("convert_ho3d_meta.py", root)
        self.assertEqual(r.returncode, 1, r.stderr)
        self.assertEqual(r.stderr.count("\n"), 1, r.stderr)
        self.assertIn(f"{meta}: not an HO3D meta pickle", r.stderr)


if __name__ == "__main__":
    unittest.main()
