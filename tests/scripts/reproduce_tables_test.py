#!/usr/bin/python3
"""Skip logic of scripts/reproduce_tables.sh: empty or partial DATA_ROOT / CKPT_DIR never
run srpose, print one line per skipped table and exit 0; bad arguments exit 2."""
import json
import os
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPT = os.path.join(HERE, "..", "..", "scripts", "reproduce_tables.sh")
sys.path.insert(0, os.path.join(HERE, "..", "..", "scripts"))
import reproduce_tables  # noqa: E402


class ReproduceTablesTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.data = os.path.join(self.tmp.name, "data")
        self.ckpt = os.path.join(self.tmp.name, "ckpt")
        os.makedirs(self.data)
        os.makedirs(self.ckpt)

    def tearDown(self):
        self.tmp.cleanup()

    def run_script(self, *argv):
        out = os.path.join(self.tmp.name, "out")
        return subprocess.run(["bash", SCRIPT, *argv, "--out", out, "--srpose", "/nonexistent/srpose"],
                              capture_output=True, text=True)

    def test_nothing_found_exits_0_listing_what_it_looked_for(self):
        r = self.run_script(self.data, self.ckpt)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("no dataset found; looked for", r.stdout)
        for folder in ("scannet", "megadepth", "mp3d", "ho3d", "lm", "mapfree"):
            self.assertIn(os.path.join(self.data, folder), r.stdout)

    def test_dataset_without_checkpoint_is_skipped_with_a_line(self):
        os.makedirs(os.path.join(self.data, "megadepth"))
        open(os.path.join(self.ckpt, "srpose_scannet.ckpt"), "w").close()  # no scannet data
        r = self.run_script(self.data, self.ckpt)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("skip megadepth: no checkpoint in", r.stdout)
        self.assertIn("skip scannet: no dataset folder", r.stdout)
        self.assertNotIn("no dataset found", r.stdout)

    def test_bad_arguments_exit_2(self):
        for argv in ([self.data], [self.data, os.path.join(self.tmp.name, "missing")], [self.data, self.ckpt, "--bogus"]):
            r = self.run_script(*argv)
            self.assertEqual(r.returncode, 2, argv)
            self.assertEqual(len(r.stderr.strip().splitlines()), 1, r.stderr)

    def test_checkpoint_names_match_words(self):
        self.assertTrue(reproduce_tables.name_matches("srpose_lm.ckpt", "lm"))
        self.assertFalse(reproduce_tables.name_matches("film.ckpt", "lm"))
        self.assertTrue(reproduce_tables.name_matches("SRPose-MapFree.ckpt", "map-free"))
        self.assertTrue(reproduce_tables.name_matches("mp3d.ckpt", "mp3d"))

    def test_paper_numbers_are_null_or_sourced(self):
        with open(os.path.join(HERE, "..", "..", "scripts", "paper_tables.json")) as f:
            tables = json.load(f)["tables"]
        self.assertEqual(len(tables), 6)
        for t in tables:
            self.assertEqual(sorted(t["paper"]), sorted(k for k, _ in t["metrics"]))
            if any(v is not None for v in t["paper"].values()):
                self.assertNotEqual(t["paper_source"], "not in our references")


if __name__ == "__main__":
    unittest.main()
