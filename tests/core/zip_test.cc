#include "srpose/core/zip.h"

#include <gtest/gtest.h>

#include <string>

#include "srpose/core/error.h"
#include "srpose/core/npz.h"
#include "testing/testing.h"

namespace srpose {
namespace {

std::vector<ZipMember> Sample() {
  std::string binary;
  for (int i = 0; i < 3000; ++i) binary.push_back(static_cast<char>(i * 7 % 256));
  return {{"pose_s00000.txt", "seq1/frame_00000.jpg 1.000000 0 0 0 0 0 0 0"},
          {"empty.txt", ""},
          {"dir/binary.bin", binary}};
}

TEST(Zip, RoundTripsStoredAndDeflatedInOrder) {
  for (bool compress : {false, true}) {
    const auto members = Sample();
    const auto back = ParseZip(SerializeZip(members, compress), "t.zip");
    ASSERT_EQ(back.size(), members.size());
    for (size_t i = 0; i < members.size(); ++i) {
      EXPECT_EQ(back[i].name, members[i].name);
      EXPECT_EQ(back[i].data, members[i].data);
      EXPECT_EQ(back[i].method, compress ? 8 : 0);
    }
  }
}

TEST(Zip, StoredLayoutIsTheLocalHeaderThenTheBytes) {
  // Local header: signature PK\3\4, 26 bytes of fields, the name, then the data verbatim.
  const std::string bytes = SerializeZip({{"a.txt", "hello"}}, false);
  EXPECT_EQ(bytes.substr(0, 4), std::string("PK\x03\x04", 4));
  EXPECT_EQ(bytes.substr(30, 5), "a.txt");
  EXPECT_EQ(bytes.substr(35, 5), "hello");
  EXPECT_EQ(bytes[8], 0);  // method 0 (stored)
  EXPECT_EQ(bytes[9], 0);
}

TEST(Zip, RefusesCorruptArchivesNamingThem) {
  const std::string bytes = SerializeZip(Sample(), false);
  try {
    ParseZip("short", "s.zip", "a submission");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("s.zip: not a submission"), std::string::npos);
  }
  std::string flipped = bytes;
  flipped[30 + 15 + 5] ^= 1;  // header, 15-byte name, then the 6th data byte
  EXPECT_THROW(ParseZip(flipped, "c.zip"), Error);
  EXPECT_THROW(ParseZip(bytes.substr(0, bytes.size() - 30), "t.zip"), Error);
}

TEST(Zip, FilesAndNpzShareTheFormat) {
  const std::string path = testing::TempDir() + "/a.zip";
  WriteZip(path, Sample(), true);
  EXPECT_EQ(ReadZip(path).size(), 3u);
  // An npz is a zip of <key>.npy members.
  NpzArrays arrays;
  arrays["x"] = FromTensor(torch::arange(6, torch::kFloat32));
  const auto members = ParseZip(SerializeNpz(arrays, false), "x.npz");
  ASSERT_EQ(members.size(), 1u);
  EXPECT_EQ(members[0].name, "x.npy");
  EXPECT_EQ(members[0].data, SerializeNpy(arrays["x"]));
}

}  // namespace
}  // namespace srpose
