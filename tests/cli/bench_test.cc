// `srpose bench --json`: one parsable object with the documented fields (timings are
// reported, never asserted).
#include <gtest/gtest.h>
#include <torch/version.h>

#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "srpose/core/build_info.h"
#include "srpose/core/precision.h"
#include "srpose/features/aliked.h"
#include "srpose/features/disk.h"
#include "testing/dataset_fixtures.h"
#include "testing/testing.h"

namespace srpose {
namespace {

nlohmann::json Bench(const std::string& flags) {
  std::string out;
  const int status =
      testing::RunCommand(testing::SrposeBinary() + " bench --json --threads 2 " + flags, &out);
  EXPECT_EQ(status, 0) << out;
  // The object is the last line of stdout (warnings, if any, come before it).
  const auto start = out.rfind("\n{");
  return nlohmann::json::parse(start == std::string::npos ? out : out.substr(start + 1));
}

void ExpectTimingFields(const nlohmann::json& j, int runs) {
  for (const char* key : {"median_ms", "min_ms", "max_ms", "cpu_median_ms", "gflops", "gflop",
                          "peak_rss_mb", "peak_delta_mb"}) {
    ASSERT_TRUE(j.contains(key) && j[key].is_number()) << key << " in " << j.dump();
  }
  EXPECT_LE(j["min_ms"].get<double>(), j["median_ms"].get<double>());
  EXPECT_LE(j["median_ms"].get<double>(), j["max_ms"].get<double>());
  EXPECT_GT(j["min_ms"].get<double>(), 0.0);
  EXPECT_GT(j["peak_rss_mb"].get<double>(), 0.0);
  EXPECT_EQ(j["runs_ms"].size(), static_cast<size_t>(runs));
  EXPECT_EQ(j["threads"].get<int>(), 2);
  EXPECT_EQ(j["device"].get<std::string>(), "cpu");
  EXPECT_FALSE(j.contains("gpu_peak_mb")) << "a CPU row has no GPU memory";
  EXPECT_FALSE(j["blas"].get<std::string>().empty());
  // Which LibTorch produced the numbers, and whether it could have used a GPU.
  EXPECT_EQ(j["libtorch_version"].get<std::string>(), TORCH_VERSION);
  ASSERT_TRUE(j["cuda_compiled"].is_boolean()) << j.dump();
  EXPECT_EQ(j["cuda_compiled"].get<bool>(), ReadBuildInfo().cuda_compiled);
}

TEST(BenchCli, RegressorReportsTimingFlopsAndMemory) {
  const auto j = Bench("--what regressor --keypoints 64 --layers 1 --runs 3");
  ExpectTimingFields(j, 3);
  EXPECT_EQ(j["what"], "regressor");
  EXPECT_EQ(j["keypoints"], 64);
  EXPECT_EQ(j["layers"], 1);
  EXPECT_GT(j["gflops"].get<double>(), 0.0);
  EXPECT_GT(j["pairs_per_s"].get<double>(), 0.0);
}

TEST(BenchCli, SgemmReportsItsRate) {
  const auto j = Bench("--what sgemm --size 128 --runs 2");
  ExpectTimingFields(j, 2);
  EXPECT_EQ(j["size"], 128);
  EXPECT_NEAR(j["gflop"].get<double>(), 2.0 * 128 * 128 * 128 / 1e9, 1e-9);
}

// One product shape in fp32 or bf16: its FLOPs are 2 m k n.
TEST(BenchCli, GemmTimesOneShapeInEitherPrecision) {
  const auto j = Bench("--what gemm --shape 64x32x128 --runs 2");
  ExpectTimingFields(j, 2);
  EXPECT_EQ(j["m"], 64);
  EXPECT_EQ(j["k"], 32);
  EXPECT_EQ(j["n"], 128);
  EXPECT_EQ(j["precision"], "fp32");
  EXPECT_DOUBLE_EQ(j["gflop"].get<double>(), 2.0 * 64 * 32 * 128 / 1e9);
  EXPECT_NEAR(j["gflops"].get<double>(),
              j["gflop"].get<double>() * 1e3 / j["median_ms"].get<double>(), 1e-9);
  std::string out;
  if (CpuHasBf16()) {
    EXPECT_EQ(Bench("--what gemm --shape 64x32x128 --runs 1 --precision bf16")["precision"],
              "bf16");
  } else {
    EXPECT_NE(testing::RunCommand(
                  testing::SrposeBinary() + " bench --what gemm --runs 1 --precision bf16", &out),
              0);
  }
  for (const char* flags : {"--what gemm --shape 64x32", "--what gemm --shape 0x4x4",
                            "--what gemm --shape 100000x100000x1", "--what sgemm --shape 4x4x4"}) {
    EXPECT_EQ(testing::RunCommand(testing::SrposeBinary() + " bench --runs 1 " + flags, &out), 2)
        << flags << ": " << out;
  }
}

TEST(BenchCli, TrainStepReportsPairsPerSecond) {
  const auto j = Bench("--what train-step --keypoints 32 --batch 2 --layers 1 --runs 1");
  ExpectTimingFields(j, 1);
  EXPECT_GT(j["pairs_per_s"].get<double>(), 0.0);
  EXPECT_FALSE(j["recompute_layers"].get<bool>());
  // The memory-saving step (trainer.recompute_layers) is the same command with --set.
  const auto rc = Bench(
      "--what train-step --keypoints 32 --batch 2 --layers 2 --runs 1 "
      "--set trainer.recompute_layers=true");
  ExpectTimingFields(rc, 1);
  EXPECT_TRUE(rc["recompute_layers"].get<bool>());
  EXPECT_EQ(rc["precision"], "fp32");
}

TEST(BenchCli, PrecisionIsReportedAndRefusedWhereItDoesNotApply) {
  if (CpuHasBf16()) {
    const auto bf16 =
        Bench("--what train-step --keypoints 32 --batch 2 --layers 1 --runs 1 --precision bf16");
    ExpectTimingFields(bf16, 1);
    EXPECT_EQ(bf16["precision"], "bf16");
    const auto regressor =
        Bench("--what regressor --keypoints 32 --layers 1 --runs 1 --precision bf16");
    EXPECT_EQ(regressor["precision"], "bf16");
    const auto superpoint = Bench("--what superpoint --keypoints 64 --runs 1 --precision bf16");
    EXPECT_EQ(superpoint["precision"], "bf16");
    const auto pair = Bench("--what pair --keypoints 64 --layers 1 --runs 1 --precision bf16");
    EXPECT_EQ(pair["precision"], "bf16");
    EXPECT_EQ(pair["regressor_precision"], "bf16");
  }
  std::string out;
  if (!CpuHasBf16()) {  // every kind that would run bf16 is refused, naming the feature
    for (const char* what : {"train-step", "regressor", "superpoint", "disk", "pair"}) {
      EXPECT_EQ(testing::RunCommand(testing::SrposeBinary() + " bench --what " + what +
                                        " --keypoints 32 --layers 1 --runs 1 --precision bf16",
                                    &out),
                1)
          << what;
      EXPECT_NE(out.find("--precision: bf16 needs a CPU with AVX512_BF16"), std::string::npos)
          << what << ": " << out;
    }
  }
  EXPECT_NE(testing::RunCommand(
                testing::SrposeBinary() + " bench --what sgemm --size 64 --runs 1 --precision bf16",
                &out),
            0);
  EXPECT_NE(out.find("--precision: sgemm is fp32"), std::string::npos) << out;
  EXPECT_NE(testing::RunCommand(
                testing::SrposeBinary() + " bench --what sift --runs 1 --precision bf16", &out),
            0);
  EXPECT_NE(out.find("detector.precision: bf16 is for superpoint and disk"), std::string::npos)
      << out;
  EXPECT_NE(
      testing::RunCommand(
          testing::SrposeBinary() + " bench --what regressor --runs 1 --precision fp16", &out),
      0);
  EXPECT_NE(out.find("--precision: must be fp32, tf32 or bf16 (got 'fp16')"), std::string::npos)
      << out;
}

TEST(BenchCli, DetectorsAndPipelines) {
  std::map<std::string, nlohmann::json> runs;
  for (const char* what : {"superpoint", "sift", "disk", "aliked", "pair", "ransac"}) {
    const auto j = Bench(std::string("--what ") + what + " --keypoints 256 --layers 1 --runs 1");
    ExpectTimingFields(j, 1);
    EXPECT_EQ(j["what"], what);
    runs[what] = j;
  }
  // The networks' convolutions at 640x480 (2 FLOPs per multiply-add).
  EXPECT_NEAR(runs["disk"]["gflop"].get<double>(), disk::ForwardFlops(640, 480) / 1e9, 1e-9);
  EXPECT_EQ(runs["aliked"]["model"], "aliked-n16");
  EXPECT_NEAR(runs["aliked"]["gflop"].get<double>(),
              aliked::ForwardFlops("aliked-n16", 640, 480, 256) / 1e9, 1e-9);
  EXPECT_EQ(runs["sift"]["gflop"].get<double>(), 0.0);
}

// The pair goes through the C++ API: its stages add up to the pair's time (decode, detect
// and regress of one EstimateBatch call, the rest reported as other_ms).
TEST(BenchCli, PairSplitsItsTimeForEveryDetectorAndPairsTimesASequence) {
  for (const char* detector : {"superpoint", "disk", "aliked", "sift"}) {
    const auto j = Bench(std::string("--what pair --detector ") + detector +
                         " --keypoints 128 --layers 1 --runs 1");
    ExpectTimingFields(j, 1);
    EXPECT_EQ(j["detector"], detector);
    double parts = 0;
    for (const char* stage : {"decode_ms", "detect_ms", "regress_ms"}) {
      ASSERT_TRUE(j[stage].is_number()) << stage << " in " << j.dump();
      EXPECT_GT(j[stage].get<double>(), 0.0) << stage;
      parts += j[stage].get<double>();
    }
    EXPECT_GE(j["other_ms"].get<double>(), 0.0);  // one run: its parts and the rest add up
    EXPECT_NEAR(parts + j["other_ms"].get<double>(), j["median_ms"].get<double>(), 1e-6);
  }
  const auto pairs = Bench(
      "--what pairs --detector sift --pairs 3 --lookahead 2 --keypoints 128 "
      "--layers 1 --runs 1");
  ExpectTimingFields(pairs, 1);
  EXPECT_EQ(pairs["pairs"], 3);
  EXPECT_EQ(pairs["lookahead"], 2);
  EXPECT_NEAR(pairs["pairs_per_s"].get<double>(), 3e3 / pairs["median_ms"].get<double>(), 1e-9);
  std::string out;
  for (const char* flags : {"--what regressor --detector sift", "--what pair --pairs 2",
                            "--what pair --lookahead 1", "--what pairs --pairs 0"}) {
    EXPECT_EQ(testing::RunCommand(testing::SrposeBinary() + " bench --runs 1 " + std::string(flags),
                                  &out),
              2)
        << flags << ": " << out;
  }
}

// The loading half of an end-to-end batch: a generated map-free scene of JPEG files by
// default, the config's dataset when it has image files; pairs/s per worker.
TEST(BenchCli, LoaderTimesTheImagePathPerWorker) {
  const auto j = Bench("--what loader --image-size 160x120 --batch 4 --workers 2 --runs 2");
  ExpectTimingFields(j, 2);
  EXPECT_EQ(j["data"], "generated mapfree scene");
  EXPECT_EQ(j["image"], "160x120 jpg");
  EXPECT_EQ(j["resize"], "640x480");
  EXPECT_EQ(j["augment"], true);
  EXPECT_EQ(j["batch"], 4);
  EXPECT_EQ(j["workers"], 2);
  EXPECT_EQ(j["pin_memory"], false);
  EXPECT_NEAR(j["pairs_per_s"].get<double>(), 4e3 / j["median_ms"].get<double>(), 1e-9);
  EXPECT_NEAR(j["pairs_per_s_per_worker"].get<double>(), j["pairs_per_s"].get<double>() / 2, 1e-9);
  EXPECT_NEAR(j["pairs_per_cpu_s"].get<double>(), 4e3 / j["cpu_median_ms"].get<double>(), 1e-9);
  const std::string root = testing::WriteMatterportPairs(testing::TempDir(), 3);
  const auto matterport = Bench(
      "--what loader --batch 2 --workers 1 --runs 1 --set data.name=matterport data.root=" + root);
  EXPECT_EQ(matterport["data"], "matterport");
  EXPECT_FALSE(matterport.contains("image"));
  EXPECT_EQ(matterport["workers"], 1);
  std::string out;
  for (const std::string& flags : std::vector<std::string>{
           "--what loader --workers 0", "--what loader --image-size 8x8",
           "--what loader --image-size 640", "--what pair --workers 2",
           "--what regressor --image-size 64x64",
           "--what loader --image-size 64x64 --set data.name=matterport data.root=" + root}) {
    EXPECT_EQ(testing::RunCommand(testing::SrposeBinary() + " bench --runs 1 " + flags, &out), 2)
        << flags << ": " << out;
  }
}

TEST(BenchCli, RendererReportsPairsPerSecondPerTask) {
  for (const char* task : {"scene", "object"}) {
    const auto j = Bench(std::string("--what render --runs 2 --set data.synthetic.task=") + task +
                         " data.synthetic.texture_size=128 data.synthetic.texture_bank=2");
    ExpectTimingFields(j, 2);
    EXPECT_EQ(j["task"], task);
    EXPECT_GT(j["pairs_per_s"].get<double>(), 0.0);
  }
}

TEST(BenchCli, TableWithoutJsonAndRefusals) {
  std::string out;
  EXPECT_EQ(
      testing::RunCommand(
          testing::SrposeBinary() + " bench --what sgemm --size 64 --runs 1 --threads 1", &out),
      0)
      << out;
  EXPECT_NE(out.find("median_ms"), std::string::npos) << out;
  EXPECT_EQ(testing::RunCommand(testing::SrposeBinary() + " bench --what nothing", &out), 2) << out;
  EXPECT_EQ(testing::RunCommand(testing::SrposeBinary() + " bench --what sgemm --runs 0", &out), 2)
      << out;
}

}  // namespace
}  // namespace srpose
