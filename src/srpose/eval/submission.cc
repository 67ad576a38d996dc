#include "srpose/eval/submission.h"

#include <Eigen/Geometry>
#include <cstdio>
#include <sstream>

#include "srpose/core/error.h"
#include "srpose/core/file_io.h"
#include "srpose/core/zip.h"

namespace srpose::eval {
namespace {

const std::string kPrefix = "pose_", kSuffix = ".txt";

SubmissionPose ParseLine(const std::string& line, const std::string& where) {
  std::istringstream in(line);
  SubmissionPose p;
  double v[8];
  in >> p.frame;
  for (double& x : v) in >> x;
  std::string extra;
  SRPOSE_CHECK(in && !(in >> extra), where, ": expected 'frame qw qx qy qz tx ty tz conf', got '",
               line, "'");
  SRPOSE_CHECK(line.find("  ") == std::string::npos && line.find('\t') == std::string::npos, where,
               ": fields must be separated by single spaces");
  p.q_wxyz = Eigen::Vector4d(v[0], v[1], v[2], v[3]);
  p.t = Eigen::Vector3d(v[4], v[5], v[6]);
  p.confidence = v[7];
  return p;
}

}  // namespace

std::string SubmissionLine(const SubmissionPose& p) {
  char buf[256];
  std::snprintf(buf, sizeof(buf), "%s %.6f %.6f %.6f %.6f %.6f %.6f %.6f %g", p.frame.c_str(),
                p.q_wxyz[0], p.q_wxyz[1], p.q_wxyz[2], p.q_wxyz[3], p.t.x(), p.t.y(), p.t.z(),
                p.confidence);
  return buf;
}

std::string SerializeSubmission(const Submission& submission) {
  std::vector<ZipMember> members;
  for (const auto& [scene, poses] : submission) {
    SRPOSE_CHECK(!scene.empty() && scene.find('/') == std::string::npos,
                 "submission: bad scene name '", scene, "'");
    std::string text;
    for (size_t i = 0; i < poses.size(); ++i) text += (i ? "\n" : "") + SubmissionLine(poses[i]);
    members.push_back({kPrefix + scene + kSuffix, text});
  }
  return SerializeZip(members, /*compress=*/false);
}

void WriteSubmission(const std::string& path, const Submission& submission) {
  WriteFileAtomic(path, SerializeSubmission(submission));
}

Submission ParseSubmission(const std::string& bytes, const std::string& name) {
  Submission submission;
  for (const auto& member : ParseZip(bytes, name, "a map-free submission")) {
    const std::string& n = member.name;
    const std::string where = name + ":" + n;
    SRPOSE_CHECK(member.method == 0, where, ": members must be stored, not compressed");
    SRPOSE_CHECK(n.size() > kPrefix.size() + kSuffix.size() && n.rfind(kPrefix, 0) == 0 &&
                     n.compare(n.size() - kSuffix.size(), kSuffix.size(), kSuffix) == 0 &&
                     n.find('/') == std::string::npos,
                 where, ": members must be named pose_<scene>.txt at the top level");
    const std::string scene = n.substr(kPrefix.size(), n.size() - kPrefix.size() - kSuffix.size());
    SRPOSE_CHECK(member.data.empty() || member.data.back() != '\n', where,
                 ": no trailing newline allowed");
    std::istringstream in(member.data);
    std::string line;
    auto& poses = submission[scene];
    for (int k = 1; std::getline(in, line); ++k) {
      poses.push_back(ParseLine(line, where + ":" + std::to_string(k)));
    }
  }
  return submission;
}

Submission ReadSubmission(const std::string& path) { return ParseSubmission(ReadFile(path), path); }

}  // namespace srpose::eval
