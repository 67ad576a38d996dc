"""srpose.export_features, train, evaluate and load_config write what `srpose data`,
`train`, `eval` and `config` write (timings aside), and refuse what they refuse."""
import csv
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import srpose
from conftest import ROOT, THREADS, cli_error, run_cli

CONFIG = os.path.join(ROOT, "configs", "synthetic_quick.yaml")
# A few small synthetic scene pairs, SIFT features (no weights), a tiny model.
DATA = {"data.synthetic.train_pairs": 8, "data.synthetic.val_pairs": 4,
        "data.synthetic.test_pairs": 4, "detector.max_keypoints": 64}
MODEL = {"model.n_layers": 1, "model.num_heads": 2, "model.d_model": 16,
         "trainer.epochs": 2, "trainer.batch_size": 4, "trainer.log_every": 1,
         "trainer.workers": 1}
TIMINGS = ("pairs_per_s",)


def flags(values):
    out = []
    for key, value in values.items():
        text = ("true" if value else "false") if isinstance(value, bool) else str(value)
        out += ["--set", f"{key}={text}"]
    return out


@pytest.fixture(scope="session")
def exported(work):
    """The synthetic pairs exported by Python and by the CLI, every split."""
    cache = {"cache_dir": str(work / "cache")}
    for split in ("train", "val", "test"):
        counts = srpose.export_features(CONFIG, work / "py_features", split=split,
                                        set={**DATA, **cache}, progress=False)
        assert counts == {"written": DATA[f"data.synthetic.{split}_pairs"], "kept": 0}
        run_cli("data", "--config", CONFIG, *flags({**DATA, **cache}), "--split", split,
                "--export-features", work / "cli_features", "--no-progress")
    return work / "py_features", work / "cli_features"


def test_export_features_equals_cli(exported):
    py, cli = exported
    for split in ("train", "val", "test"):
        names = sorted(os.listdir(py / split))
        assert names == sorted(os.listdir(cli / split)) and len(names) > 0
        for name in names:
            assert (py / split / name).read_bytes() == (cli / split / name).read_bytes()
    again = srpose.export_features(CONFIG, py, split="test", set={**DATA, "cache_dir": str(py / "c")},
                                   progress=False)
    assert again == {"written": 0, "kept": 4}  # a finished export resumes by skipping


def metrics_rows(run):
    with open(run / "metrics.csv") as f:
        return [{k: v for k, v in row.items() if k not in TIMINGS} for row in csv.DictReader(f)]


@pytest.fixture(scope="session")
def trained(exported, work):
    features = {"data.name": "features", "data.root": str(exported[0])}
    run = srpose.train(CONFIG, set={**features, **MODEL}, out=work / "py_run", threads=1,
                       progress=False)
    run_cli("train", "--config", CONFIG, *flags({**features, **MODEL}), "--out", work / "cli_run",
            "--threads", "1", "--no-progress")
    return run, work / "py_run", work / "cli_run", features


def test_train_equals_cli(trained):
    run, py, cli, _ = trained
    assert run.steps == 4 and not run.interrupted and run.out_dir == str(py)
    assert run.last_checkpoint == str(py / "last.ckpt") and os.path.exists(run.curves_png)
    assert sorted(os.listdir(py)) == sorted(os.listdir(cli))
    rows = metrics_rows(py)
    assert len(rows) >= 4 and rows == metrics_rows(cli)
    assert (py / "config.yaml").read_text() == (cli / "config.yaml").read_text()


def records(folder):
    rows = [json.loads(line) for line in (folder / "results.jsonl").read_text().splitlines()]
    return [{k: v for k, v in r.items() if not k.endswith("_ms")} for r in rows]


def test_evaluate_equals_cli(trained, work):
    run, _, _, features = trained
    table = srpose.evaluate(CONFIG, checkpoint=run.last_checkpoint, methods=["srpose"],
                            split="test", limit=3, out=work / "py_eval", set=features,
                            threads=THREADS, progress=False)
    run_cli("eval", "--config", CONFIG, *flags(features), "--checkpoint", run.last_checkpoint, "--method", "srpose",
            "--split", "test", "--limit", "3", "--out", work / "cli_eval", "--no-progress")
    assert records(work / "py_eval") == records(work / "cli_eval") and len(records(work / "py_eval")) == 3
    assert table.rows[0]["method"] == "srpose" and table.rows[0]["pairs"] == 3
    with open(work / "cli_eval" / "summary.json") as f:
        cli_summary = json.load(f)
    for summary in (table.summary, cli_summary):
        for row in summary["rows"]:
            row.pop("times_ms")
    assert table.summary == cli_summary and table.summary["dataset"] == "features"
    assert table.rows[0]["metrics"] == table.summary["rows"][0]["metrics"]
    assert "srpose" in table.markdown and table.out_dir == str(work / "py_eval")
    with pytest.raises(srpose.Error) as e:
        srpose.evaluate(CONFIG, methods="srpose,nope", set=features, out=work / "bad_eval")
    # methods= is the config key eval.methods, as --set sets it.
    assert str(e.value) == cli_error("eval", "--config", CONFIG, *flags(features),
                                     "--set", "eval.methods=srpose,nope", "--out", work / "bad_eval")


