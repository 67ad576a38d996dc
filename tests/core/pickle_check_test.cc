// The pre-flight check of torch pickles (core/pickle_check.h) against crafted archives:
// data.pkl written opcode by opcode, the way an attacker would, and what torch writes.
#include "srpose/core/pickle_check.h"

#include <gtest/gtest.h>
#include <torch/serialize.h>
#include <torch/torch.h>

#include <cstring>
#include <string>
#include <vector>

#include "srpose/core/zip.h"

namespace srpose {
namespace {

// A protocol-2 data.pkl built from opcodes.
class Pkl {
 public:
  Pkl() : b_("\x80\x02", 2) {}
  Pkl& Op(uint8_t op) { return Raw(std::string(1, static_cast<char>(op))); }
  Pkl& Raw(const std::string& bytes) {
    b_ += bytes;
    return *this;
  }
  Pkl& Le(uint64_t v, int bytes) {
    for (int i = 0; i < bytes; ++i) b_ += static_cast<char>(v >> (8 * i));
    return *this;
  }
  Pkl& Str(const std::string& s) { return Op('X').Le(s.size(), 4).Raw(s); }
  Pkl& Int(uint32_t v) { return Op('J').Le(v, 4); }
  Pkl& Global(const std::string& module, const std::string& name) {
    return Raw("c" + module + "\n" + name + "\n");
  }
  Pkl& Call(const std::string& module, const std::string& name, const std::string& arg) {
    return Global(module, name).Str(arg).Op(0x85).Op('R');  // name(arg)
  }
  // _rebuild_tensor_v2(storage, offset, size, stride, False, OrderedDict()) over record
  // data/<key> of `numel` floats, as torch.save writes a tensor.
  Pkl& Tensor(const std::string& key, uint32_t numel, uint32_t offset,
              const std::vector<uint32_t>& size, const std::vector<uint32_t>& stride) {
    Global("torch._utils", "_rebuild_tensor_v2").Op('(');
    Op('(').Str("storage").Global("torch", "FloatStorage").Str(key).Str("cpu").Int(numel);
    Op('t').Op('Q').Int(offset).Op('(');
    for (uint32_t s : size) Int(s);
    Op('t').Op('(');
    for (uint32_t s : stride) Int(s);
    Op('t').Op(0x89).Global("collections", "OrderedDict").Op(')').Op('R');
    return Op('t').Op('R');
  }
  std::string Stop() const { return b_ + "."; }

