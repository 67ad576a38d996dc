// The bench library's table of kinds: each kind's flags are its own (a flag given to a kind
// that does not read it is refused, naming the kinds that do), the shared values take the
// kind's defaults, and a run fills the documented fields.
#include "srpose/bench/kinds.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <set>
#include <string>

#include "srpose/core/error.h"
#include "srpose/features/registry.h"

namespace srpose::bench {
namespace {

std::string UsageMessage(const BenchRequest& request) {
  try {
    RunBench(request);
  } catch (const UsageError& e) {
    return e.what();
  }
  return "(no error)";
}

const BenchKind& Kind(const std::string& name) {
  const auto& kinds = Kinds();
  const auto it =
      std::find_if(kinds.begin(), kinds.end(), [&](const BenchKind& k) { return k.name == name; });
  EXPECT_NE(it, kinds.end()) << name;
  return *it;
}

TEST(BenchKinds, OneKindPerDetectorAndEachFlagListedOnce) {
  std::set<std::string> names;
  for (const BenchKind& k : Kinds()) EXPECT_TRUE(names.insert(k.name).second) << k.name;
  for (const std::string& detector : DetectorNames()) {
    EXPECT_EQ(Kind(detector).detector, detector);
  }
  std::set<std::string> flags;
  for (const KindFlag& f : KindFlags()) {
    EXPECT_TRUE(flags.insert(f.name).second) << f.name;
    EXPECT_FALSE(f.help.empty()) << f.name;
  }
  for (const BenchKind& k : Kinds()) {
    for (const KindFlag& f : k.flags) EXPECT_EQ(flags.count(f.name), 1u) << k.name << " " << f.name;
  }
  EXPECT_EQ(KindNames().rfind("regressor, sgemm, gemm, train-step", 0), 0u) << KindNames();
}

TEST(BenchKinds, AFlagOfAnotherKindIsRefusedNamingTheKindsThatReadIt) {
  BenchRequest q;
  q.what = "sgemm";
  q.runs = 1;
  q.kind_flags = {{"pairs", "3"}};
  EXPECT_EQ(UsageMessage(q), "--pairs is for --what pairs");
  q.kind_flags = {{"detector", "sift"}};
  EXPECT_EQ(UsageMessage(q), "--detector is for --what pair or pairs");
  q.what = "regressor";
  q.kind_flags = {{"image-size", "64x64"}};
  EXPECT_EQ(UsageMessage(q), "--image-size is for --what loader");
  std::string readers;
  for (const std::string& d : DetectorNames()) readers += d + ", ";
  q.kind_flags = {{"checkpoint", "x.ckpt"}};
  EXPECT_EQ(UsageMessage(q), "--checkpoint is for --what " + readers + "pair, pairs or cache");
  q.what = "nothing";
  EXPECT_EQ(UsageMessage(q), "--what nothing: expected one of " + KindNames());
}

TEST(BenchKinds, SharedValuesAreCheckedAndTakeTheKindsDefaults) {
  BenchRequest q;
  q.what = "sgemm";
  q.runs = 0;
  EXPECT_EQ(UsageMessage(q), "--runs must be >= 1");
  q.runs = 1;
  q.precision = "bf16";
  EXPECT_EQ(UsageMessage(q), "--precision: sgemm is fp32");
  q.precision.reset();
  q.kind_flags = {{"size", "x"}};
  EXPECT_EQ(UsageMessage(q), "--size x: expected an integer");
  q.kind_flags = {{"size", "32"}};
  const nlohmann::json sgemm = RunBench(q);
  EXPECT_EQ(sgemm["what"], "sgemm");
  EXPECT_EQ(sgemm["size"], 32);
  EXPECT_EQ(sgemm["runs"], 1);
  EXPECT_FALSE(sgemm.contains("keypoints"));  // sgemm is not sized by keypoints
  EXPECT_TRUE(sgemm["cpu"].contains("isa"));

  BenchRequest r;
  r.what = "regressor";
  r.runs = 1, r.warmup = 0, r.keypoints = 16, r.layers = 1;
  const nlohmann::json regressor = RunBench(r);
  EXPECT_EQ(regressor["keypoints"], 16);
  EXPECT_EQ(regressor["layers"], 1);
  EXPECT_EQ(regressor["batch"], 1);  // the regressor's default batch
  EXPECT_EQ(regressor["precision"], "fp32");
  EXPECT_EQ(regressor["runs_ms"].size(), 1u);
}

}  // namespace
}  // namespace srpose::bench
