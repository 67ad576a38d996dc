"""srpose.PoseEstimator: each call equals its `srpose infer` counterpart, the parity
fixture through a LightGlue-style dict, threads, and bad inputs refused with the CLI's line."""
import json
import os
import sys
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import srpose
from conftest import (DATA, K, K_ARRAY, SERVE_FLAGS, cli_error, evil_checkpoint,
                      import_matching_torch, run_cli)


def cli_pose(parity_ckpt, a, b):
    done = run_cli("infer", "--checkpoint", parity_ckpt, "--image0", a, "--image1", b,
                   "--K0", K, "--K1", K, *SERVE_FLAGS, "--json")
    result = json.loads(done.stdout.strip().splitlines()[-1])
    pose = result["poses"][0]
    return np.array(pose["rotation"]), np.array(pose["translation"]), result


def test_estimate_equals_infer(parity_ckpt, pair, estimator):
    pose = estimator.estimate(*pair, K_ARRAY, K_ARRAY)
    R, t, cli = cli_pose(parity_ckpt, *pair)
    assert pose.valid and pose.reason == ""
    np.testing.assert_allclose(pose.R, R, atol=1e-6, rtol=0)
    np.testing.assert_allclose(pose.t, t, atol=1e-6, rtol=0)
    assert (pose.num_keypoints0, pose.num_keypoints1) == (cli["num_keypoints0"], cli["num_keypoints1"])
    assert pose.keypoints0.shape == (pose.num_keypoints0, 2) and pose.keypoints0.dtype == np.float32
    assert set(pose.timings) == {"decode_ms", "detect_ms", "regress_ms"}
    assert abs(np.linalg.det(pose.R) - 1) < 1e-6  # a rotation (the model computes in float32)


def test_arrays_tensors_and_paths_give_one_answer(pair, estimator):
    from_files = estimator.estimate(*pair, K_ARRAY, K_ARRAY)
    a, b = srpose.read_image(pair[0]), srpose.read_image(pair[1])
    from_arrays = estimator.estimate(a, b, (300, 310, 160, 120), K_ARRAY.tolist())
    np.testing.assert_array_equal(from_arrays.R, from_files.R)
    np.testing.assert_array_equal(from_arrays.t, from_files.t)
    torch = import_matching_torch()
    from_tensors = estimator.estimate(torch.from_numpy(a), torch.from_numpy(b),
                                      torch.tensor(K_ARRAY), torch.tensor(K_ARRAY))
    np.testing.assert_array_equal(from_tensors.R, from_files.R)


def test_estimate_batch_equals_infer_pairs(parity_ckpt, pair, estimator, work):
    a, b = pair
    rows = [{"image0": a, "image1": b, "K0": K_ARRAY.tolist(), "K1": K_ARRAY.tolist()},
            {"image0": b, "image1": a, "K0": K_ARRAY.tolist(), "K1": K_ARRAY.tolist()}]
    jsonl = work / "pairs.jsonl"
    jsonl.write_text("".join(json.dumps(r) + "\n" for r in rows))
    out = work / "poses.jsonl"
    run_cli("infer", "--checkpoint", parity_ckpt, "--pairs", jsonl, "--out", out, *SERVE_FLAGS,
            "--no-progress")
    cli = [json.loads(line) for line in out.read_text().splitlines()]
    poses = estimator.estimate_batch(rows + rows[:1], lookahead=1)
    assert len(poses) == 3
    for pose, line in zip(poses, cli + cli[:1]):
        np.testing.assert_allclose(pose.R, line["rotation"], atol=1e-6, rtol=0)
        np.testing.assert_allclose(pose.t, line["translation"], atol=1e-6, rtol=0)
    # The third pair's images were read and detected for the first two.
    assert poses[2].timings["decode_ms"] == 0 and poses[2].timings["detect_ms"] == 0
    assert poses[0].timings["detect_ms"] > 0


def test_estimate_batch_skips_bad_pairs(pair, estimator):
    good = {"image0": pair[0], "image1": pair[1], "K0": K_ARRAY, "K1": K_ARRAY}
    bad = dict(good, image1="/nonexistent.png", name="broken")
    poses = estimator.estimate_batch([good, bad], skip_bad=True)
    assert poses[0].valid and not poses[1].valid and poses[1].refused
    assert poses[1].reason.startswith("broken: ")
    with pytest.raises(srpose.Error, match="^broken: "):
        estimator.estimate_batch([good, bad])


def test_lightglue_dict_gives_the_parity_output(parity_ckpt, work):
    z = np.load(os.path.join(DATA, "parity_small_io.npz"))
    est = srpose.PoseEstimator(parity_ckpt)
    feats0 = {"keypoints": z["keypoints0"], "descriptors": z["descriptors0"]}  # [1, N, .]
    feats1 = {"keypoints": z["keypoints1"], "descriptors": z["descriptors1"]}
    pose = est.regress(feats0, feats1, z["intrinsics0"][0], z["intrinsics1"][0])
    np.testing.assert_allclose(pose.R, z["rotation"][0], atol=1e-5, rtol=0)
    np.testing.assert_allclose(pose.t, z["translation"][0], atol=1e-5, rtol=0)
    done = run_cli("infer", "--checkpoint", parity_ckpt, "--features",
                   os.path.join(DATA, "parity_small_io.npz"), "--json")
    cli = json.loads(done.stdout.strip().splitlines()[-1])["poses"][0]
    np.testing.assert_allclose(pose.R, cli["rotation"], atol=1e-6, rtol=0)
    np.testing.assert_allclose(pose.t, cli["translation"], atol=1e-6, rtol=0)
    np.testing.assert_array_equal(pose.keypoints0, z["keypoints0"][0])


