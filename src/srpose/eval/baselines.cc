#include "srpose/eval/baselines.h"

#include <torch/torch.h>

#include <Eigen/Dense>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <random>

#include "srpose/core/error.h"

namespace srpose::eval {
namespace {

// Nearest neighbour of every row and whether it passes the ratio test.
void NearestWithRatio(const torch::Tensor& dist, double ratio, torch::Tensor* nn,
                      torch::Tensor* pass) {
  if (ratio > 0 && dist.size(1) >= 2) {
    const auto top = dist.topk(2, 1, /*largest=*/false);
    *nn = std::get<1>(top).select(1, 0);
    const auto d = std::get<0>(top);
    *pass = d.select(1, 0) < ratio * d.select(1, 1);
  } else {
    *nn = dist.argmin(1);
    *pass = torch::ones({dist.size(0)}, torch::kBool);
  }
}

std::vector<cv::Point2d> Normalise(const std::vector<Eigen::Vector2d>& points,
                                   const Eigen::Matrix3d& K) {
  const Eigen::Matrix3d K_inv = K.inverse();
  std::vector<cv::Point2d> out;
  for (const auto& p : points) {
    const Eigen::Vector3d n = K_inv * p.homogeneous();
    out.emplace_back(n.x() / n.z(), n.y() / n.z());
  }
  return out;
}

}  // namespace

std::vector<std::pair<int, int>> MutualNearestNeighbours(const torch::Tensor& descriptors0,
                                                         const torch::Tensor& descriptors1,
                                                         double ratio) {
  SRPOSE_CHECK(descriptors0.dim() == 2 && descriptors1.dim() == 2 &&
                   descriptors0.size(1) == descriptors1.size(1),
               "mutual NN: descriptors must be [N, D] and [M, D], got ", descriptors0.sizes(),
               " and ", descriptors1.sizes());
  if (descriptors0.size(0) == 0 || descriptors1.size(0) == 0) return {};
  torch::NoGradGuard no_grad;
  const auto d0 = descriptors0.to(torch::kCPU, torch::kFloat32);
  const auto d1 = descriptors1.to(torch::kCPU, torch::kFloat32);
  const auto dist = torch::cdist(d0.unsqueeze(0), d1.unsqueeze(0)).squeeze(0);
  torch::Tensor nn01, pass01, nn10, pass10;
  NearestWithRatio(dist, ratio, &nn01, &pass01);
  NearestWithRatio(dist.t(), ratio, &nn10, &pass10);
  const auto a = nn01.contiguous(), b = nn10.contiguous();
  const auto p0 = pass01.contiguous(), p1 = pass10.contiguous();
  const int64_t* ap = a.data_ptr<int64_t>();
  const int64_t* bp = b.data_ptr<int64_t>();
  const bool* p0p = p0.data_ptr<bool>();
  const bool* p1p = p1.data_ptr<bool>();
  std::vector<std::pair<int, int>> matches;
  for (int64_t i = 0; i < a.size(0); ++i) {
    const int64_t j = ap[i];
    if (bp[j] == i && p0p[i] && p1p[j])
      matches.emplace_back(static_cast<int>(i), static_cast<int>(j));
  }
  return matches;
}

PoseEstimate EstimateEssentialPose(const std::vector<Eigen::Vector2d>& points0,
                                   const std::vector<Eigen::Vector2d>& points1,
                                   const Eigen::Matrix3d& K0, const Eigen::Matrix3d& K1,
                                   const EssentialOptions& options) {
  SRPOSE_CHECK(points0.size() == points1.size(), "essential pose: ", points0.size(), " vs ",
               points1.size(), " points");
  PoseEstimate best;
  if (points0.size() < 5) return best;
  const auto n0 = Normalise(points0, K0), n1 = Normalise(points1, K1);
  const double focal = (K0(0, 0) + K0(1, 1) + K1(0, 0) + K1(1, 1)) / 4.0;
  cv::setRNGSeed(static_cast<int>(options.seed & 0x7fffffff));
  cv::Mat mask;
  const cv::Mat E =
      cv::findEssentialMat(n0, n1, cv::Mat::eye(3, 3, CV_64F), cv::RANSAC, options.confidence,
                           options.pixel_threshold / focal, options.max_iterations, mask);
  if (E.empty() || E.cols != 3 || E.rows % 3 != 0) return best;
  for (int k = 0; k < E.rows / 3; ++k) {
    cv::Mat R, t, m = mask.clone();
    const int inliers =
        cv::recoverPose(E.rowRange(3 * k, 3 * k + 3), n0, n1, cv::Mat::eye(3, 3, CV_64F), R, t, m);
    if (inliers <= best.inliers) continue;
    best.ok = true;
    best.inliers = inliers;
    cv::cv2eigen(R, best.pose.R);
    cv::Mat t64;
    t.convertTo(t64, CV_64F);
    best.pose.t = Eigen::Vector3d(t64.at<double>(0), t64.at<double>(1), t64.at<double>(2));
    best.inlier_mask.assign(m.begin<uint8_t>(), m.end<uint8_t>());
  }
  return best;
}

PoseEstimate FitRigid(const std::vector<Eigen::Vector3d>& X0,
                      const std::vector<Eigen::Vector3d>& X1) {
  SRPOSE_CHECK(X0.size() == X1.size(), "rigid fit: ", X0.size(), " vs ", X1.size(), " points");
  PoseEstimate e;
  if (X0.size() < 3) return e;
  Eigen::Vector3d c0 = Eigen::Vector3d::Zero(), c1 = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < X0.size(); ++i) c0 += X0[i], c1 += X1[i];
  c0 /= X0.size(), c1 /= X1.size();
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < X0.size(); ++i) H += (X0[i] - c0) * (X1[i] - c1).transpose();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  if (svd.singularValues()(1) < 1e-12 * std::max(1.0, svd.singularValues()(0))) return e;
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1 : 1;
  e.pose.R = svd.matrixV() * D * svd.matrixU().transpose();
  e.pose.t = c1 - e.pose.R * c0;
  e.ok = true;
  e.inliers = static_cast<int>(X0.size());
  e.inlier_mask.assign(X0.size(), 1);
  return e;
}

