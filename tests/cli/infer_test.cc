// `srpose infer --features` end to end: parity through the CLI and refusals.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>

#include "srpose/core/npz.h"
#include "srpose/core/precision.h"
#include "testing/testing.h"

namespace srpose {
namespace {

class InferCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(testing::TempDir());
    std::string out;
    ASSERT_EQ(testing::ConvertParityCheckpoint(*dir_ + "/parity.ckpt", &out), 0) << out;
  }
  static std::string Infer(const std::string& features, int* status) {
    std::string out;
    *status = testing::RunCommand(testing::SrposeBinary() + " infer --checkpoint " + *dir_ +
                                      "/parity.ckpt --features " + features + " --json --threads 2",
                                  &out);
    return out;
  }
  static std::string* dir_;
};
std::string* InferCli::dir_ = nullptr;

TEST_F(InferCli, ReproducesTheReleasedPose) {
  int status = 0;
  const std::string out = Infer(testing::DataPath("parity_small_io.npz"), &status);
  ASSERT_EQ(status, 0) << out;
  const auto json = nlohmann::json::parse(out.substr(out.find('{')));
  ASSERT_EQ(json["poses"].size(), 1u);
  const NpzArrays z = ReadNpz(testing::DataPath("parity_small_io.npz"));
  const auto R = ToTensor(z.at("rotation"), "rotation");
  const auto t = ToTensor(z.at("translation"), "translation");
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      EXPECT_NEAR(json["poses"][0]["rotation"][i][j].get<double>(), R[0][i][j].item<double>(),
                  1e-4);
    }
    EXPECT_NEAR(json["poses"][0]["translation"][i].get<double>(), t[0][i].item<double>(), 1e-4);
  }
}

// --precision bf16 runs the regressor under autocast: close to the fp32 pose, not equal;
// an unknown precision is one line.
TEST_F(InferCli, Bf16PrecisionIsCloseToFp32AndBadValuesAreRefused) {
  int status = 0;
  const std::string bad =
      Infer(testing::DataPath("parity_small_io.npz") + " --precision fp16", &status);
  EXPECT_NE(status, 0);
  EXPECT_NE(bad.find("--precision: must be fp32, tf32 or bf16 (got 'fp16')"), std::string::npos)
      << bad;
  const std::string fp32 = Infer(testing::DataPath("parity_small_io.npz"), &status);
  ASSERT_EQ(status, 0) << fp32;
  const std::string bf16 =
      Infer(testing::DataPath("parity_small_io.npz") + " --precision bf16", &status);
  if (!CpuHasBf16()) {
    EXPECT_EQ(status, 1);
    EXPECT_NE(bf16.find("bf16 needs a CPU with AVX512_BF16"), std::string::npos) << bf16;
    GTEST_SKIP() << testing::NoNativeBf16Reason();
  }
  ASSERT_EQ(status, 0) << bf16;
  const auto a = nlohmann::json::parse(fp32.substr(fp32.find('{')))["poses"][0];
  const auto b = nlohmann::json::parse(bf16.substr(bf16.find('{')))["poses"][0];
  EXPECT_NE(a, b);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      EXPECT_NEAR(a["rotation"][i][j].get<double>(), b["rotation"][i][j].get<double>(), 1e-2);
    }
    EXPECT_NEAR(a["translation"][i].get<double>(), b["translation"][i].get<double>(), 1e-3);
  }
}

TEST_F(InferCli, BatchedAndUnbatchedInputsAgree) {
  NpzArrays z = ReadNpz(testing::DataPath("parity_small_io.npz"));
  NpzArrays unbatched;
  for (const char* key :
       {"keypoints0", "keypoints1", "descriptors0", "descriptors1", "intrinsics0", "intrinsics1"}) {
    unbatched[key] = FromTensor(ToTensor(z.at(key), key)[0]);
  }
  WriteNpz(*dir_ + "/unbatched.npz", unbatched);
  int s1 = 0, s2 = 0;
  const auto a = nlohmann::json::parse(Infer(*dir_ + "/unbatched.npz", &s1));
  const auto b = nlohmann::json::parse(Infer(testing::DataPath("parity_small_io.npz"), &s2));
  ASSERT_EQ(s1, 0);
  ASSERT_EQ(s2, 0);
  EXPECT_EQ(a["poses"], b["poses"]);
}

