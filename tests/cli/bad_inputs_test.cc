// Bad input at every entry point (the srpose subcommands and the converter scripts): each
// case must end with exit status 1 or 2 (or 0 where the input is valid but unusual) and
// exactly one line on stderr that names the input and the reason, never a signal, a
// LibTorch stack trace or a partial output file. docs/RELIABILITY.md lists the same table
// (SRPOSE_RELIABILITY_TABLE=FILE makes this test write it, with the lines actually seen).
#include <gtest/gtest.h>
#include <torch/serialize.h>
#include <torch/torch.h>
#include <zlib.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <opencv2/imgcodecs.hpp>

#include "srpose/core/npz.h"
#include "srpose/core/zip.h"
#include "srpose/model/checkpoint.h"
#include "testing/testing.h"

namespace srpose {
namespace {

namespace fs = std::filesystem;

struct Case {
  std::string name;      // short id, also the row key in docs/RELIABILITY.md
  std::string entry;     // the command line after "srpose " (or a script), $D = fixture folder
  std::string expected;  // fragment of the stderr line (the reason)
  int status = 1;        // expected exit status
  std::string output;    // a file the command must not leave behind ($D-relative), or ""
  std::string input;     // what is wrong, for the table
};

std::string Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

void Spit(const std::string& path, const std::string& bytes) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream(path, std::ios::binary) << bytes;
}

std::string Replace(std::string s, const std::string& from, const std::string& to) {
  for (size_t at = s.find(from); at != std::string::npos; at = s.find(from, at + to.size())) {
    s.replace(at, from.size(), to);
  }
  return s;
}

// A PNG whose header claims width x height (IHDR patched, CRC recomputed), no real data.
std::string PngClaiming(const std::string& small_png, uint32_t width, uint32_t height) {
  std::string png = small_png;
  for (int i = 0; i < 4; ++i) {
    png[16 + i] = static_cast<char>(width >> (24 - 8 * i));
    png[20 + i] = static_cast<char>(height >> (24 - 8 * i));
  }
  const uint32_t crc = ::crc32(0, reinterpret_cast<const Bytef*>(png.data() + 12), 17);
  for (int i = 0; i < 4; ++i) png[29 + i] = static_cast<char>(crc >> (24 - 8 * i));
  return png.substr(0, 33 + 64);
}

Checkpoint TinyCheckpoint(const std::string& task, int d_model) {
  Checkpoint ck;
  ck.model.task = task;
  ck.model.n_layers = 1;
  ck.model.num_heads = 2;
  ck.model.d_model = d_model;
  ck.model.descriptor_dim = 128;
  ck.features = "sift";
  torch::manual_seed(0);
  SRPose model(ck.model, 128);
  ck.model_state = StateDict(*model);
  return ck;
}

NpzArrays Features(int keypoints) {
  torch::manual_seed(1);
  const auto K = torch::tensor({500.f, 0.f, 320.f, 0.f, 500.f, 240.f, 0.f, 0.f, 1.f}).view({3, 3});
  return {{"keypoints0", FromTensor(torch::rand({keypoints, 2}) * 400)},
          {"keypoints1", FromTensor(torch::rand({keypoints, 2}) * 400)},
          {"descriptors0", FromTensor(torch::randn({keypoints, 128}))},
          {"descriptors1", FromTensor(torch::randn({keypoints, 128}))},
          {"intrinsics0", FromTensor(K)},
          {"intrinsics1", FromTensor(K)}};
}

void WriteFixtures(const std::string& d) {
  cv::Mat textured(96, 128, CV_8UC3), gray16(96, 128, CV_16UC1), half(96, 128, CV_8UC3);
  cv::theRNG().state = 7;
  cv::randu(textured, cv::Scalar::all(0), cv::Scalar::all(255));
  cv::randu(gray16, cv::Scalar::all(0), cv::Scalar::all(65535));
  half.setTo(cv::Scalar::all(128));
  textured(cv::Rect(0, 0, 64, 96)).copyTo(half(cv::Rect(0, 0, 64, 96)));
  cv::imwrite(d + "/textured.png", textured);
  cv::imwrite(d + "/gray16.png", gray16);
  cv::imwrite(d + "/half.png", half);
  cv::imwrite(d + "/flat.png", cv::Mat(96, 128, CV_8UC3, cv::Scalar::all(90)));
  cv::imwrite(d + "/one.png", cv::Mat(1, 1, CV_8UC3, cv::Scalar::all(90)));
  const std::string png = Slurp(d + "/textured.png");
  Spit(d + "/truncated.png", png.substr(0, png.size() / 2));
  Spit(d + "/huge.png", PngClaiming(png, 100000, 100000));
  Spit(d + "/notimage.png", "this is text, not a picture\n");
  Spit(d + "/empty.png", "");

  SaveCheckpoint(TinyCheckpoint("scene", 16), d + "/scene.ckpt");
  SaveCheckpoint(TinyCheckpoint("object", 16), d + "/object.ckpt");
  Checkpoint other = TinyCheckpoint("scene", 16);
  other.model_state = TinyCheckpoint("scene", 32).model_state;  // weights of another width
  SaveCheckpoint(other, d + "/other_arch.ckpt");
  const std::string ck = Slurp(d + "/scene.ckpt");
  Spit(d + "/truncated.ckpt", ck.substr(0, ck.size() * 2 / 3));
  Spit(d + "/text.ckpt", "model: not a checkpoint\n");
  Spit(d + "/empty.ckpt", "");
  // A torch.save-style zip that is a checkpoint of nothing srpose knows.
  Spit(d + "/foreign.ckpt", [] {
    const auto bytes = torch::pickle_save(c10::IValue(torch::zeros({2})));
    return std::string(bytes.begin(), bytes.end());
  }());

  // A pickle that would run os.system("touch $D/MARKER"): as a torch archive (checkpoints,
  // weights) and bare (scene info, HO3D meta).
  const std::string touch = "touch " + d + "/MARKER";
  std::string pkl = std::string("\x80\x02", 2) + "cposix\nsystem\nX";
  for (int i = 0; i < 4; ++i) pkl += static_cast<char>(touch.size() >> (8 * i));
  pkl += touch + "\x85R.";
  Spit(d + "/evil.ckpt", SerializeZip({{"evil/data.pkl", pkl}, {"evil/version", "3\n"}}, false));
  Spit(d + "/evil_md/s.npz", pkl);
  Spit(d + "/evil_ho3d/train/S/meta/0000.pkl", pkl);

  WriteNpz(d + "/good.npz", Features(40));
  auto edited = [&](const std::string& name, const std::function<void(NpzArrays*)>& edit) {
    NpzArrays a = Features(40);
    edit(&a);
    WriteNpz(d + "/" + name + ".npz", a);
  };
  edited("wrong_key", [](NpzArrays* a) { a->erase("keypoints1"); });
  edited("wrong_dtype", [](NpzArrays* a) {
    (*a)["keypoints0"] = FromTensor(torch::zeros({40, 2}, torch::kInt64));
  });
  edited("wrong_shape", [](NpzArrays* a) {
    (*a)["descriptors0"] = FromTensor(torch::zeros({40, 64}));
  });
  edited("nan", [](NpzArrays* a) {
    auto k = ToTensor(a->at("keypoints1"), "k");
    k[3][0] = NAN;
    (*a)["keypoints1"] = FromTensor(k);
  });
  edited("inf_K", [](NpzArrays* a) {
    auto k = ToTensor(a->at("intrinsics0"), "k");
    k[0][0] = INFINITY;
    (*a)["intrinsics0"] = FromTensor(k);
  });
  edited("singular_K", [](NpzArrays* a) {
    (*a)["intrinsics1"] = FromTensor(torch::zeros({3, 3}));
  });
  edited("zero_keypoints", [](NpzArrays* a) {
    (*a)["keypoints0"] = FromTensor(torch::zeros({0, 2}));
    (*a)["descriptors0"] = FromTensor(torch::zeros({0, 128}));
  });
  const std::string npz = Slurp(d + "/good.npz");
  Spit(d + "/truncated.npz", npz.substr(0, npz.size() - 100));
  Spit(d + "/text.npz", "keypoints0 = [1, 2]\n");

  Spit(d + "/cfg/unknown_key.yaml", "model:\n  n_layerz: 2\n");
  Spit(d + "/cfg/wrong_type.yaml", "model:\n  n_layers: two\n");
  Spit(d + "/cfg/negative.yaml", "detector:\n  max_keypoints: -5\n");
  Spit(d + "/cfg/negative_batch.yaml", "trainer:\n  batch_size: -1\n");
  Spit(d + "/cfg/cycle_a.yaml", "base: cycle_b.yaml\n");
  Spit(d + "/cfg/cycle_b.yaml", "base: cycle_a.yaml\n");
  Spit(d + "/cfg/bad_yaml.yaml", "model: [1, 2\n");
  Spit(d + "/cfg/list.yaml", "- 1\n- 2\n");
  Spit(d + "/cfg/empty_name.yaml", "data:\n  name: nonsense\n");
  Spit(d + "/afile", "a regular file, used as a folder below\n");
  Spit(d + "/mdidx/s.npz", "not a pickle\n");

  // A map-free scene with a NaN translation, an empty ScanNet root and a MegaDepth scene
  // whose second pose is a scaled rotation.
  const std::string scene = d + "/mapfree/test/s00000";
  Spit(scene + "/intrinsics.txt",
       "seq0/frame_00000.jpg 590 591 269.5 359.5 540 720\n"
       "seq1/frame_00001.jpg 590 591 269.5 359.5 540 720\n");
  Spit(scene + "/poses.txt",
       "seq0/frame_00000.jpg 1 0 0 0 0 0 0\nseq1/frame_00001.jpg 1 0 0 0 nan 0 0\n");
  fs::create_directories(d + "/scannet_empty");
  fs::create_directories(d + "/megadepth_bad");
  Spit(d + "/megadepth_bad/megadepth_test_1500_scene_info/megadepth_test_1500.txt", "s0\n");
  Spit(d + "/megadepth_bad/megadepth_test_1500_scene_info/s0.json",
       R"({"image_paths": ["a.jpg", "b.jpg"], "depth_paths": [null, null],
           "intrinsics": [[500,0,320,0,500,240,0,0,1], [500,0,320,0,500,240,0,0,1]],
           "poses": [[1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1], [2,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]],
           "pair_infos": [[0, 1, 0.5]]})");
}