def test_evaluate_srpose_and_a_baseline_on_rendered_pairs(trained, work):
    run = trained[0]
    rendered = {**DATA, "cache_dir": str(work / "cache")}
    table = srpose.evaluate(CONFIG, checkpoint=run.last_checkpoint,
                            methods=["srpose", "sift-ransac"], limit=2, out=work / "py_eval2",
                            set=rendered, threads=THREADS, progress=False)
    run_cli("eval", "--config", CONFIG, *flags(rendered), "--checkpoint", run.last_checkpoint,
            "--method", "srpose,sift-ransac", "--limit", "2", "--out", work / "cli_eval2",
            "--no-progress")
    assert records(work / "py_eval2") == records(work / "cli_eval2")
    assert [r["method"] for r in table.rows] == ["srpose", "sift-ransac"]
    assert all(r["pairs"] == 2 for r in table.rows)


def yaml1_2(value):
    """PyYAML reads YAML 1.1, where 1e-08 (no dot) is a string; srpose writes YAML 1.2."""
    if isinstance(value, dict):
        return {k: yaml1_2(v) for k, v in value.items()}
    if isinstance(value, str):
        try:
            return float(value) if value.lower() not in ("nan", "inf", "infinity") else value
        except ValueError:
            return value
    return value


def test_load_config_equals_config_command():
    config = srpose.load_config(CONFIG, set={"model.n_layers": 1, "trainer.lr": 2e-4})
    assert config["model"]["n_layers"] == 1 and config["trainer"]["lr"] == 2e-4
    assert config["detector"]["name"] == "sift" and config["detector"]["root_sift"] is True
    yaml = pytest.importorskip("yaml")
    printed = run_cli("config", "--config", CONFIG, "--set", "model.n_layers=1",
                      "--set", "trainer.lr=2e-4").stdout
    assert config == yaml1_2(yaml.safe_load(printed))
    with pytest.raises(srpose.Error) as e:
        srpose.load_config(CONFIG, set={"model.nope": 1})
    assert str(e.value) == cli_error("config", "--config", CONFIG, "--set", "model.nope=1")


def test_build_info_matches_version():
    info = srpose.build_info()
    assert srpose.__version__ == info["srpose_version"]
    printed = run_cli("--version").stdout
    assert info["srpose_version"] in printed and info["libtorch_version"] in printed
    assert isinstance(info["cuda_compiled"], bool) and isinstance(info["gpus"], list)


def test_build_info_names_the_malloc_python_runs_on():
    printed = run_cli("--version").stdout
    linked = next(line[len("malloc: "):] for line in printed.splitlines()
                  if line.startswith("malloc: "))
    if not os.environ.get("LD_PRELOAD"):  # Python's own heap: glibc's
        assert "libc.so" in srpose.build_info()["malloc_library"]
    if "tcmalloc" not in linked:
        pytest.skip(f"the executables run on {linked}")
    # Preloaded, as the README says for training from Python: the module runs on it too.
    code = "import srpose; print(srpose.build_info()['malloc_library'])"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ, "LD_PRELOAD": linked}, check=True)
    assert done.stdout.strip() == linked


def test_pictures_round_trip(pair, work, estimator):
    from conftest import K_ARRAY
    pose = estimator.estimate(*pair, K_ARRAY, K_ARRAY)
    picture = srpose.draw_epipolar_lines(*pair, K_ARRAY, K_ARRAY, pose)
    assert picture.dtype == np.uint8 and picture.shape == (240, 640, 3)
    srpose.write_image(work / "epipolar.png", picture)
    np.testing.assert_array_equal(srpose.read_image(work / "epipolar.png"), picture)
    with pytest.raises(srpose.Error, match="cannot encode"):
        srpose.write_image(work / "x.nope", picture)