TEST_F(InferCli, RefusesBadFeatureFilesWithOneLine) {
  NpzArrays z = ReadNpz(testing::DataPath("parity_small_io.npz"));
  struct Case {
    std::string name;
    std::function<void(NpzArrays*)> edit;
    std::string fragment;
  };
  const std::vector<Case> cases = {
      {"missing_key", [](NpzArrays* a) { a->erase("descriptors1"); },
       "missing array 'descriptors1'"},
      {"wrong_dtype",
       [](NpzArrays* a) {
         (*a)["keypoints0"] = FromTensor(torch::zeros({1, 300, 2}, torch::kInt32));
       },
       "must be float32 or float64"},
      {"wrong_shape",
       [](NpzArrays* a) {
         (*a)["descriptors0"] = FromTensor(torch::zeros({1, 300, 128}));
       },
       "descriptors0 must be"},
      {"nan",
       [](NpzArrays* a) {
         auto k = ToTensor(a->at("keypoints1"), "k");
         k[0][5][1] = NAN;
         (*a)["keypoints1"] = FromTensor(k);
       },
       "NaN"},
      {"singular_K",
       [](NpzArrays* a) {
         (*a)["intrinsics0"] = FromTensor(torch::zeros({1, 3, 3}));
       },
       "singular"},
      {"no_keypoints",
       [](NpzArrays* a) {
         (*a)["keypoints0"] = FromTensor(torch::zeros({1, 0, 2}));
         (*a)["descriptors0"] = FromTensor(torch::zeros({1, 0, 256}));
       },
       "no keypoints"},
  };
  for (const auto& c : cases) {
    NpzArrays edited = z;
    c.edit(&edited);
    const std::string path = *dir_ + "/" + c.name + ".npz";
    WriteNpz(path, edited);
    int status = 0;
    const std::string out = Infer(path, &status);
    EXPECT_EQ(status, 1) << c.name << ": " << out;
    EXPECT_NE(out.find(c.fragment), std::string::npos) << c.name << ": " << out;
    EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << c.name << ": " << out;
  }
  // Truncated npz.
  const std::string bytes = SerializeNpz(z, false);
  std::ofstream(*dir_ + "/truncated.npz", std::ios::binary) << bytes.substr(0, bytes.size() - 1000);
  int status = 0;
  const std::string out = Infer(*dir_ + "/truncated.npz", &status);
  EXPECT_EQ(status, 1) << out;
  EXPECT_NE(out.find("truncated.npz"), std::string::npos) << out;
}

TEST_F(InferCli, RefusesUnknownFlagsAndConfigKeys) {
  std::string out;
  EXPECT_EQ(testing::RunCommand(testing::SrposeBinary() + " infer --bogus 1", &out), 2) << out;
  EXPECT_EQ(testing::RunCommand(testing::SrposeBinary() + " config --set model.n_layerz=2", &out),
            1)
      << out;
  EXPECT_NE(out.find("model.n_layerz"), std::string::npos) << out;
  EXPECT_EQ(testing::RunCommand(testing::SrposeBinary() + " config --set model.n_layers=x", &out),
            1)
      << out;
  EXPECT_NE(out.find("must be an integer"), std::string::npos) << out;
  EXPECT_EQ(testing::RunCommand(testing::SrposeBinary() + " config --set model.n_layers=3", &out),
            0)
      << out;
  EXPECT_NE(out.find("n_layers: 3"), std::string::npos) << out;
}

}  // namespace
}  // namespace srpose
