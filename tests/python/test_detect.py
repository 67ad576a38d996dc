"""srpose.detect and srpose.Detector: the features `srpose detect` writes, exactly."""
import numpy as np
import pytest

import srpose
from conftest import cli_error, run_cli


def cli_features(work, image, *flags):
    out = work / "detect.npz"
    run_cli("detect", "--image", image, "--out", out, *flags)
    with np.load(out) as z:
        return {k: z[k] for k in z.files}


@pytest.mark.parametrize("name, use_checkpoint, options", [
    ("superpoint", True, {"max_keypoints": 256, "resize": "none"}),
    ("sift", False, {"max_keypoints": 100, "root_sift": True}),
    ("orb", False, {"max_keypoints": 80}),
])
def test_detect_equals_cli(parity_ckpt, pair, work, name, use_checkpoint, options):
    checkpoint = parity_ckpt if use_checkpoint else None
    feats = srpose.detect(pair[0], detector=name, checkpoint=checkpoint, **options)
    flags = ["--detector", name, "--max-keypoints", options["max_keypoints"]]
    flags += ["--checkpoint", parity_ckpt] if use_checkpoint else []
    flags += ["--resize", options["resize"]] if "resize" in options else []
    flags += ["--set", "detector.root_sift=true"] if options.get("root_sift") else []
    cli = cli_features(work, pair[0], *flags)
    for key in ("keypoints", "scores", "descriptors"):
        assert feats[key].dtype == np.float32
        np.testing.assert_array_equal(feats[key], cli[key], err_msg=key)
    assert feats["keypoints"].shape[0] <= options["max_keypoints"]
    np.testing.assert_array_equal(feats["image_size"], [320, 240])


def test_detector_is_reusable_and_reports_itself(parity_ckpt, pair):
    detector = srpose.Detector("superpoint", parity_ckpt, max_keypoints=128)
    assert detector.name == "superpoint" and detector.descriptor_dim == 256
    assert detector.options["max_keypoints"] == 128
    first, again = detector.detect(pair[0]), detector.detect(srpose.read_image(pair[0]))
    np.testing.assert_array_equal(first["descriptors"], again["descriptors"])


def test_bad_detectors_are_refused(pair):
    with pytest.raises(srpose.Error) as e:
        srpose.detect(pair[0], detector="superpoint")
    assert str(e.value) == cli_error("detect", "--image", pair[0], "--out", "/tmp/unused.npz")
    with pytest.raises(srpose.Error, match="detector.name"):
        srpose.detect(pair[0], detector="nope")
    with pytest.raises(srpose.Error, match="detector.max_keypoints"):
        srpose.detect(pair[0], detector="sift", max_keypoints=-3)
    with pytest.raises(srpose.Error, match="detector.wat: expected a bool, number, string or list"):
        srpose.detect(pair[0], detector="sift", wat=object())


def test_detectors_lists_the_table_srpose_detect_accepts():
    table = {d["name"]: d for d in srpose.detectors()}
    assert list(table) == ["superpoint", "sift", "orb", "disk", "aliked"]
    assert [table[n]["descriptor_dim"] for n in table] == [256, 128, 256, 128, 128]
    assert [n for n in table if table[n]["needs_weights"]] == ["superpoint", "disk", "aliked"]
    assert [n for n in table if table[n]["bf16"]] == ["superpoint", "disk"]
    assert all(d["summary"] for d in table.values())
