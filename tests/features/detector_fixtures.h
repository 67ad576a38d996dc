// Parity fixtures of the released DISK / ALIKED implementations (tests/data/detectors,
// README there): loading a case, running a detector on its image, and comparing the
// output with the reference as keypoint sets.
#pragma once

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

#include "srpose/core/npz.h"
#include "srpose/features/detector.h"
#include "testing/testing.h"

namespace srpose::testing {

inline std::string DetectorData(const std::string& name) {
  return SourceDir() + "/tests/data/detectors/" + name;
}

struct DetectorCase {
  NpzArrays arrays;
  nlohmann::json config;
  cv::Mat image;  // BGR, 8-bit: the uint8 RGB `image` of the case, channels reversed

  torch::Tensor Get(const std::string& key) const { return ToTensor(arrays.at(key), key); }
};

inline DetectorCase LoadDetectorCase(const std::string& file) {
  DetectorCase c;
  c.arrays = ReadNpz(DetectorData(file));
  const NpyArray& config = Member(c.arrays, "config", file);
  c.config = nlohmann::json::parse(config.data.begin(), config.data.end());
  const auto rgb = c.Get("image").contiguous();
  const cv::Mat view(static_cast<int>(rgb.size(0)), static_cast<int>(rgb.size(1)), CV_8UC3,
                     rgb.data_ptr<uint8_t>());
  cv::cvtColor(view, c.image, cv::COLOR_RGB2BGR);
  return c;
}

// The case's detector on its image as the fixture ran it: no resize, its max keypoints,
// threshold 0, weights from tests/data/detectors/`weights`.
inline Features RunCase(const DetectorCase& c, const std::string& name, const std::string& model,
                        const std::string& weights, const std::string& precision = "fp32") {
  DetectorOptions options;
  options.precision = precision;
  options.name = name;
  options.aliked_model = model.empty() ? options.aliked_model : model;
  options.resize = "none";
  options.max_keypoints = c.config.at("max_num_keypoints").get<int>();
  options.threshold = c.config.value("detection_threshold", 0.0);
  return MakeDetector(options, LoadExtractorWeights(DetectorData(weights)))->DetectOne(c.image);
}

// `srpose detect` on `image` (a file of tests/data/detectors) as the fixtures ran: no
// resize, threshold 0; returns the npz it wrote (empty on failure, with the output logged).
inline NpzArrays DetectCli(const std::string& flags, const std::string& image, int max_keypoints) {
  const std::string out = TempDir() + "/features.npz";
  std::string log;
  const int status = RunCommand(SrposeBinary() + " detect " + flags + " --image " +
                                    DetectorData(image) + " --resize none --max-keypoints " +
                                    std::to_string(max_keypoints) + " --threshold 0 --out " + out,
                                &log);
  EXPECT_EQ(status, 0) << log;
  std::printf("%s", log.c_str());
  return status == 0 ? ReadNpz(out) : NpzArrays{};
}

struct Parity {
  int64_t got = 0, want = 0, matched = 0;          // matched: reference keypoints within 1e-3 px
  double keypoint = 0, score = 0, descriptor = 0;  // max abs differences over matched pairs
};

// Pairs each reference keypoint with the nearest detected one (one to one).
inline Parity CompareWithReference(const Features& got, const torch::Tensor& keypoints,
                                   const torch::Tensor& scores, const torch::Tensor& descriptors) {
  Parity p;
  p.got = got.size();
  p.want = keypoints.size(0);
  if (p.got == 0 || p.want == 0) return p;
  const auto distance =
      torch::cdist(keypoints.to(torch::kFloat64), got.keypoints.to(torch::kFloat64), 2.0,
                   /*exact, no matrix product=*/2);
  const auto [nearest, index] = distance.min(1);
  const auto used = std::get<0>(torch::_unique(index)).numel();
  const auto ok = nearest <= 1e-3;
  p.matched = std::min<int64_t>(ok.sum().item<int64_t>(), used);
  const auto mine = index.masked_select(ok);
  const auto theirs = torch::nonzero(ok).squeeze(1);
  p.keypoint = nearest.masked_select(ok).max().item<double>();
  p.score = MaxAbsDiff(got.scores.index({mine}), scores.index({theirs}));
  p.descriptor = MaxAbsDiff(got.descriptors.index({mine}), descriptors.index({theirs}));
  return p;
}

// The required agreement: the same keypoint set within 1e-3 px, scores within 5e-5 and
// descriptors within 1e-4; the numbers are printed for the record.
inline void ExpectParity(const std::string& what, const Parity& p) {
  std::printf(
      "parity %s: %lld / %lld keypoints matched (%lld detected), max |dxy| %.3g px, "
      "max |dscore| %.3g, max |ddesc| %.3g\n",
      what.c_str(), static_cast<long long>(p.matched), static_cast<long long>(p.want),
      static_cast<long long>(p.got), p.keypoint, p.score, p.descriptor);
  EXPECT_EQ(p.got, p.want) << what;
  EXPECT_EQ(p.matched, p.want) << what;
  EXPECT_LE(p.keypoint, 1e-3) << what;
  EXPECT_LE(p.score, 5e-5) << what;
  EXPECT_LE(p.descriptor, 1e-4) << what;
}

// bf16 against the released float32 output of a case: the share of bf16 keypoints within
// 1 px of a reference one and the cosine of their descriptors (printed; the bounds sit below
// what the fixtures measured).
inline void ExpectBf16Agreement(const std::string& what, const Features& got,
                                const DetectorCase& c) {
  const auto want_k = c.Get("keypoints").to(torch::kFloat32);
  const auto want_d = c.Get("descriptors").to(torch::kFloat32);
  const auto [nearest, index] = torch::cdist(got.keypoints, want_k).min(1);
  const auto matched = nearest <= 1.0;
  const double share = matched.to(torch::kFloat64).mean().item<double>();
  const auto cosine =
      (got.descriptors * want_d.index_select(0, index)).sum(1).masked_select(matched);
  std::printf(
      "bf16 %s: %lld of %lld keypoints within 1 px of fp32 (%.1f%%), descriptor "
      "cosine mean %.4f, min %.4f\n",
      what.c_str(), static_cast<long long>(matched.sum().item<int64_t>()),
      static_cast<long long>(got.size()), 100 * share, cosine.mean().item<double>(),
      cosine.min().item<double>());
  EXPECT_GE(got.size(), 0.95 * want_k.size(0)) << what;  // DISK keeps the maxima it finds
  EXPECT_GT(share, 0.85) << what;
  EXPECT_GT(cosine.mean().item<double>(), 0.98) << what;
}

}  // namespace srpose::testing
