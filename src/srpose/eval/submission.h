// The map-free benchmark submission (docs/DATA.md 7.4): a stored ZIP without folders holding
// one pose_<scene>.txt per scene, each line
//   seq1/frame_XXXXX.jpg qw qx qy qz tx ty tz 0
// (quaternion of the predicted R_0to1, w first, w >= 0; t the predicted t_0to1; six
// decimals, single spaces, confidence 0), lines joined by '\n' without a trailing newline,
// queries in dataset (poses.txt) order. Our reader parses the same format back.
#pragma once

#include <Eigen/Core>
#include <map>
#include <string>
#include <vector>

namespace srpose::eval {

struct SubmissionPose {
  std::string frame;  // "seq1/frame_00012.jpg"
  Eigen::Vector4d q_wxyz = Eigen::Vector4d(1, 0, 0, 0);
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  double confidence = 0;
};

using Submission = std::map<std::string, std::vector<SubmissionPose>>;  // scene -> poses

// One line of pose_<scene>.txt.
std::string SubmissionLine(const SubmissionPose& pose);

std::string SerializeSubmission(const Submission& submission);
void WriteSubmission(const std::string& path, const Submission& submission);
// Throws naming the archive, the member and the line for anything off the format.
Submission ParseSubmission(const std::string& bytes, const std::string& name);
Submission ReadSubmission(const std::string& path);

}  // namespace srpose::eval