def test_threads_get_the_single_thread_answers(pair, estimator):
    a, b = pair
    jobs = [(a, b), (b, a)] * 3
    alone = [estimator.estimate(x, y, K_ARRAY, K_ARRAY) for x, y in jobs]
    with ThreadPoolExecutor(4) as pool:
        together = list(pool.map(lambda p: estimator.estimate(*p, K_ARRAY, K_ARRAY), jobs))
    for one, many in zip(alone, together):
        np.testing.assert_array_equal(one.keypoints0, many.keypoints0)
        np.testing.assert_allclose(one.R, many.R, atol=1e-6, rtol=0)
        np.testing.assert_allclose(one.t, many.t, atol=1e-6, rtol=0)


def test_estimate_releases_the_gil(pair, estimator):
    ticks, done = [0], threading.Event()

    def count():
        while not done.is_set():
            ticks[0] += 1

    # With a long switch interval the counter gets the GIL only when the main thread lets
    # it go: inside estimate, if the binding releases it.
    interval = sys.getswitchinterval()
    sys.setswitchinterval(0.5)
    counter = threading.Thread(target=count)
    try:
        counter.start()
        before = ticks[0]
        estimator.estimate(*pair, K_ARRAY, K_ARRAY)
        during = ticks[0] - before
    finally:
        done.set()
        counter.join()
        sys.setswitchinterval(interval)
    assert during > 1000  # the counter ran while the pose was computed


def test_detector_overrides_keep_the_recorded_detector(parity_ckpt, pair):
    est = srpose.PoseEstimator(parity_ckpt, max_keypoints=64)
    assert est.detector["name"] == "superpoint" and est.detector["max_keypoints"] == 64
    assert est.descriptor_dim == 256 and not est.object_task
    pose = est.estimate(*pair, K_ARRAY, K_ARRAY)
    assert pose.num_keypoints0 <= 64 and pose.num_keypoints1 <= 64
    with pytest.raises(srpose.Error, match="detector.nope"):
        srpose.PoseEstimator(parity_ckpt, nope=1)
    with pytest.raises(srpose.Error, match="detector.max_keypoints"):
        srpose.PoseEstimator(parity_ckpt, max_keypoints="many")


def test_bad_inputs_raise_the_cli_line(parity_ckpt, pair, estimator, work):
    assert issubclass(srpose.Error, ValueError)
    a, b = pair
    missing = str(work / "missing.png")
    with pytest.raises(srpose.Error) as e:
        estimator.estimate(missing, b, K_ARRAY, K_ARRAY)
    assert str(e.value) == cli_error("infer", "--checkpoint", parity_ckpt, "--image0", missing,
                                     "--image1", b, "--K0", K, "--K1", K)
    evil = evil_checkpoint(str(work / "evil.ckpt"), work / "MARKER")
    with pytest.raises(srpose.Error) as e:
        srpose.PoseEstimator(evil)
    assert str(e.value) == cli_error("infer", "--checkpoint", evil, "--image0", a, "--image1", b,
                                     "--K0", K, "--K1", K)
    assert "refused pickle global posix.system" in str(e.value)
    assert not (work / "MARKER").exists()
    with pytest.raises(srpose.Error) as e:
        srpose.PoseEstimator(str(work / "none.ckpt"))
    assert str(e.value) == cli_error("infer", "--checkpoint", work / "none.ckpt", "--features", "x")


@pytest.mark.parametrize("image0, K0, message", [
    (np.zeros((240, 320), np.float32), K_ARRAY,
     r"image0: expected a file path or an HxW, HxWx3 \(BGR\) or HxWx4 \(BGRA\) uint8 or uint16 "
     r"array, got float32 array of shape \(240, 320\)"),
    (np.zeros((240, 320, 2), np.uint8), K_ARRAY, r"got uint8 array of shape \(240, 320, 2\)"),
    (np.zeros((1, 1), np.uint8), K_ARRAY, "image0"),
    (None, np.eye(2), r"K0: expected a 3x3 matrix or \(fx, fy, cx, cy\), got shape \(2, 2\)"),
    (None, "intrinsics", r"K0: expected a 3x3 matrix or \(fx, fy, cx, cy\), got <U10"),
    (None, np.full((3, 3), np.nan), "K0"),
])
def test_bad_arrays_are_refused(pair, estimator, image0, K0, message):
    with pytest.raises(srpose.Error, match=message):
        estimator.estimate(pair[0] if image0 is None else image0, pair[1], K0, K_ARRAY)


def test_bad_features_and_boxes_are_refused(estimator):
    z = np.load(os.path.join(DATA, "parity_small_io.npz"))
    good = {"keypoints": z["keypoints0"][0], "descriptors": z["descriptors0"][0]}
    K0 = z["intrinsics0"][0]
    cases = [
        ({"keypoints": good["keypoints"]}, "feats0: descriptors is missing"),
        (dict(good, keypoints=good["keypoints"].astype(np.int32)), r"feats0.keypoints: expected an \[N, 2\] float array, got int32"),
        (dict(good, descriptors=good["descriptors"][:10]), "feats0: 300 keypoints but 10 descriptors"),
        (dict(good, descriptors=good["descriptors"][:, :128]), "128"),
        ([1, 2], "feats0: expected a dict"),
    ]
    for feats0, message in cases:
        with pytest.raises(srpose.Error, match=message):
            estimator.regress(feats0, good, K0, K0)
    with pytest.raises(srpose.Error, match="box"):
        estimator.regress(good, good, K0, K0, bbox0=(0, 0, 10, 10))
