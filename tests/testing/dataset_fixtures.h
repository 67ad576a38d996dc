// Helpers for the dataset tests: tiny files in the real layouts, written by the tests.
#pragma once

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <sstream>
#include <string>

#include "srpose/core/npz.h"
#include "srpose/datasets/options.h"

namespace srpose::testing {

inline void WriteText(const std::string& path, const std::string& text) {
  std::filesystem::create_directories(std::filesystem::path(path).parent_path());
  std::ofstream(path) << text;
}

inline void WriteImage(const std::string& path, int width, int height, int seed = 0) {
  std::filesystem::create_directories(std::filesystem::path(path).parent_path());
  cv::Mat image(height, width, CV_8UC3);
  cv::randu(image, cv::Scalar::all(seed % 50), cv::Scalar::all(255));
  ASSERT_TRUE(cv::imwrite(path, image)) << path;
}

// A random rotation (uniform-ish) from a seeded generator.
inline Eigen::Matrix3d RandomRotation(std::mt19937_64* rng, double max_angle_rad = M_PI) {
  std::normal_distribution<double> n(0, 1);
  Eigen::Vector3d axis(n(*rng), n(*rng), n(*rng));
  const double angle = std::uniform_real_distribution<double>(0, max_angle_rad)(*rng);
  return Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
}

inline Eigen::Vector3d RandomVector(std::mt19937_64* rng, double scale = 1.0) {
  std::uniform_real_distribution<double> u(-scale, scale);
  return Eigen::Vector3d(u(*rng), u(*rng), u(*rng));
}

template <class T>
NpyArray MakeArray(NpyType type, std::vector<int64_t> shape, const std::vector<T>& values) {
  NpyArray a;
  a.type = type;
  a.shape = std::move(shape);
  a.data.resize(values.size() * sizeof(T));
  std::memcpy(a.data.data(), values.data(), a.data.size());
  return a;
}

inline std::string Matrix4Text(const Eigen::Matrix4d& m) {
  std::ostringstream out;
  out.precision(17);
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) out << m(r, c) << (c < 3 ? " " : "\n");
  }
  return out.str();
}

// Runs a Python snippet on Debian's /usr/bin/python3 (numpy available); returns its status.
inline int RunPython(const std::string& dir, const std::string& code) {
  const std::string script = dir + "/snippet.py";
  WriteText(script, code);
  return std::system(("/usr/bin/python3 " + script + " > " + dir + "/python.log 2>&1").c_str());
}

inline std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

inline std::string ReadLog(const std::string& dir) { return ReadText(dir + "/python.log"); }

// The message of the srpose::Error thrown by f, or "" when nothing was thrown.
template <class F>
std::string ErrorOf(F&& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

// A Matterport root under dir/mp3d: cached_set_{train,val}.json (the same `pairs` pairs)
// and their 640x480 textured images; returns the root.
inline std::string WriteMatterportPairs(const std::string& dir, int pairs) {
  const std::string root = dir + "/mp3d";
  const std::string prefix = "/Pool1/users/jinlinyi/dataset/mp3d_rpnet_v4_sep20/rgb/house";
  nlohmann::json data = nlohmann::json::array();
  for (int i = 0; i < pairs; ++i) {
    const std::string a = std::to_string(i) + "_a.png", b = std::to_string(i) + "_b.png";
    WriteImage(root + "/rgb/house/" + a, 640, 480, 2 * i);
    WriteImage(root + "/rgb/house/" + b, 640, 480, 2 * i + 1);
    data.push_back(
        {{"0", {{"file_name", prefix + "/" + a}}},
         {"1", {{"file_name", prefix + "/" + b}}},
         {"rel_pose", {{"position", {0.1 * i, -0.2, 0.3}}, {"rotation", {1, 0, 0, 0}}}}});
  }
  for (const char* split : {"train", "val"}) {
    WriteText(root + "/mp3d_planercnn_json/cached_set_" + std::string(split) + ".json",
              nlohmann::json{{"data", data}}.dump());
  }
  return root;
}

}  // namespace srpose::testing
