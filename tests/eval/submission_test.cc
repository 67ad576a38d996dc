#include "srpose/eval/submission.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "srpose/core/error.h"
#include "srpose/core/zip.h"
#include "srpose/geometry/rotation.h"
#include "testing/testing.h"

namespace srpose::eval {
namespace {

constexpr double kPi = 3.14159265358979323846;

TEST(Submission, QuaternionIsWFirstWithNonNegativeW) {
  // Rz(90): q = (cos 45, 0, 0, sin 45); Rz(270) = Rz(-90): w = cos(135) < 0 flips the sign,
  // giving (cos 45, 0, 0, -sin 45).
  const double h = std::sqrt(0.5);
  const auto q = geometry::MatrixToQuaternion(
      Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix());
  EXPECT_TRUE(q.isApprox(Eigen::Vector4d(h, 0, 0, h), 1e-12));
  const auto r = geometry::MatrixToQuaternion(
      Eigen::AngleAxisd(1.5 * kPi, Eigen::Vector3d::UnitZ()).toRotationMatrix());
  EXPECT_TRUE(r.isApprox(Eigen::Vector4d(h, 0, 0, -h), 1e-12));
}

TEST(Submission, ExactLineAndArchiveFormat) {
  SubmissionPose p{"seq1/frame_00005.jpg", {1, 0, 0, 0}, {0.5, -0.25, 1.0 / 3}, 0};
  EXPECT_EQ(
      SubmissionLine(p),
      "seq1/frame_00005.jpg 1.000000 0.000000 0.000000 0.000000 0.500000 -0.250000 0.333333 0");
  Submission s;
  s["s00460"] = {p, {"seq1/frame_00010.jpg", {0.5, 0.5, 0.5, 0.5}, {0, 0, 0}, 0}};
  const auto members = ParseZip(SerializeSubmission(s), "sub.zip");
  ASSERT_EQ(members.size(), 1u);
  EXPECT_EQ(members[0].name, "pose_s00460.txt");
  EXPECT_EQ(members[0].method, 0);  // stored
  // Two lines joined by '\n', no trailing newline.
  EXPECT_EQ(std::count(members[0].data.begin(), members[0].data.end(), '\n'), 1);
  EXPECT_NE(members[0].data.back(), '\n');
}

TEST(Submission, RoundTripsThroughOurReader) {
  Submission s;
  for (int scene = 0; scene < 3; ++scene) {
    for (int f = 0; f < 4; ++f) {
      const Eigen::Matrix3d R =
          Eigen::AngleAxisd(0.1 * (f + 1), Eigen::Vector3d(1, scene, 2).normalized())
              .toRotationMatrix();
      s["s0000" + std::to_string(scene)].push_back(
          {"seq1/frame_0000" + std::to_string(f) + ".jpg", geometry::MatrixToQuaternion(R),
           Eigen::Vector3d(0.1 * f, -0.2, 0.05 * scene), 0});
    }
  }
  const std::string path = testing::TempDir() + "/submission.zip";
  WriteSubmission(path, s);
  const Submission back = ReadSubmission(path);
  ASSERT_EQ(back.size(), s.size());
  for (const auto& [scene, poses] : s) {
    ASSERT_EQ(back.at(scene).size(), poses.size());
    for (size_t i = 0; i < poses.size(); ++i) {
      EXPECT_EQ(back.at(scene)[i].frame, poses[i].frame);
      EXPECT_LT((back.at(scene)[i].q_wxyz - poses[i].q_wxyz).cwiseAbs().maxCoeff(), 5e-7);
      EXPECT_LT((back.at(scene)[i].t - poses[i].t).cwiseAbs().maxCoeff(), 5e-7);
      EXPECT_EQ(back.at(scene)[i].confidence, 0.0);
    }
  }
}

TEST(Submission, ReaderRefusesOffFormatArchives) {
  EXPECT_THROW(ParseSubmission(SerializeZip({{"pose_a.txt", "f 1 0 0 0 0 0 0 0\n"}}, false), "t"),
               Error);  // trailing newline
  EXPECT_THROW(ParseSubmission(SerializeZip({{"pose_a.txt", "f 1 0 0 0 0 0 0"}}, false), "t"),
               Error);  // 7 numbers
  EXPECT_THROW(ParseSubmission(SerializeZip({{"dir/pose_a.txt", "f 1 0 0 0 0 0 0 0"}}, false), "t"),
               Error);  // folder
  EXPECT_THROW(ParseSubmission(SerializeZip({{"pose_a.txt", "f 1 0 0 0 0 0 0 0"}}, true), "t"),
               Error);  // deflated
  EXPECT_THROW(ParseSubmission(SerializeZip({{"pose_a.txt", "f  1 0 0 0 0 0 0 0"}}, false), "t"),
               Error);  // double space
  EXPECT_NO_THROW(ParseSubmission(SerializeZip({{"pose_a.txt", "f 1 0 0 0 0 0 0 0"}}, false), "t"));
}

}  // namespace
}  // namespace srpose::eval