PoseEstimate EstimateProcrustesPose(const std::vector<Eigen::Vector3d>& X0,
                                    const std::vector<Eigen::Vector3d>& X1,
                                    const ProcrustesOptions& options) {
  SRPOSE_CHECK(X0.size() == X1.size(), "Procrustes: ", X0.size(), " vs ", X1.size(), " points");
  const int n = static_cast<int>(X0.size());
  if (n < 3) return {};
  std::mt19937_64 rng(options.seed);
  std::uniform_int_distribution<int> pick(0, n - 1);
  std::vector<uint8_t> best_mask;
  int best_count = 0;
  for (int it = 0; it < options.iterations; ++it) {
    const int a = pick(rng), b = pick(rng), c = pick(rng);
    if (a == b || b == c || a == c) continue;
    const PoseEstimate guess = FitRigid({X0[a], X0[b], X0[c]}, {X1[a], X1[b], X1[c]});
    if (!guess.ok) continue;
    std::vector<uint8_t> mask(n, 0);
    int count = 0;
    for (int i = 0; i < n; ++i) {
      mask[i] = (guess.pose(X0[i]) - X1[i]).norm() < options.inlier_m;
      count += mask[i];
    }
    if (count > best_count) best_count = count, best_mask = mask;
  }
  if (best_count < 3) return {};
  std::vector<Eigen::Vector3d> in0, in1;
  for (int i = 0; i < n; ++i) {
    if (best_mask[i]) in0.push_back(X0[i]), in1.push_back(X1[i]);
  }
  PoseEstimate e = FitRigid(in0, in1);
  e.inliers = best_count;
  e.inlier_mask = best_mask;
  return e;
}

bool Backproject(const cv::Mat& depth, const Eigen::Matrix3d& K, const Eigen::Vector2d& pixel,
                 Eigen::Vector3d* point) {
  if (depth.empty()) return false;
  SRPOSE_CHECK(depth.type() == CV_32F, "depth map must be CV_32F metres, got type ", depth.type());
  const int u = static_cast<int>(std::lround(pixel.x())),
            v = static_cast<int>(std::lround(pixel.y()));
  if (u < 0 || v < 0 || u >= depth.cols || v >= depth.rows) return false;
  const float z = depth.at<float>(v, u);
  if (!(z > 0) || !std::isfinite(z)) return false;
  *point = z * (K.inverse() * pixel.homogeneous());
  return true;
}

}  // namespace srpose::eval