const char* kTrainTiny =
    " --no-progress --threads 1 --set data.name=synthetic_keypoints data.keypoints.num_keypoints=16"
    " data.keypoints.descriptor_dim=16 data.keypoints.num_points=40 data.keypoints.train_pairs=8"
    " data.keypoints.val_pairs=2 model.n_layers=1 model.num_heads=2 model.d_model=16"
    " trainer.workers=1 trainer.batch_size=2 trainer.epochs=1";

std::string Py(const std::string& script) {
  return "/usr/bin/python3 " + testing::SourceDir() + "/scripts/" + script;
}

std::vector<Case> Cases() {
  const std::string infer = "infer --checkpoint $D/scene.ckpt --detector sift --json ";
  const std::string K = " --K0 500,500,64,48 --K1 500,500,64,48";
  const std::string pair = infer + "--image0 $D/textured.png --image1 $D/textured.png";
  const std::string feats = "infer --checkpoint $D/scene.ckpt --json --features ";
  const std::string obj =
      "infer --checkpoint $D/object.ckpt --detector sift --json "
      "--image0 $D/half.png --image1 $D/textured.png" +
      K;
  const std::string detect = "detect --detector sift --image ";
  return {
      // Images (infer through the C++ API, detect).
      {"image_missing", infer + "--image0 $D/nope.png --image1 $D/textured.png" + K,
       "nope.png: no such image file", 1, "", "missing image file"},
      {"image_empty", detect + "$D/empty.png --out $D/o.npz", "empty.png: empty image file", 1,
       "o.npz", "empty image file"},
      {"image_truncated", detect + "$D/truncated.png --out $D/o.npz",
       "truncated.png: cannot decode", 1, "o.npz", "truncated PNG"},
      {"image_not_an_image", infer + "--image0 $D/notimage.png --image1 $D/textured.png" + K,
       "notimage.png: cannot decode", 1, "", "text file named .png"},
      {"image_1x1", detect + "$D/one.png --out $D/o.npz", "one.png: image is 1x1", 1, "o.npz",
       "1x1 image"},
      {"image_huge", detect + "$D/huge.png --out $D/o.npz", "huge.png: cannot decode", 1, "o.npz",
       "PNG header claiming 100000x100000 pixels"},
      {"image_16bit", detect + "$D/gray16.png --out $D/o16.npz", "", 0, "",
       "16-bit gray PNG (valid: detected)"},
      {"image_flat", pair.substr(0, pair.find("--image1")) + "--image1 $D/flat.png" + K,
       "no keypoints in image 1", 1, "", "flat image: zero keypoints"},
      // Intrinsics and boxes.
      {"K_nan", pair + " --K0 nan,500,64,48 --K1 500,500,64,48", "K0 contains NaN", 1, "",
       "NaN in --K0"},
      {"K_singular", pair + " --K0 0,500,64,48 --K1 500,500,64,48", "K0 is singular", 1, "",
       "fx = 0 in --K0"},
      {"K_not_numbers", pair + " --K0 a,b,c,d --K1 500,500,64,48", "--K0 a,b,c,d: expected four", 2,
       "", "--K0 not numbers"},
      {"box_outside", obj + " --bbox 500,500,600,600", "lies outside image 0", 1, "",
       "box outside the image"},
      {"box_inverted", obj + " --bbox 60,60,10,10", "is inverted or empty", 1, "", "inverted box"},
      {"box_no_keypoints", obj + " --bbox 100,10,126,90", "no keypoint of image 0 lies inside box0",
       1, "", "box over a flat region (no keypoints inside)"},
      {"box_on_scene_model", pair + K + " --bbox 1,1,50,50", "box0 given to a scene-task", 1, "",
       "box for a scene checkpoint"},
      {"viz_unwritable", pair + K + " --viz $D/afile/pair.png", "afile/pair.png: cannot write", 1,
       "afile/pair.png", "--viz under a regular file"},
      // Feature npz (infer --features).
      {"npz_missing", feats + "$D/none.npz", "none.npz: no such file", 1, "", "missing npz"},
      {"npz_device", feats + "/dev/zero", "/dev/zero: not a regular file", 1, "",
       "a device (endless bytes)"},
      {"npz_not_npz", feats + "$D/text.npz", "text.npz: not", 1, "", "text file named .npz"},
      {"npz_truncated", feats + "$D/truncated.npz", "truncated.npz", 1, "", "truncated npz"},
      {"npz_wrong_key", feats + "$D/wrong_key.npz", "missing array 'keypoints1'", 1, "",
       "npz without keypoints1"},
      {"npz_wrong_dtype", feats + "$D/wrong_dtype.npz", "must be float32 or float64", 1, "",
       "int64 keypoints"},
      {"npz_wrong_shape", feats + "$D/wrong_shape.npz", "wrong_shape.npz: descriptors0", 1, "",
       "64-d descriptors for a 128-d model"},
      {"npz_nan", feats + "$D/nan.npz", "'keypoints1' contains NaN", 1, "", "NaN keypoint"},
      {"npz_inf_K", feats + "$D/inf_K.npz", "'intrinsics0' contains NaN or infinite", 1, "",
       "infinite fx"},
      {"npz_singular_K", feats + "$D/singular_K.npz",
       "singular_K.npz: intrinsics matrix is singular", 1, "", "all-zero K"},
      {"npz_zero_keypoints", feats + "$D/zero_keypoints.npz",
       "zero_keypoints.npz: model input has no keypoints", 1, "", "zero keypoints in view 0"},
      // Checkpoints.
      {"ckpt_missing", "infer --checkpoint $D/none.ckpt --features $D/good.npz",
       "none.ckpt: no such file", 1, "", "missing checkpoint"},
      {"ckpt_empty", "infer --checkpoint $D/empty.ckpt --features $D/good.npz",
       "empty.ckpt: empty file", 1, "", "empty checkpoint"},
      {"ckpt_truncated", "infer --checkpoint $D/truncated.ckpt --features $D/good.npz",
       "truncated.ckpt: not a readable srpose checkpoint", 1, "", "truncated checkpoint"},
      {"ckpt_text",
       "eval --checkpoint $D/text.ckpt --set data.name=synthetic "
       "data.synthetic.test_pairs=2 --out $D/eval_text --no-progress",
       "text.ckpt: not a readable srpose checkpoint", 1, "eval_text/summary.json",
       "text file as checkpoint (eval)"},
      {"ckpt_foreign",
       "bench --what superpoint --checkpoint $D/foreign.ckpt --runs 1 --keypoints 64",
       "foreign.ckpt: not an srpose checkpoint", 1, "", "a torch pickle of a tensor (bench)"},
      {"ckpt_pickle_code", "infer --checkpoint $D/evil.ckpt --features $D/good.npz",
       "evil.ckpt: refused pickle global posix.system", 1, "", "a pickle calling os.system"},
      {"detect_pickle_code",
       "detect --detector superpoint --checkpoint $D/evil.ckpt --image $D/textured.png --out "
       "$D/o.npz",
       "evil.ckpt: refused pickle global posix.system", 1, "o.npz",
       "SuperPoint weights calling os.system"},
      {"train_init_pickle_code",
       "train --init $D/evil.ckpt --out $D/run_evil" + std::string(kTrainTiny),
       "evil.ckpt: refused pickle global posix.system", 1, "run_evil/last.ckpt",
       "--init a pickle calling os.system"},
      {"ckpt_other_arch", "infer --checkpoint $D/other_arch.ckpt --features $D/good.npz",
       "other_arch.ckpt: mis-shaped tensors", 1, "", "weights of another width"},
      {"ckpt_detector_mismatch",
       pair.substr(0, pair.find("--detector")) + "--detector orb " +
           pair.substr(pair.find("--json")) + K,
       "trained on sift features, but the detector is orb", 1, "", "orb detector, sift checkpoint"},
      // Configs.
      {"config_unknown_key", "config --config $D/cfg/unknown_key.yaml", "model.n_layerz: unknown",
       1, "", "unknown key"},
      {"config_wrong_type", "config --config $D/cfg/wrong_type.yaml",
       "model.n_layers: must be an integer", 1, "", "string for an integer"},
      {"config_negative_size",
       "detect --config $D/cfg/negative.yaml --image $D/textured.png "
       "--detector sift --out $D/o.npz",
       "max_keypoints", 1, "o.npz", "max_keypoints: -5"},
      {"config_negative_batch", "train --config $D/cfg/negative_batch.yaml --out $D/run_neg",
       "trainer.batch_size", 1, "run_neg", "trainer.batch_size: -1"},
      {"config_base_cycle", "config --config $D/cfg/cycle_a.yaml", "'base' cycle", 1, "",
       "a base: b, b base: a"},
      {"config_bad_yaml", "config --config $D/cfg/bad_yaml.yaml", "invalid YAML at line", 1, "",
       "unclosed flow list"},
      {"config_not_a_map", "config --config $D/cfg/list.yaml", "top level must be a map", 1, "",
       "a YAML list"},
      {"config_device", "config --config /dev/zero", "/dev/zero: not a regular file", 1, "",
       "a device as config"},
      {"config_missing", "config --config $D/cfg/none.yaml", "none.yaml: cannot open", 1, "",
       "missing config file"},
      {"config_bad_choice", "data --config $D/cfg/empty_name.yaml --check",
       "data.name: must be one of", 1, "", "data.name: nonsense"},
      {"set_no_value", "config --set model.n_layers", "expected key=value", 2, "",
       "--set without ="},
      // Datasets.
      {"data_missing_files", "data --set data.name=scannet data.root=$D/scannet_empty --check",
       "not found", 1, "", "ScanNet root without an index"},
      {"data_non_finite_pose", "data --set data.name=mapfree data.root=$D/mapfree --check",
       "poses.txt: seq1/frame_00001.jpg", 1, "", "NaN translation in map-free poses.txt"},
      {"data_non_rotation", "data --set data.name=megadepth data.root=$D/megadepth_bad --check",
       "not a rotation matrix", 1, "", "MegaDepth pose with a scaled rotation"},
      {"data_out_unwritable",
       "data --set data.name=synthetic data.synthetic.test_pairs=2 --out "
       "$D/afile/pairs.jsonl",
       "afile/pairs.jsonl: cannot write", 1, "afile/pairs.jsonl", "--out under a regular file"},
      // Training.
      {"train_out_unwritable", "train" + std::string(kTrainTiny) + " --out $D/afile/run",
       "afile/run: cannot create the output folder", 1, "afile/run", "--out under a regular file"},
      {"train_resume_missing", "train --resume $D/no_run", "no_run: no such file", 1, "",
       "--resume of a missing run"},
      {"train_resume_truncated", "train --resume $D/truncated.ckpt" + std::string(kTrainTiny),
       "truncated.ckpt: not a readable srpose checkpoint", 1, "", "--resume of a truncated file"},
      {"train_init_foreign",
       "train --init $D/foreign.ckpt --out $D/run_init" + std::string(kTrainTiny),
       "foreign.ckpt: not an srpose checkpoint", 1, "run_init/last.ckpt", "--init a foreign file"},
      // Evaluation and benchmarks.
      {"eval_out_unwritable",
       "eval --method sift-ransac --set data.name=synthetic "
       "data.synthetic.test_pairs=2 --out $D/afile/eval --no-progress",
       "afile/eval", 1, "afile/eval", "--out under a regular file"},
      {"eval_bad_method", "eval --method magic --out $D/eval_magic", "magic", 2, "eval_magic",
       "unknown --method"},
      {"bench_bad_what", "bench --what everything", "everything", 2, "", "unknown --what"},
      {"bench_negative", "bench --what regressor --keypoints -3 --runs 1", "keypoints", 2, "",
       "--keypoints -3"},
      // Converter scripts.
      {"py_official_missing", Py("convert_official_checkpoint.py") + " $D/none.ckpt $D/c.ckpt",
       "none.ckpt: no such file", 1, "c.ckpt", "missing input"},
      {"py_official_text", Py("convert_official_checkpoint.py") + " $D/text.ckpt $D/c.ckpt",
       "text.ckpt: cannot read as a torch checkpoint", 1, "c.ckpt", "text file"},
      {"py_official_not_lightning",
       Py("convert_official_checkpoint.py") + " $D/scene.ckpt $D/c.ckpt", "no 'state_dict'", 1,
       "c.ckpt", "an srpose checkpoint (no state_dict)"},
      {"py_official_pickle_code", Py("convert_official_checkpoint.py") + " $D/evil.ckpt $D/c.ckpt",
       "evil.ckpt: refused pickle global posix.system", 1, "c.ckpt", "a pickle calling os.system"},
      {"py_superpoint_truncated", Py("convert_superpoint.py") + " $D/truncated.ckpt $D/s.ckpt",
       "truncated.ckpt: cannot read as a torch file", 1, "s.ckpt", "truncated file"},
      {"py_superpoint_foreign", Py("convert_superpoint.py") + " $D/foreign.ckpt $D/s.ckpt",
       "foreign.ckpt: not a state dict", 1, "s.ckpt", "a pickled tensor"},
      {"py_superpoint_pickle_code", Py("convert_superpoint.py") + " $D/evil.ckpt $D/s.ckpt",
       "evil.ckpt: refused pickle global posix.system", 1, "s.ckpt", "a pickle calling os.system"},
      {"py_megadepth_missing", Py("convert_megadepth_index.py") + " $D/none_dir",
       "none_dir: no such folder", 1, "", "missing folder"},
      {"py_megadepth_bad_pickle", Py("convert_megadepth_index.py") + " $D/mdidx",
       "s.npz: not a scene-info pickle", 1, "mdidx/s.json", "text file as a scene info"},
      {"py_megadepth_pickle_code", Py("convert_megadepth_index.py") + " $D/evil_md",
       "s.npz: refused pickle global posix.system", 1, "evil_md/s.json",
       "a scene info calling os.system"},
      {"py_ho3d_missing", Py("convert_ho3d_meta.py") + " $D/none_dir", "none_dir: no such folder",
       1, "", "missing folder"},
      {"py_ho3d_pickle_code", Py("convert_ho3d_meta.py") + " $D/evil_ho3d",
       "0000.pkl: refused pickle global posix.system", 1, "evil_ho3d/train/S/meta.json",
       "an HO3D meta calling os.system"},
  };
}

