#!/usr/bin/python3
"""Tests of scripts/sweep.py against fake run trees and a fake srpose binary.

The fake binary (a Python script written by the tests) records every invocation and writes
the files the real `srpose train` / `srpose eval` write, so the tests cover the command
lines, resuming, failure reporting and the aggregation without training anything.
"""
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
SWEEP = os.path.join(HERE, "..", "..", "scripts", "sweep.py")
sys.path.insert(0, os.path.dirname(SWEEP))
import sweep  # noqa: E402

METRICS_HEADER = ("phase,epoch,step,lr,loss,loss_rotation_angle,loss_translation_angle,loss_translation,"
                  "loss_translation_direction,err_rot_deg,err_t_deg,err_t_m,pairs_per_s,val_auc5,val_auc10,"
                  "val_auc20,val_median_rot_deg,val_median_t_deg,val_median_t_m\n")

FAKE_SRPOSE = r'''#!/usr/bin/python3
import json, os, sys
args = sys.argv[1:]
with open(os.environ["FAKE_LOG"], "a") as f:
    f.write(json.dumps(args) + "\n")
def flag(name):
    return args[args.index(name) + 1] if name in args else None
out = flag("--out")
config = flag("--config") or ""
stem = os.path.basename(config)  # the temporary folder's random name may hold "kp" or "bad"
if "bad" in stem:
    print("srpose: error: something broke in " + config, file=sys.stderr)
    sys.exit(3)
os.makedirs(out, exist_ok=True)
if args[0] == "train" and "slow" in stem:  # like srpose: a signal saves last.ckpt, exit 0
    import signal, time
    open(os.path.join(out, "last.ckpt"), "w").close()
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    open(os.environ["FAKE_LOG"] + ".started", "w").close()
    time.sleep(60)
    sys.exit(0)
if args[0] == "train" and "meet" in stem:  # waits until the run of the other seed started
    import time
    mine = [s for s in args if s.startswith("trainer.seed=")][0].split("=")[1]
    open(os.environ["FAKE_LOG"] + ".meet" + mine, "w").close()
    other = os.environ["FAKE_LOG"] + ".meet" + ("1" if mine == "0" else "0")
    for _ in range(200):
        if os.path.exists(other):
            break
        time.sleep(0.05)
    else:
        print("srpose: error: the other seed never started", file=sys.stderr)
        sys.exit(4)
if args[0] == "train":
    data = "synthetic_keypoints" if "kp" in stem else "synthetic"
    seed = int([s for s in args if s.startswith("trainer.seed=")][0].split("=")[1]) if "--config" in args else 0
    max_steps = ([int(s.split("=")[1]) for s in args if s.startswith("trainer.max_steps=")] or [0])[0]
    with open(os.path.join(out, "config.yaml"), "w") as f:
        f.write("model:\n  name: x\ndata:\n  name: %s\n  root: \"\"\ntrainer:\n  seed: %d\n"
                "  max_steps: %d\n" % (data, seed, max_steps))
    if "killed" in stem:  # a SIGTERM sent to srpose itself: it saves and exits 0
        print("[info] stopped after 3 steps; last checkpoint x")
    elif max_steps:
        print("[info] stopped after %d steps; last checkpoint x" % max_steps)
    else:
        print("[info] finished after 12 steps; last checkpoint x")
    with open(os.path.join(out, "metrics.csv"), "w") as f:
        f.write(os.environ["FAKE_HEADER"])
        f.write("train,0,2,0.1,1,1,1,1,1,1,1,1,1,,,,,,\n")
        f.write("val,0,2,0.1,1,,,,,,,,,1,2,%d,9,8,0.5\n" % (10 + seed))
        f.write("val,1,4,0.1,1,,,,,,,,,3,4,%d,7,6,0.25\n" % (20 + seed))
        f.write("val,2,6,0.1,1,,,,,,,,,5,6,%d,5,4,0.125\n" % (20 + seed))
    for name in ("last.ckpt", "best.ckpt"):
        open(os.path.join(out, name), "w").close()
else:
    seed = int(open(config).read().split("seed: ")[1].split()[0])
    metrics = {"auc@5": 10.0 + seed, "auc@10": 20.0 + seed, "auc@20": 30.0 + 2 * seed,
               "rot_med_deg": 4.0, "t_angle_med_deg": 5.0, "t_med_m": 0.5}
    with open(os.path.join(out, "summary.json"), "w") as f:
        json.dump({"split": flag("--split"), "rows": [{"method": "srpose", "metrics": metrics}]}, f)
'''


class SweepTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.dir = self.tmp.name
        self.fake = os.path.join(self.dir, "srpose")
        with open(self.fake, "w") as f:
            f.write(FAKE_SRPOSE)
        os.chmod(self.fake, 0o755)
        self.log = os.path.join(self.dir, "calls.jsonl")
        os.environ["FAKE_LOG"] = self.log
        os.environ["FAKE_HEADER"] = METRICS_HEADER
        self.out = os.path.join(self.dir, "sweep")

    def tearDown(self):
        self.tmp.cleanup()

    def config(self, name):
        path = os.path.join(self.dir, name + ".yaml")
        with open(path, "w") as f:
            f.write("base: x.yaml\n")
        return path

    def sweep(self, *argv):
        return subprocess.run([sys.executable, SWEEP, *argv], capture_output=True, text=True)

    def calls(self):
        if not os.path.exists(self.log):
            return []
        with open(self.log) as f:
            return [json.loads(line) for line in f]

    def test_trains_evaluates_and_aggregates_mean_and_std(self):
        a, b = self.config("a"), self.config("b")
        r = self.sweep("--configs", a, b, "--seeds", "0,2", "--srpose", self.fake, "--out", self.out,
                       "--set", "trainer.max_steps=5", "--eval-limit", "3")
        self.assertEqual(r.returncode, 0, r.stderr)
        calls = self.calls()
        self.assertEqual([c[0] for c in calls], ["train", "eval"] * 4)
        train = calls[0]
        self.assertIn("trainer.seed=0", train)
        self.assertIn("trainer.max_steps=5", train)
        self.assertEqual(train[train.index("--out") + 1], os.path.join(self.out, "a", "seed0", "train"))
        ev = calls[1]
        self.assertEqual(ev[ev.index("--checkpoint") + 1], os.path.join(self.out, "a", "seed0", "train", "best.ckpt"))
        self.assertEqual(ev[ev.index("--limit") + 1], "3")
        self.assertEqual(ev[ev.index("--split") + 1], "test")
        with open(os.path.join(self.out, "table.json")) as f:
            table = json.load(f)
        rows = {r["config"]: r for r in table["rows"]}
        self.assertEqual(sorted(rows), ["a", "b"])
        self.assertAlmostEqual(rows["a"]["auc@5"]["mean"], 11.0)   # seeds 0 and 2: 10, 12
        self.assertAlmostEqual(rows["a"]["auc@5"]["std"], 2 ** 0.5)  # sample std
        self.assertAlmostEqual(rows["a"]["auc@20"]["mean"], 32.0)
        self.assertAlmostEqual(rows["a"]["t_med_m"]["std"], 0.0)
        # Validation curves: mean over seeds per epoch (AUC@20 of seeds 0 and 2 at epoch 1: 20, 22).
        self.assertAlmostEqual(table["curves"]["a"]["1"]["auc@20"], 21.0)
        self.assertAlmostEqual(table["curves"]["a"]["0"]["rot_med_deg"], 9.0)
        with open(os.path.join(self.out, "curves.png"), "rb") as f:
            self.assertEqual(f.read(8), b"\x89PNG\r\n\x1a\n")
        with open(os.path.join(self.out, "table.md")) as f:
            md = f.read()
        self.assertIn("| a | srpose | 2 | 11.00 ± 1.41 |", md)
        self.assertIn("| a | srpose | 2 | 11.00 ± 1.41 |", r.stdout)

    def test_complete_runs_are_skipped_and_stopped_training_resumes(self):
        a = self.config("a")
        argv = ["--configs", a, "--seeds", "0,1", "--srpose", self.fake, "--out", self.out]
        self.assertEqual(self.sweep(*argv).returncode, 0)
        self.assertEqual(len(self.calls()), 4)
        os.remove(self.log)
        r = self.sweep(*argv)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(self.calls(), [])          # nothing rerun
        self.assertIn("a/seed1: trained (skipped)", r.stdout)
        # Interrupted: seed 1 has last.ckpt but no train.done, and no evaluation.
        os.remove(os.path.join(self.out, "a", "seed1", "train.done"))
        os.remove(os.path.join(self.out, "a", "seed1", "eval", "summary.json"))
        r = self.sweep(*argv)
        self.assertEqual(r.returncode, 0, r.stderr)
        calls = self.calls()
        self.assertEqual([c[0] for c in calls], ["train", "eval"])
        self.assertIn("--resume", calls[0])
        self.assertEqual(calls[0][calls[0].index("--resume") + 1],
                         os.path.join(self.out, "a", "seed1", "train", "last.ckpt"))

    def test_signal_stops_without_marking_the_run_done(self):
        slow = self.config("slow")
        p = subprocess.Popen([sys.executable, SWEEP, "--configs", slow, "--srpose", self.fake, "--out", self.out],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        started = self.log + ".started"
        for _ in range(200):
            if os.path.exists(started):
                break
            time.sleep(0.05)
        p.send_signal(signal.SIGTERM)  # the sweep alone: it passes the signal on
        _, err = p.communicate(timeout=30)
        self.assertEqual(p.returncode, 130, err)
        self.assertIn("run slow/seed0 interrupted", err)
        self.assertFalse(os.path.exists(os.path.join(self.out, "slow", "seed0", "train.done")))
        self.assertTrue(os.path.exists(os.path.join(self.out, "slow", "seed0", "train", "last.ckpt")))

    def test_training_stopped_by_its_own_signal_is_not_done(self):
        killed = self.config("killed")
        r = self.sweep("--configs", killed, "--srpose", self.fake, "--out", self.out)
        self.assertEqual(r.returncode, 130, r.stderr)
        self.assertIn("run killed/seed0 was stopped by a signal after 3 steps", r.stderr)
        self.assertFalse(os.path.exists(os.path.join(self.out, "killed", "seed0", "train.done")))
        # Reaching trainer.max_steps also logs "stopped", but is a finished run.
        a = self.config("a")
        r = self.sweep("--configs", a, "--srpose", self.fake, "--out", self.out, "--set", "trainer.max_steps=5")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertTrue(os.path.exists(os.path.join(self.out, "a", "seed0", "train.done")))

    def test_finished_sweep_needs_no_binary(self):
        a = self.config("a")
        self.assertEqual(self.sweep("--configs", a, "--srpose", self.fake, "--out", self.out).returncode, 0)
        r = self.sweep("--configs", a, "--srpose", "/nonexistent/srpose", "--out", self.out)
        self.assertEqual(r.returncode, 0, r.stderr)

    def test_failing_run_stops_the_sweep_naming_it(self):
        a, bad, c = self.config("a"), self.config("bad"), self.config("c")
        r = self.sweep("--configs", a, bad, c, "--srpose", self.fake, "--out", self.out)
        self.assertEqual(r.returncode, 1)
        self.assertIn("run bad/seed0 failed", r.stderr)
        self.assertIn("exited 3", r.stderr)
        self.assertIn("something broke", r.stderr)  # the log's tail
        self.assertFalse(os.path.exists(os.path.join(self.out, "c")))  # stopped, not skipped
        self.assertFalse(os.path.exists(os.path.join(self.out, "table.md")))

    def test_jobs_run_concurrently_and_give_the_same_table(self):
        meet, b = self.config("meet"), self.config("b")
        r = self.sweep("--configs", meet, b, "--seeds", "0,1", "--jobs", "2", "--srpose", self.fake,
                       "--out", self.out)
        self.assertEqual(r.returncode, 0, r.stderr)  # seeds 0 and 1 of "meet" ran at once
        self.assertEqual(sorted(c[0] for c in self.calls()), ["eval"] * 4 + ["train"] * 4)
        serial = os.path.join(self.dir, "serial")
        for seed in ("0", "1"):  # one at a time the "meet" runs would wait for each other
            open(self.log + ".meet" + seed, "w").close()
        r = self.sweep("--configs", meet, b, "--seeds", "0,1", "--srpose", self.fake, "--out", serial)
        self.assertEqual(r.returncode, 0, r.stderr)
        with open(os.path.join(self.out, "table.json")) as f, open(os.path.join(serial, "table.json")) as g:
            self.assertEqual(json.load(f)["rows"], json.load(g)["rows"])

    def test_jobs_stop_at_a_failure_naming_it(self):
        runs = [self.config(n) for n in ("bad", "a", "c", "d")]
        r = self.sweep("--configs", *runs, "--jobs", "2", "--srpose", self.fake, "--out", self.out)
        self.assertEqual(r.returncode, 1)
        self.assertIn("run bad/seed0 failed", r.stderr)
        self.assertFalse(os.path.exists(os.path.join(self.out, "d")))  # never started
        self.assertFalse(os.path.exists(os.path.join(self.out, "table.md")))
        self.assertEqual(self.sweep("--configs", *runs, "--jobs", "0", "--out", self.out).returncode, 2)

    def test_dataset_without_eval_loader_scores_best_validation_epoch(self):
        kp = self.config("kp_study")
        r = self.sweep("--configs", kp, "--seeds", "0", "--srpose", self.fake, "--out", self.out)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual([c[0] for c in self.calls()], ["train"])  # no srpose eval
        with open(os.path.join(self.out, "kp_study", "seed0", "eval", "summary.json")) as f:
            summary = json.load(f)
        # AUC@20 20 at epochs 1 and 2: best.ckpt is the first (strictly higher replaces).
        self.assertIn("epoch 1", summary["source"])
        self.assertEqual(summary["rows"][0]["metrics"]["rot_med_deg"], 7.0)
        self.assertEqual(summary["rows"][0]["metrics"]["t_med_m"], 0.25)

    def test_bad_arguments_exit_2_with_one_line(self):
        a = self.config("a")
        cases = [
            ["--configs", os.path.join(self.dir, "missing.yaml"), "--out", self.out],
            ["--configs", a, "--out", self.out, "--bogus"],
            ["--configs", a, "--out", self.out, "--seeds", "0,x"],
            ["--configs", a, "--out", self.out, "--set", "novalue"],
            ["--configs", a, a, "--out", self.out],
            ["--configs", a],
            ["--configs", a, "--out", self.out, "--srpose", "/nonexistent/srpose"],
        ]
        for argv in cases:
            r = self.sweep(*argv)
            self.assertEqual(r.returncode, 2, argv)
            self.assertEqual(len(r.stderr.strip().splitlines()), 1, r.stderr)
            self.assertTrue(r.stderr.startswith("sweep: error: "), r.stderr)

    def test_mean_std_and_resolved_data_name(self):
        self.assertEqual(sweep.mean_std([]), (None, None))
        self.assertEqual(sweep.mean_std([3.0]), (3.0, 0.0))
        self.assertEqual(sweep.mean_std([1.0, None, 3.0]), (2.0, 2 ** 0.5))
        path = os.path.join(self.dir, "config.yaml")
        with open(path, "w") as f:
            f.write("detector:\n  name: sift\ndata:\n  root: \"\"\n  name: megadepth\n")
        self.assertEqual(sweep.resolved_data_name(path), "megadepth")


if __name__ == "__main__":
    unittest.main()
