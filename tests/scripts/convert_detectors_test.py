#!/usr/bin/python3
"""Tests of scripts/convert_disk.py and scripts/convert_aliked.py on files in the published
layouts (made here from tests/data/detectors) and on wrong, truncated and missing ones.
"""
import os
import subprocess
import sys
import tempfile
import unittest

import torch

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.join(HERE, "..", "..")
DATA = os.path.join(ROOT, "tests", "data", "detectors")


def run(script, *args):
    return subprocess.run([sys.executable, os.path.join(ROOT, "scripts", script), *args],
                          capture_output=True, text=True)


def extractor(name):
    return torch.load(os.path.join(DATA, name))["extractor"]


class ConvertDetectors(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.dir = self.tmp.name

    def tearDown(self):
        self.tmp.cleanup()

    def path(self, name):
        return os.path.join(self.dir, name)

    def assertRefused(self, result, named, out):
        self.assertEqual(result.returncode, 1, result.stderr)
        lines = result.stderr.strip().splitlines()
        self.assertEqual(len(lines), 1, result.stderr)
        self.assertIn(named, lines[0])
        self.assertFalse(os.path.exists(out))
        self.assertEqual([f for f in os.listdir(self.dir) if ".tmp." in f], [])

    def test_disk_published_layout_converts_to_the_same_tensors(self):
        want = extractor("disk.ckpt")
        torch.save({"extractor": want, "optimizer": {}}, self.path("depth-save.pth"))
        result = run("convert_disk.py", self.path("depth-save.pth"), self.path("disk.ckpt"))
        self.assertEqual(result.returncode, 0, result.stderr)
        got = torch.load(self.path("disk.ckpt"))
        self.assertEqual((got["format"], got["kind"], got["detector"]), ("srpose", "extractor", "disk"))
        self.assertEqual(sorted(got["extractor"]), sorted(want))
        for name, tensor in want.items():
            self.assertTrue(torch.equal(got["extractor"][name], tensor), name)

    def test_aliked_variant_is_read_from_the_shapes_and_checked_when_given(self):
        want = extractor("aliked_t16.ckpt")
        torch.save(want, self.path("aliked-t16.pth"))
        result = run("convert_aliked.py", self.path("aliked-t16.pth"), self.path("t16.ckpt"))
        self.assertEqual(result.returncode, 0, result.stderr)
        got = torch.load(self.path("t16.ckpt"))
        self.assertEqual(got["model"], "aliked-t16")
        self.assertEqual(got["extractor"]["block1.bn1.num_batches_tracked"].dtype, torch.int64)
        result = run("convert_aliked.py", self.path("aliked-t16.pth"), self.path("n16.ckpt"),
                     "aliked-n16")
        self.assertRefused(result, "block1.conv1.weight has shape (8, 3, 3, 3)", self.path("n16.ckpt"))
        result = run("convert_aliked.py", self.path("aliked-t16.pth"), self.path("x.ckpt"), "aliked-x")
        self.assertRefused(result, "aliked-x: unknown model", self.path("x.ckpt"))

    def test_wrong_truncated_and_missing_files_are_refused_in_one_line(self):
        torch.save(extractor("aliked_n16.ckpt"), self.path("aliked-n16.pth"))
        out = self.path("out.ckpt")
        self.assertRefused(run("convert_disk.py", self.path("aliked-n16.pth"), out),
                           "aliked-n16.pth: not DISK weights: missing", out)
        torch.save({"extractor": extractor("disk.ckpt")}, self.path("depth-save.pth"))
        self.assertRefused(run("convert_aliked.py", self.path("depth-save.pth"), out),
                           "depth-save.pth: not aliked-n16 weights: missing", out)
        with open(self.path("depth-save.pth"), "rb") as f:
            head = f.read(50000)
        with open(self.path("truncated.pth"), "wb") as f:
            f.write(head)
        for script in ("convert_disk.py", "convert_aliked.py"):
            self.assertRefused(run(script, self.path("truncated.pth"), out),
                               "truncated.pth: cannot read as a torch file", out)
            self.assertRefused(run(script, self.path("none.pth"), out), "none.pth: no such file", out)
        state = extractor("disk.ckpt")
        state["unet.path_up.3.conv.3.bias"] = torch.zeros(128)
        torch.save({"extractor": state}, self.path("odd.pth"))
        self.assertRefused(run("convert_disk.py", self.path("odd.pth"), out),
                           "unet.path_up.3.conv.3.bias has shape (128,), expected (129,)", out)


if __name__ == "__main__":
    unittest.main()