struct Outcome {
  int status = 0;
  std::string stderr_text;
};

Outcome RunCase(const Case& c, const std::string& dir) {
  std::string command = Replace(c.entry, "$D", dir);
  const bool script = command.rfind("/usr/bin/python3", 0) == 0;
  if (!script) command = testing::SrposeBinary() + " " + command;
  const std::string err = dir + "/stderr.txt";
  std::string out;
  Outcome o;
  // The subshell keeps RunCommand's own 2>&1 away from the command's stderr.
  o.status = testing::RunCommand("( { " + command + " ; } 2>" + err + " >/dev/null )", &out);
  o.stderr_text = Slurp(err);
  return o;
}

class BadInputs : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(testing::TempDir());
    WriteFixtures(*dir_);
  }
  static std::string* dir_;
};
std::string* BadInputs::dir_ = nullptr;

// "a/b.npz: a/b.npz: ..." (a message prefixed with its file by two layers).
bool NamesAFileTwice(const std::string& line) {
  for (size_t colon = line.find(": "); colon != std::string::npos;
       colon = line.find(": ", colon + 2)) {
    const size_t start = line.rfind(' ', colon) + 1;
    const std::string prefix = line.substr(start, colon + 2 - start);
    if (prefix.size() > 4 && line.compare(colon + 2, prefix.size(), prefix) == 0) return true;
  }
  return false;
}

