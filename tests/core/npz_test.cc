#include "srpose/core/npz.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <fstream>

#include "srpose/core/error.h"
#include "srpose/core/file_io.h"
#include "testing/testing.h"

namespace srpose {
namespace {

void ExpectErrorContains(const std::function<void()>& f, const std::string& fragment) {
  try {
    f();
    FAIL() << "no error; expected one containing '" << fragment << "'";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

TEST(Npz, RoundTripsEveryDtypeStoredAndDeflated) {
  NpzArrays arrays;
  arrays["f32"] = FromTensor(torch::randn({3, 4}));
  arrays["f64"] = FromTensor(torch::randn({2, 2, 2}, torch::kFloat64));
  arrays["i64"] = FromTensor(torch::randint(-1000, 1000, {5}, torch::kInt64));
  arrays["i32"] = FromTensor(torch::randint(-1000, 1000, {5}, torch::kInt32));
  arrays["i16"] = FromTensor(torch::randint(-1000, 1000, {5}, torch::kInt16));
  arrays["i8"] = FromTensor(torch::randint(-100, 100, {5}, torch::kInt8));
  arrays["u8"] = FromTensor(torch::randint(0, 255, {7}, torch::kUInt8));
  arrays["b"] = FromTensor(torch::rand({6}) > 0.5);
  arrays["scalar"] = FromTensor(torch::tensor(3.5));
  arrays["empty"] = FromTensor(torch::zeros({0, 2}));
  const auto dir = testing::TempDir();
  for (bool compress : {false, true}) {
    const std::string path = dir + (compress ? "/c.npz" : "/s.npz");
    WriteNpz(path, arrays, compress);
    const NpzArrays back = ReadNpz(path);
    ASSERT_EQ(back.size(), arrays.size());
    for (const auto& [key, array] : arrays) {
      const auto& b = back.at(key);
      EXPECT_EQ(b.type, array.type) << key;
      EXPECT_EQ(b.shape, array.shape) << key;
      EXPECT_EQ(b.data, array.data) << key;
    }
  }
}

TEST(Npz, ReadsNumpyWrittenFilesIncludingFortranBigEndianAndCompressed) {
  const auto dir = testing::TempDir();
  const std::string script = dir + "/make.py";
  std::ofstream(script)
      << "import numpy as np, sys\n"
         "a = np.arange(24, dtype=np.float32).reshape(2, 3, 4)\n"
         "np.savez_compressed(sys.argv[1] + '/c.npz', a=a,\n"
         "  f=np.asfortranarray(a), be=a.astype('>f8'), u16=np.arange(5, dtype=np.uint16) * 1000,\n"
         "  u32=np.array([4000000000], dtype=np.uint32))\n";
  std::string out;
  ASSERT_EQ(testing::RunCommand("/usr/bin/python3 " + script + " " + dir, &out), 0) << out;
  const NpzArrays arrays = ReadNpz(dir + "/c.npz");
  const auto expected = torch::arange(24, torch::kFloat32).reshape({2, 3, 4});
  EXPECT_TRUE(torch::equal(ToTensor(arrays.at("a"), "a"), expected));
  EXPECT_TRUE(torch::equal(ToTensor(arrays.at("f"), "f"), expected));
  EXPECT_TRUE(torch::equal(ToTensor(arrays.at("be"), "be"), expected.to(torch::kFloat64)));
  EXPECT_TRUE(
      torch::equal(ToTensor(arrays.at("u16"), "u16"), torch::arange(5, torch::kInt32) * 1000));
  EXPECT_EQ(ToTensor(arrays.at("u32"), "u32").item<int64_t>(), 4000000000LL);
}

TEST(Npz, NumpyReadsOurFiles) {
  const auto dir = testing::TempDir();
  NpzArrays arrays;
  arrays["x"] = FromTensor(torch::arange(6, torch::kFloat32).reshape({2, 3}));
  WriteNpz(dir + "/ours.npz", arrays, true);
  std::string out;
  ASSERT_EQ(testing::RunCommand("/usr/bin/python3 -c \"import numpy as np; z = np.load('" + dir +
                                    "/ours.npz'); print(z['x'].sum(), z['x'].shape)\"",
                                &out),
            0)
      << out;
  EXPECT_NE(out.find("15.0 (2, 3)"), std::string::npos) << out;
}

TEST(Npz, RefusesTruncatedAndCorruptFiles) {
  const auto dir = testing::TempDir();
  NpzArrays arrays;
  arrays["x"] = FromTensor(torch::randn({100}));
  const std::string bytes = SerializeNpz(arrays, false);
  ExpectErrorContains([&] { ParseNpz(bytes.substr(0, bytes.size() / 2), "t.npz"); }, "t.npz");
  ExpectErrorContains([&] { ParseNpz("", "e.npz"); }, "e.npz");
  ExpectErrorContains([&] { ParseNpz("not a zip at all, just text.........", "x.npz"); },
                      "not an npz");
  std::string flipped = bytes;
  flipped[200] ^= 0x5a;  // inside the array data
  ExpectErrorContains([&] { ParseNpz(flipped, "c.npz"); }, "CRC");
  ExpectErrorContains([&] { ReadNpz(dir + "/missing.npz"); }, "no such file");
}

TEST(Npz, RefusesUnsupportedDtypesAndBadHeaders) {
  NpyArray a = FromTensor(torch::zeros({2}));
  std::string npy = SerializeNpy(a);
  std::string complex = npy;
  complex.replace(complex.find("<f4"), 3, "<c8");
  ExpectErrorContains([&] { ParseNpy(complex, "c.npy"); }, "unsupported dtype");
  std::string structured = npy;
  structured.replace(structured.find("'<f4'"), 5, "[('a', '<f4')]");
  ExpectErrorContains([&] { ParseNpy(structured, "s.npy"); }, "structured");
  ExpectErrorContains([&] { ParseNpy(npy.substr(0, npy.size() - 3), "short.npy"); }, "truncated");
  ExpectErrorContains([&] { ParseNpy("\x93NUMPX\x01\x00", "m.npy"); }, "bad magic");
}

TEST(Npz, MemberNamesMissingKeys) {
  NpzArrays arrays;
  arrays["a"] = FromTensor(torch::zeros({1}));
  ExpectErrorContains([&] { Member(arrays, "b", "f.npz"); }, "missing array 'b' (present: a)");
}

TEST(FileIo, AtomicWriteReplacesWholeFile) {
  const auto dir = testing::TempDir();
  const std::string path = dir + "/f.bin";
  WriteFileAtomic(path, "first version");
  WriteFileAtomic(path, "second");
  EXPECT_EQ(ReadFile(path), "second");
  ExpectErrorContains([&] { WriteFileAtomic(dir + "/no/such/dir/f", "x"); }, "cannot write");
}

}  // namespace
}  // namespace srpose
