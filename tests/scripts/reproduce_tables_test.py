#!/usr/bin/python3
"""scripts/reproduce_tables.sh and scripts/paper_tables.json: every paper table prints, with
"not run here: ..." where our row is missing; empty or partial DATA_ROOT / CKPT_DIR never
run srpose; sweeps and configs give our rows; bad arguments exit 2; and every cell of the
JSON equals the paper's table it was taken from (tests/data/paper/paper_tables.md)."""
import json
import os
import re
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.join(HERE, "..", "..")
SCRIPT = os.path.join(REPO, "scripts", "reproduce_tables.sh")
SOURCE = os.path.join(REPO, "tests", "data", "paper", "paper_tables.md")
sys.path.insert(0, os.path.join(REPO, "scripts"))
import reproduce_tables  # noqa: E402

with open(os.path.join(REPO, "scripts", "paper_tables.json")) as f:
    PAPER = json.load(f)


def source_tables():
    """(label, header, rows) of every Markdown table of the source, in order; a section
    "## N. Title (`label`)" or "(figure, `label`)" labels the tables under it."""
    tables, label, current = [], None, None
    with open(SOURCE) as f:
        lines = f.read().splitlines() + [""]
    for line in lines:
        if line.startswith("## "):
            heading = re.match(r"## \d+\. .* \((?:figure, )?`([^`]+)`\)$", line)
            label = heading.group(1) if heading else None
        if line.startswith("|") and label:
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if current is None:
                current = (label, cells, [])
            elif not set("".join(cells)) <= {"-"}:
                current[2].append(cells)
        elif current is not None:
            tables.append(current)
            current = None
    return tables


class PaperTablesJsonTest(unittest.TestCase):
    def test_every_cell_equals_the_source(self):
        source = source_tables()
        self.assertEqual(len(source), 14)  # 13 tables, the figure's data in two
        self.assertEqual([t["label"] for t in PAPER["tables"]], [label for label, _, _ in source])
        for table, (label, header, rows) in zip(PAPER["tables"], source):
            lead = [h for h in header if h in ("Category", "Method", "Dataset")]
            self.assertEqual([c["name"] for c in table["columns"]], header[len(lead):], label)
            self.assertEqual(len(table["rows"]), len(rows), label)
            for row, cells in zip(table["rows"], rows):
                self.assertEqual([row[h.lower()] for h in lead], cells[:len(lead)], label)
                self.assertEqual(row["values"], cells[len(lead):], f"{label} {cells[:len(lead)]}")

    def test_ours_names_existing_runs_rows_configs_and_keys(self):
        runs = {r["id"] for r in PAPER["runs"]}
        for table in PAPER["tables"]:
            ours, names = table["ours"], {r.get("method", r.get("dataset")) for r in table["rows"]}
            if "run" in ours:
                self.assertIn(ours["run"], runs, table["label"])
                self.assertIn(ours["row"], names, table["label"])
            for name, stem in ours.get("sweep", {}).items():
                self.assertIn(name, names, table["label"])
                self.assertTrue(os.path.isfile(os.path.join(REPO, "configs", "ablations", stem + ".yaml")), stem)
            for name, path in ours.get("configs", {}).items():
                self.assertIn(name, names, table["label"])
                self.assertTrue(os.path.isfile(os.path.join(REPO, path)), path)
            self.assertTrue(any("key" in c for c in table["columns"]), table["label"])


class ReproduceTablesTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.data = os.path.join(self.tmp.name, "data")
        self.ckpt = os.path.join(self.tmp.name, "ckpt")
        self.sweeps = os.path.join(self.tmp.name, "sweeps")
        os.makedirs(self.data)
        os.makedirs(self.ckpt)

    def tearDown(self):
        self.tmp.cleanup()

    def run_script(self, *argv):
        out = os.path.join(self.tmp.name, "out")
        return subprocess.run(["bash", SCRIPT, *argv, "--out", out, "--sweeps", self.sweeps,
                               "--srpose", "/nonexistent/srpose"], capture_output=True, text=True)

    def table_block(self, stdout, label):
        return stdout.split(f"\n{label}: ", 1)[1].split("\n\n", 1)[0]

    def test_nothing_found_exits_0_listing_what_it_looked_for(self):
        r = self.run_script(self.data, self.ckpt)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("no dataset found; looked for", r.stdout)
        for folder in ("scannet", "megadepth", "mp3d", "ho3d", "lm", "mapfree"):
            self.assertIn(os.path.join(self.data, folder), r.stdout)

    def test_every_paper_table_prints_with_what_is_missing(self):
        r = self.run_script(self.data, self.ckpt)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("  Regressor: SRPose 13.3 34.3 56.8 n/a 28.5\n", r.stdout)
        self.assertIn("  Regressor: SRPose 2.65 11.12 91.6 0.27 0.61 83.7\n", r.stdout)
        for table in PAPER["tables"]:
            block = self.table_block(r.stdout, table["label"])
            self.assertEqual(block.count("\n  ") - 1, len(table["rows"]) +
                             block.count("\n    ours:"), table["label"])
            if "run" in table["ours"]:
                folder = next(x["dataset_dir"] for x in PAPER["runs"] if x["id"] == table["ours"]["run"])
                self.assertIn(f"ours: not run here: no dataset folder {os.path.join(self.data, folder)}", block)
            for stem in table["ours"].get("sweep", {}).values():
                self.assertIn(f"not run here: no scripts/sweep.py run of configs/ablations/{stem}.yaml", block)

    def test_no_arguments_prints_every_table(self):
        if os.path.isdir(os.path.join(REPO, "data")):
            self.skipTest("the repository has a data/ folder: its datasets would be evaluated")
        r = subprocess.run(["bash", SCRIPT, "--sweeps", self.sweeps], capture_output=True, text=True)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("SRPose 13.3 34.3 56.8", r.stdout)
        self.assertIn("SRPose 2.65 11.12 91.6 0.27 0.61 83.7", r.stdout)
        for table in PAPER["tables"]:
            self.assertIn(f"\n{table['label']}: {table['title']}\n", r.stdout)

    def test_dataset_without_checkpoint_is_skipped_with_a_line(self):
        os.makedirs(os.path.join(self.data, "megadepth"))
        open(os.path.join(self.ckpt, "srpose_scannet.ckpt"), "w").close()  # no scannet data
        r = self.run_script(self.data, self.ckpt)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("skip megadepth: no checkpoint in", r.stdout)
        self.assertIn("skip scannet: no dataset folder", r.stdout)
        self.assertNotIn("no dataset found", r.stdout)
        self.assertIn("ours: not run here: no checkpoint in", self.table_block(r.stdout, "tab:megadepth"))

    def test_sweep_rows_are_the_mean_over_seeds(self):
        for seed, (t_mean, rot_acc) in enumerate([(0.8, 90.0), (1.0, 87.0)]):
            folder = os.path.join(self.sweeps, "mp3d", "matterport_full", f"seed{seed}", "eval")
            os.makedirs(folder)
            with open(os.path.join(folder, "summary.json"), "w") as f:
                json.dump({"rows": [{"method": "srpose", "metrics": {
                    "t_mean_m": t_mean, "t_acc@1m": 70.0, "rot_mean_deg": 15.0, "rot_acc@30": rot_acc}}]}, f)
        r = self.run_script(self.data, self.ckpt)
        block = self.table_block(r.stdout, "tab:ablation-matterport")
        self.assertIn("  SRPose (full) 0.84 74.2 14.32 88.9\n    ours: 0.90 70.0 15.00 88.5  "
                      f"(sweep matterport_full, mean of 2 seed(s), {os.path.join(self.sweeps, 'mp3d')})", block)

    def test_hyper_parameters_are_our_configs(self):
        r = self.run_script(self.data, self.ckpt)
        block = self.table_block(r.stdout, "tab:hyper")
        config = reproduce_tables.load_config(os.path.join(REPO, "configs", "scannet.yaml"))["trainer"]
        self.assertIn(f"  ScanNet 2×10^-4 500\n    ours: {reproduce_tables.power_of_ten(config['lr'])} "
                      f"{config['epochs']}  (configs/scannet.yaml)", block)
        self.assertEqual(reproduce_tables.power_of_ten(5e-5), "5×10^-5")

    def test_bad_arguments_exit_2(self):
        missing = os.path.join(self.tmp.name, "missing")
        for argv in ([missing], [self.data, missing], [self.data, self.ckpt, "--bogus"],
                     [self.data, self.ckpt, "--limit", "-1"]):
            r = self.run_script(*argv)
            self.assertEqual(r.returncode, 2, argv)
            self.assertEqual(len(r.stderr.strip().splitlines()), 1, r.stderr)

    def test_checkpoint_names_match_words(self):
        self.assertTrue(reproduce_tables.name_matches("srpose_lm.ckpt", "lm"))
        self.assertFalse(reproduce_tables.name_matches("film.ckpt", "lm"))
        self.assertTrue(reproduce_tables.name_matches("SRPose-MapFree.ckpt", "map-free"))
        self.assertTrue(reproduce_tables.name_matches("mp3d.ckpt", "mp3d"))

    def test_ours_in_the_paper_units_and_digits(self):
        table = next(t for t in PAPER["tables"] if t["label"] == "tab:ho3d")
        numbers = {"rot_med_deg": 9.04, "rot_mean_deg": 11.0, "rot_acc@30": 95.0, "t_med_m": 0.0594,
                   "t_mean_m": 0.081, "t_acc@0.1m": 73.91, "add_auc": 36.44, "add_s_auc": 56.0}
        srpose = next(r for r in table["rows"] if r["method"] == "SRPose")
        self.assertEqual(reproduce_tables.format_ours(table, numbers, srpose["values"]),
                         "9.0 11.0 95.0 5.9 8.1 73.9 36.4 56.0")

    def test_per_object_add_auc(self):
        path = os.path.join(self.tmp.name, "results.jsonl")
        with open(path, "w") as f:
            for scene, add in (("003_cracker_box", 0.0), ("003_cracker_box", "inf"), ("011_banana", 0.05)):
                f.write(json.dumps({"method": "srpose", "scene": scene, "add_m": add, "add_s_m": add}) + "\n")
            f.write(json.dumps({"method": "sift-ransac", "scene": "011_banana", "add_m": 0.0, "add_s_m": 0.0}) + "\n")
        auc = reproduce_tables.per_object_add(path)
        self.assertAlmostEqual(auc["object:003:add"], 50.0)
        self.assertAlmostEqual(auc["object:011:add_s"], 50.0, delta=0.1)


if __name__ == "__main__":
    unittest.main()