TEST_F(BadInputs, EachEndsWithOneLineNamingTheInputAndNoPartialOutput) {
  std::string table = "| case | command | input | exit | stderr |\n|---|---|---|---|---|\n";
  int checked = 0;
  for (const Case& c : Cases()) {
    SCOPED_TRACE(c.name);
    const Outcome o = RunCase(c, *dir_);
    const std::string line = o.stderr_text.substr(0, o.stderr_text.find('\n'));
    EXPECT_EQ(o.status, c.status) << o.stderr_text;
    if (c.status != 0) {
      EXPECT_EQ(std::count(o.stderr_text.begin(), o.stderr_text.end(), '\n'), 1) << o.stderr_text;
      EXPECT_NE(line.find(c.expected), std::string::npos) << o.stderr_text;
      EXPECT_EQ(o.stderr_text.find("Exception raised from"), std::string::npos) << o.stderr_text;
      EXPECT_EQ(o.stderr_text.find("Traceback"), std::string::npos) << o.stderr_text;
      EXPECT_EQ(o.stderr_text.find("frame #"), std::string::npos) << o.stderr_text;
      EXPECT_FALSE(NamesAFileTwice(line)) << line;
    }
    if (!c.output.empty()) {
      EXPECT_FALSE(fs::exists(*dir_ + "/" + c.output)) << c.output;
    }
    EXPECT_FALSE(fs::exists(*dir_ + "/MARKER")) << "a crafted pickle ran";
    // No temporary file of an atomic write survives anywhere in the fixture folder.
    for (const auto& entry : fs::recursive_directory_iterator(*dir_)) {
      EXPECT_EQ(entry.path().filename().string().find(".tmp."), std::string::npos) << entry.path();
    }
    const std::string command = c.entry.substr(0, c.entry.find(' '));
    const std::string shown = c.status == 0 ? "(accepted)" : Replace(line, *dir_, "$D");
    table += "| `" + c.name + "` | " + (command == "/usr/bin/python3" ? "script" : command) +
             " | " + c.input + " | " + std::to_string(o.status) + " | " +
             Replace(shown, "|", "\\|") + " |\n";
    ++checked;
  }
  EXPECT_GE(checked, 50);
  if (const char* path = std::getenv("SRPOSE_RELIABILITY_TABLE")) std::ofstream(path) << table;
}

// The table in docs/RELIABILITY.md lists exactly the cases above.
TEST(BadInputsDoc, ListsEveryCase) {
  const std::string doc = Slurp(testing::SourceDir() + "/docs/RELIABILITY.md");
  ASSERT_FALSE(doc.empty());
  for (const Case& c : Cases()) {
    EXPECT_NE(doc.find("| `" + c.name + "` |"), std::string::npos) << c.name;
  }
}

}  // namespace
}  // namespace srpose
