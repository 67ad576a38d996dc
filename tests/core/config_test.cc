#include "srpose/core/config.h"

#include <gtest/gtest.h>

#include <fstream>

#include "testing/testing.h"

namespace srpose {
namespace {

struct Inner {
  int layers = 6;
  double rate = 0.5;
  std::string mode = "a";
  bool flag = true;
  std::vector<double> weights = {1.0, 2.0};
  template <class V>
  void Visit(V& v) {
    v.Field("layers", layers);
    v.Field("rate", rate);
    v.Choice("mode", mode, {"a", "b"});
    v.Field("flag", flag);
    v.Field("weights", weights);
  }
  void Check() const { CheckKey(layers >= 1, "layers", layers, "must be >= 1"); }
};

struct Top {
  Inner inner;
  std::string name = "x";
  template <class V>
  void Visit(V& v) {
    v.Section("inner", inner);
    v.Field("name", name);
  }
  void Check() const {}
};

std::string Write(const std::string& dir, const std::string& name, const std::string& text) {
  const std::string path = dir + "/" + name;
  std::ofstream(path) << text;
  return path;
}

// Expects ReadConfig to throw an Error whose message contains every fragment.
void ExpectRefused(const ConfigSource& source, const std::vector<std::string>& fragments) {
  try {
    ReadConfig<Top>(source);
    FAIL() << "config accepted";
  } catch (const Error& e) {
    for (const auto& f : fragments) EXPECT_NE(std::string(e.what()).find(f), std::string::npos) << e.what();
  }
}

TEST(Config, DefaultsWhenEmpty) {
  const Top top = ReadConfig<Top>(ConfigSource{});
  EXPECT_EQ(top.inner.layers, 6);
  EXPECT_EQ(top.name, "x");
}

TEST(Config, ReadsValuesAndTypes) {
  const auto dir = testing::TempDir();
  const auto path = Write(dir, "a.yaml",
                          "inner:\n  layers: 3\n  rate: 1e-3\n  mode: b\n  flag: false\n"
                          "  weights: [0.5, 4]\nname: run\n");
  const Top top = ReadConfig<Top>(LoadConfigFile(path));
  EXPECT_EQ(top.inner.layers, 3);
  EXPECT_DOUBLE_EQ(top.inner.rate, 1e-3);
  EXPECT_EQ(top.inner.mode, "b");
  EXPECT_FALSE(top.inner.flag);
  EXPECT_EQ(top.inner.weights, (std::vector<double>{0.5, 4.0}));
  EXPECT_EQ(top.name, "run");
}

TEST(Config, RefusesUnknownKeyWithFileAndPath) {
  const auto dir = testing::TempDir();
  const auto path = Write(dir, "a.yaml", "inner:\n  layerz: 3\n");
  ExpectRefused(LoadConfigFile(path), {"inner.layerz", "unknown config key", path});
}

TEST(Config, RefusesWrongTypes) {
  const auto dir = testing::TempDir();
  ExpectRefused(LoadConfigFile(Write(dir, "a.yaml", "inner:\n  layers: 2.5\n")),
                {"inner.layers", "integer", "'2.5'"});
  ExpectRefused(LoadConfigFile(Write(dir, "b.yaml", "inner:\n  flag: maybe\n")),
                {"inner.flag", "true or false"});
  ExpectRefused(LoadConfigFile(Write(dir, "c.yaml", "inner:\n  rate: [1]\n")), {"inner.rate"});
  ExpectRefused(LoadConfigFile(Write(dir, "d.yaml", "inner: 3\n")), {"inner", "must be a map"});
  ExpectRefused(LoadConfigFile(Write(dir, "e.yaml", "inner:\n  mode: c\n")),
                {"inner.mode", "one of a | b"});
}

TEST(Config, RefusesOutOfRangeWithOrigin) {
  const auto dir = testing::TempDir();
  const auto path = Write(dir, "a.yaml", "inner:\n  layers: -1\n");
  ExpectRefused(LoadConfigFile(path), {"inner.layers", "must be >= 1", "-1", path});
}

TEST(Config, RefusesBadYaml) {
  const auto dir = testing::TempDir();
  const auto path = Write(dir, "a.yaml", "inner: [1, 2\n");
  EXPECT_THROW(LoadConfigFile(path), Error);
  try {
    LoadConfigFile(path);
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("invalid YAML"), std::string::npos);
  }
  EXPECT_THROW(LoadConfigFile(dir + "/missing.yaml"), Error);
}

TEST(Config, BaseChainMergesAndChildWins) {
  const auto dir = testing::TempDir();
  Write(dir, "base.yaml", "inner:\n  layers: 2\n  rate: 0.1\nname: base\n");
  const auto child = Write(dir, "child.yaml", "base: base.yaml\ninner:\n  rate: 0.2\n");
  const Top top = ReadConfig<Top>(LoadConfigFile(child));
  EXPECT_EQ(top.inner.layers, 2);
  EXPECT_DOUBLE_EQ(top.inner.rate, 0.2);
  EXPECT_EQ(top.name, "base");
}

TEST(Config, RefusesBaseCycle) {
  const auto dir = testing::TempDir();
  Write(dir, "a.yaml", "base: b.yaml\n");
  Write(dir, "b.yaml", "base: a.yaml\n");
  try {
    LoadConfigFile(dir + "/a.yaml");
    FAIL() << "cycle accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cycle"), std::string::npos) << e.what();
  }
}

TEST(Config, OverridesAreTypeCheckedAndNamed) {
  ConfigSource source;
  ApplyOverrides(&source, {"inner.layers=4", "name=hello", "inner.weights=[3, 5]"});
  const Top top = ReadConfig<Top>(source);
  EXPECT_EQ(top.inner.layers, 4);
  EXPECT_EQ(top.name, "hello");
  EXPECT_EQ(top.inner.weights, (std::vector<double>{3.0, 5.0}));

  ConfigSource bad;
  ApplyOverrides(&bad, {"inner.layers=four"});
  ExpectRefused(bad, {"inner.layers", "--set inner.layers=four"});
  ConfigSource unknown;
  ApplyOverrides(&unknown, {"inner.nope=1"});
  ExpectRefused(unknown, {"inner.nope", "unknown"});
  ConfigSource malformed;
  EXPECT_THROW(ApplyOverrides(&malformed, {"novalue"}), UsageError);
}

TEST(Config, WriteReadRoundTrip) {
  Top top;
  top.inner.layers = 9;
  top.inner.mode = "b";
  top.inner.weights = {0.25};
  top.name = "round trip";
  const std::string yaml = WriteConfig(top);
  const Top back = ReadConfig<Top>(LoadConfigText(yaml, "saved"));
  EXPECT_EQ(back.inner.layers, 9);
  EXPECT_EQ(back.inner.mode, "b");
  EXPECT_EQ(back.inner.weights, top.inner.weights);
  EXPECT_EQ(back.name, "round trip");
  EXPECT_EQ(WriteConfig(back), yaml);
}

}  // namespace
}  // namespace srpose