 private:
  std::string b_;
};

std::string Floats(std::vector<float> v) {
  std::string bytes(v.size() * sizeof(float), '\0');
  std::memcpy(bytes.data(), v.data(), bytes.size());
  return bytes;
}

// A torch zip archive: archive/data.pkl, the storage records, archive/version.
std::string Archive(const std::string& pkl, const std::vector<ZipMember>& records = {}) {
  std::vector<ZipMember> members = {{"archive/data.pkl", pkl}};
  for (const auto& r : records) members.push_back({"archive/" + r.name, r.data});
  members.push_back({"archive/version", "3\n"});
  return SerializeZip(members, false);
}

// What CheckTorchPickle throws for `archive`, "" if it accepts it.
std::string Verdict(const std::string& archive) {
  try {
    CheckTorchPickle(archive);
    return "";
  } catch (const Error& e) {
    return e.what();
  }
}

std::string Refusal(const std::string& archive) {
  try {
    CheckTorchPickle(archive);
  } catch (const PickleRefused& e) {
    return e.what();
  } catch (const Error& e) {
    return std::string("not a refusal: ") + e.what();
  }
  return "accepted";
}

TEST(PickleCheck, AcceptsWhatTorchPickleSaveWritesAndLibTorchReadsIt) {
  auto tensors = c10::impl::GenericDict(c10::StringType::get(), c10::TensorType::get());
  tensors.insert("f", torch::randn({3, 4}));
  tensors.insert("l", torch::arange(5));
  tensors.insert("b", torch::ones({2}, torch::kBool));
  tensors.insert("h", torch::zeros({0, 3}, torch::kHalf));
  tensors.insert("t", torch::randn({4, 3}).t());
  auto top = c10::impl::GenericDict(c10::StringType::get(), c10::AnyType::get());
  top.insert("format", std::string("srpose"));
  top.insert("version", int64_t{1});
  top.insert("flag", true);
  top.insert("model", tensors);
  const std::vector<char> bytes = torch::pickle_save(top);
  EXPECT_EQ(Verdict(std::string(bytes.begin(), bytes.end())), "");
}

TEST(PickleCheck, AcceptsAHandWrittenTensorThatLibTorchReadsTheSame) {
  // {"w": 2x2 view from element 1 of 5 floats}: the walker's bounds match LibTorch's view.
  const std::string pkl =
      Pkl().Op('}').Op('(').Str("w").Tensor("0", 5, 1, {2, 2}, {2, 1}).Op('u').Stop();
  const std::string archive = Archive(pkl, {{"data/0", Floats({0, 1, 2, 3, 4})}});
  ASSERT_EQ(Verdict(archive), "");
  const auto w = torch::pickle_load(std::vector<char>(archive.begin(), archive.end()))
                     .toGenericDict()
                     .at("w")
                     .toTensor();
  EXPECT_TRUE(torch::equal(w, torch::tensor({1.f, 2.f, 3.f, 4.f}).view({2, 2})));
}

TEST(PickleCheck, RefusesGlobalsOutsideTheAllowlistByName) {
  const std::vector<std::pair<std::string, std::string>> globals = {
      {"posix", "system"},
      {"os", "system"},
      {"builtins", "exec"},
      {"__builtin__", "eval"},
      {"subprocess", "Popen"},
      {"torch", "load"},
      {"torch._utils", "_rebuild_parameter"},
      {"torch.jit._pickle", "build_intlist"}};
  for (const auto& [module, name] : globals) {
    const std::string pkl = Pkl().Call(module, name, "touch MARKER").Stop();
    EXPECT_EQ(Refusal(Archive(pkl)), "refused pickle global " + module + "." + name);
  }
  try {
    CheckTorchPickle(Archive(Pkl().Call("posix", "system", "touch MARKER").Stop()));
    FAIL() << "accepted";
  } catch (const PickleRefused& e) {
    EXPECT_EQ(e.name(), "posix.system");
  }
}

TEST(PickleCheck, RefusesAReduceNestedInALegitStateDict) {
  // {"model": {"w": tensor, "b": [posix.system("touch MARKER")]}}
  const std::string pkl = Pkl()
                              .Op('}')
                              .Str("model")
                              .Op('}')
                              .Op('(')
                              .Str("w")
                              .Tensor("0", 2, 0, {2}, {1})
                              .Str("b")
                              .Op(']')
                              .Call("posix", "system", "touch MARKER")
                              .Op('a')
                              .Op('u')
                              .Op('s')
                              .Stop();
  EXPECT_EQ(Refusal(Archive(pkl, {{"data/0", Floats({1, 2})}})),
            "refused pickle global posix.system");
}

TEST(PickleCheck, RefusesEveryOtherWayToReachCode) {
  const std::vector<std::pair<Pkl, std::string>> cases = {
      {Pkl().Str("posix").Str("system").Op(0x93).Str("x").Op(0x85).Op('R'),
       "global posix.system"},                                                  // STACK_GLOBAL
      {Pkl().Op('(').Str("x").Raw("iposix\nsystem\n"), "global posix.system"},  // INST
      {Pkl().Op('(').Global("collections", "OrderedDict").Op('o'),
       "OBJ of collections.OrderedDict"},
      {Pkl().Global("collections", "OrderedDict").Op(')').Op(0x81),
       "NEWOBJ of collections.OrderedDict"},
      {Pkl().Op('}').Op('}').Op('b'), "BUILD of a dict"},
      {Pkl().Op(0x82).Op(1), "extension code (a copyreg global)"},
      // A storage type is an integer to LibTorch; REDUCE would call the global it numbers.
      {Pkl().Global("torch", "FloatStorage").Int(1 << 30).Op(0x85).Op('R'),
       "REDUCE of torch.FloatStorage"},
      {Pkl().Global("collections", "OrderedDict").Op('K').Op(0).Op(')').Op('R'),
       "REDUCE of an int"},
  };
  for (const auto& [pkl, what] : cases) {
    EXPECT_EQ(Refusal(Archive(pkl.Stop())), "refused pickle " + what);
  }
}

TEST(PickleCheck, BoundsMemoNestingCountsAndLengths) {
  const std::vector<std::pair<Pkl, std::string>> cases = {
      {Pkl().Op('N').Op('r').Le(0xffffffff, 4), "memo index 4294967295 out of order"},
      {Pkl().Op('N').Op('q').Op(1), "memo index 1 out of order (next is 0)"},
      {Pkl().Op('h').Op(5), "memo index 5 never stored"},
      {Pkl().Op('X').Le(0xffffffff, 4), "an entry of 4294967295 bytes runs past the end"},
      {Pkl().Raw(std::string(1000000, '(')), "MARKs nested deeper than srpose reads"},
      {Pkl().Op('N').Raw(std::string(200000, '\x85')), "containers nested deeper"},
      {Pkl().Raw(std::string(300000, 'N')), "more values on the stack than srpose reads"},
      // A list filled after it was nested (the only way to a cycle), or with itself.
      {Pkl().Op(']').Op('q').Op(0).Op(']').Op('q').Op(1).Op('a').Op('h').Op(1).Op('h').Op(0).Op(
           'a'),
       "a container filled after it was nested"},
      {Pkl().Op(']').Op('q').Op(0).Op('h').Op(0).Op('a'), "a container inside itself"},
      {Pkl().Op('R'), "stack underflow"},
      {Pkl().Op('(').Op('N').Op(0x86), "stack underflow"},  // TUPLE2 across a MARK
      {Pkl().Op('N').Op('t'), "no MARK for this opcode"},
      {Pkl().Op('(').Op('N').Op('d'), "a dict of an odd number of keys and values"},
      {Pkl().Op(0x8a).Op(9), "an integer wider than 64 bits"},
      {Pkl().Op(0x8c).Op(1).Raw("x"), "opcode 140, which torch checkpoints do not use"},
      {Pkl().Op('N').Op('N'), "STOP with 2 values"},
  };
  for (const auto& [pkl, what] : cases) {
    EXPECT_NE(Verdict(Archive(pkl.Stop())).find(what), std::string::npos)
        << what << " / " << Verdict(Archive(pkl.Stop()));
  }
  EXPECT_NE(Verdict(Archive(std::string("\x80\x04N.", 4))).find("not protocol 2"),
            std::string::npos);
  EXPECT_NE(Verdict(Archive(Pkl().Op('N').Stop().substr(0, 3))).find("no STOP"), std::string::npos);
}

TEST(PickleCheck, KeepsTensorsInsideTheirStorageAndStoragesInsideTheirRecord) {
  const auto verdict = [](const Pkl& pkl, const std::string& record) {
    return Verdict(Archive(pkl.Stop(), {{"data/0", record}}));
  };
  const std::string four = Floats({1, 2, 3, 4});
  EXPECT_EQ(verdict(Pkl().Tensor("0", 4, 0, {2, 2}, {2, 1}), four), "");
  EXPECT_EQ(verdict(Pkl().Tensor("0", 4, 0, {0, 1 << 30}, {1, 1}), four), "");  // empty
  EXPECT_NE(verdict(Pkl().Tensor("1", 4, 0, {4}, {1}), four).find("no record data/1"),
            std::string::npos);
  EXPECT_NE(verdict(Pkl().Tensor("0", 1 << 30, 0, {4}, {1}), four)
                .find("record data/0 holds 16 bytes, its storage claims 1073741824 x 4"),
            std::string::npos);
  EXPECT_NE(verdict(Pkl().Tensor("0", 4, 1, {2, 2}, {2, 1}), four).find("runs past its storage"),
            std::string::npos);
  EXPECT_NE(verdict(Pkl().Tensor("0", 4, 4, {1}, {1}), four).find("offset 4 outside"),
            std::string::npos);
  // Stride 0 over one element: 2^30 elements LibTorch would hand to the model.
  EXPECT_NE(verdict(Pkl().Tensor("0", 4, 0, {1 << 30}, {0}), four).find("larger than its storage"),
            std::string::npos);
}

TEST(PickleCheck, ReadsTheArchiveAsLibTorchDoes) {
  const std::string pkl = Pkl().Op('N').Stop();
  EXPECT_NE(Verdict(SerializeZip({{"a/data.pkl", pkl}, {"a/data.pkl", pkl}}, false))
                .find("a/data.pkl appears twice"),
            std::string::npos);
  EXPECT_NE(Verdict(SerializeZip({{"a/data.pkl", pkl}, {"b/data.pkl", pkl}}, false))
                .find("more than one <archive>/data.pkl"),
            std::string::npos);
  EXPECT_NE(Verdict(SerializeZip({{"a/data.pkl", pkl}}, true)).find("is compressed"),
            std::string::npos);
  EXPECT_NE(Verdict(SerializeZip({{"a/other.pkl", pkl}}, false)).find("no <archive>/data.pkl"),
            std::string::npos);
  EXPECT_EQ(Verdict(SerializeZip({{"a/data.pkl", pkl}}, false)), "");
}

TEST(PickleCheck, KnowsLightningGlobals) {
  EXPECT_TRUE(IsLightningGlobal("lightning.fabric.utilities.data.AttributeDict"));
  EXPECT_TRUE(IsLightningGlobal("pytorch_lightning.utilities.parsing.AttributeDict"));
  EXPECT_FALSE(IsLightningGlobal("lightningx.evil"));
  EXPECT_FALSE(IsLightningGlobal("posix.system"));
}

}  // namespace
}  // namespace srpose
