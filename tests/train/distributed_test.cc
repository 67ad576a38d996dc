// Which rank a process is and which device it takes: torchrun's environment and the one
// GPU per local rank rule (the collectives themselves: tests/cli/train_test.cc).
#include "srpose/train/distributed.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <functional>
#include <initializer_list>
#include <map>
#include <utility>

#include "srpose/core/error.h"
#include "testing/dataset_fixtures.h"

namespace srpose {
namespace {

// Sets (or, with nullopt, unsets) torchrun's variables for one test, restoring them after.
class TorchrunEnv {
 public:
  explicit TorchrunEnv(std::initializer_list<std::pair<const char*, const char*>> values) {
    for (const char* name : kNames) {
      if (const char* v = std::getenv(name)) saved_[name] = v;
      ::unsetenv(name);
    }
    for (const auto& [name, value] : values) ::setenv(name, value, 1);
  }
  ~TorchrunEnv() {
    for (const char* name : kNames) ::unsetenv(name);
    for (const auto& [name, value] : saved_) ::setenv(name.c_str(), value.c_str(), 1);
  }

 private:
  static constexpr const char* kNames[] = {"RANK", "WORLD_SIZE", "LOCAL_RANK", "MASTER_ADDR",
                                           "MASTER_PORT"};
  std::map<std::string, std::string> saved_;
};

TEST(Distributed, WithoutTorchrunOneProcess) {
  TorchrunEnv env({});
  const DistributedOptions d = DistributedFromEnvironment();
  EXPECT_EQ(d.world_size, 1);
  EXPECT_EQ(d.rank, 0);
  EXPECT_EQ(d.local_rank, -1);
}

TEST(Distributed, ReadsTorchrunsEnvironment) {
  TorchrunEnv env({{"RANK", "5"},
                   {"WORLD_SIZE", "8"},
                   {"LOCAL_RANK", "1"},
                   {"MASTER_ADDR", "10.1.2.3"},
                   {"MASTER_PORT", "29611"}});
  const DistributedOptions d = DistributedFromEnvironment();
  EXPECT_EQ(d.world_size, 8);
  EXPECT_EQ(d.rank, 5);
  EXPECT_EQ(d.local_rank, 1);
  EXPECT_EQ(d.master_addr, "10.1.2.3");
  EXPECT_EQ(d.master_port, 29611);
}

TEST(Distributed, RefusesAMalformedEnvironmentNamingTheVariable) {
  {
    TorchrunEnv env({{"RANK", "one"}, {"WORLD_SIZE", "2"}});
    EXPECT_EQ(testing::ErrorOf([] { DistributedFromEnvironment(); }),
              "environment RANK=one: expected an integer");
  }
  {
    TorchrunEnv env({{"WORLD_SIZE", "2"}});
    EXPECT_NE(testing::ErrorOf([] { DistributedFromEnvironment(); }).find("RANK is not"),
              std::string::npos);
  }
  {
    TorchrunEnv env({{"RANK", "2"}, {"WORLD_SIZE", "2"}});
    EXPECT_EQ(testing::ErrorOf([] { DistributedFromEnvironment(); }),
              "--rank 2: must be in [0, 2)");
  }
  {
    TorchrunEnv env({{"RANK", "0"}, {"WORLD_SIZE", "2"}, {"MASTER_PORT", "70000"}});
    EXPECT_EQ(testing::ErrorOf([] { DistributedFromEnvironment(); }),
              "--master-port 70000: not a port");
  }
}

TEST(Distributed, OneGpuPerLocalRank) {
  DistributedOptions d;
  EXPECT_EQ(RankDevice("cuda:1", d), "cuda:1");  // one process: as configured
  d.world_size = 4;
  d.rank = 3;
  EXPECT_EQ(RankDevice("cuda", d), "cuda:3");  // no LOCAL_RANK: the rank
  d.local_rank = 1;
  EXPECT_EQ(RankDevice("cuda", d), "cuda:1");
  EXPECT_EQ(RankDevice("cpu", d), "cpu");
  EXPECT_NE(testing::ErrorOf([&] {
              RankDevice("cuda:0", d);
            }).find("trainer.device cuda:0: with several"),
            std::string::npos);
}

}  // namespace
}  // namespace srpose
