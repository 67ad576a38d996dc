#include "datasets/synthetic_keypoints.h"

#include <torch/torch.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <functional>
#include <random>

#include "srpose/core/error.h"

namespace srpose {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct Camera {
  Eigen::Matrix3d K;
  int width = 0, height = 0;
};

Camera RandomCamera(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> width(480, 800), aspect(0.5625, 0.75), focal(0.7, 1.3),
      offset(-0.05, 0.05);
  Camera c;
  c.width = static_cast<int>(width(rng));
  c.height = static_cast<int>(c.width * aspect(rng));
  const double f = focal(rng) * c.width;
  c.K << f * (1 + 0.05 * offset(rng)), 0, c.width * (0.5 + offset(rng)), 0, f,
      c.height * (0.5 + offset(rng)), 0, 0, 1;
  return c;
}

Eigen::Vector3d RandomUnit(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0, 1);
  Eigen::Vector3d v(n(rng), n(rng), n(rng));
  return v.normalized();
}

// Keeps pixel x inside the image with its depth positive.
bool Project(const Camera& c, const Eigen::Vector3d& X, Eigen::Vector2d* uv) {
  if (X.z() <= 0.1) return false;
  const Eigen::Vector3d p = c.K * X;
  *uv = p.head<2>() / p.z();
  return uv->x() >= 0 && uv->x() < c.width && uv->y() >= 0 && uv->y() < c.height;
}

torch::Tensor UnitRows(torch::Tensor t) { return t / t.norm(2, -1, true).clamp_min(1e-12); }

}  // namespace

void SyntheticKeypointOptions::Check() const {
  CheckKey(num_keypoints >= 8, "num_keypoints", num_keypoints, "must be >= 8");
  CheckKey(descriptor_dim >= 2, "descriptor_dim", descriptor_dim, "must be >= 2");
  CheckKey(num_points >= 8, "num_points", num_points, "must be >= 8");
  CheckKey(descriptor_clusters >= 0, "descriptor_clusters", descriptor_clusters, "must be >= 0");
  CheckKey(std::isfinite(cluster_spread) && cluster_spread > 0, "cluster_spread", cluster_spread,
           "must be > 0");
  CheckKey(std::isfinite(descriptor_offset) && descriptor_offset >= 0, "descriptor_offset",
           descriptor_offset, "must be >= 0");
  CheckKey(outlier_fraction >= 0 && outlier_fraction < 1, "outlier_fraction", outlier_fraction,
           "must be in [0, 1)");
  CheckKey(max_rotation_deg >= 0 && max_rotation_deg <= 180, "max_rotation_deg", max_rotation_deg,
           "must be in [0, 180]");
  CheckKey(min_translation_m >= 0 && max_translation_m >= min_translation_m, "max_translation_m",
           max_translation_m, "must be >= min_translation_m >= 0");
  CheckKey(min_depth_m > 0.2 && max_depth_m > min_depth_m, "max_depth_m", max_depth_m,
           "must exceed min_depth_m > 0.2");
  CheckKey(train_pairs >= 1 && val_pairs >= 1 && test_pairs >= 1, "train_pairs", train_pairs,
           "every split needs at least one pair");
}

int SyntheticKeypointOptions::PairsIn(const std::string& split) const {
  if (split == "train") return train_pairs;
  if (split == "val") return val_pairs;
  if (split == "test") return test_pairs;
  SRPOSE_FAIL("synthetic_keypoints: unknown split '", split, "' (train, val or test)");
}

PairFeatures MakeSyntheticKeypointPair(const SyntheticKeypointOptions& o, const std::string& split,
                                       size_t index) {
  const uint64_t split_id = std::hash<std::string>{}(split);
  std::seed_seq seq{uint64_t(o.seed), split_id, uint64_t(index)};
  std::mt19937_64 rng(seq);
  std::uniform_real_distribution<double> unit(0, 1);
  const Camera cam0 = RandomCamera(rng), cam1 = RandomCamera(rng);

  // Relative pose: a random axis and angle, camera 1 turned towards the cloud centre.
  const double depth_mid = 0.5 * (o.min_depth_m + o.max_depth_m);
  const double angle = o.max_rotation_deg * kPi / 180.0 * unit(rng);
  const Eigen::Matrix3d R_0to1 = Eigen::AngleAxisd(angle, RandomUnit(rng)).toRotationMatrix();
  const double baseline =
      o.min_translation_m + (o.max_translation_m - o.min_translation_m) * unit(rng);
  const Eigen::Vector3d centre0(0, 0, depth_mid);
  // Camera 1's centre c1 (in frame 0) lies `baseline` away from camera 0; t = -R c1, then
  // shifted so the cloud centre stays near camera 1's optical axis.
  const Eigen::Vector3d c1 = baseline * RandomUnit(rng);
  Eigen::Vector3d t_0to1 = -R_0to1 * c1;
  const Eigen::Vector3d centre1 = R_0to1 * centre0 + t_0to1;
  t_0to1.head<2>() -= 0.8 * centre1.head<2>();

  // The cloud, inside camera 0's frustum.
  std::vector<Eigen::Vector3d> points;
  const Eigen::Matrix3d K0inv = cam0.K.inverse();
  while (static_cast<int>(points.size()) < o.num_points) {
    const Eigen::Vector3d ray =
        K0inv * Eigen::Vector3d(unit(rng) * cam0.width, unit(rng) * cam0.height, 1);
    points.push_back(ray * (o.min_depth_m + (o.max_depth_m - o.min_depth_m) * unit(rng)));
  }
  const int D = o.descriptor_dim;
  torch::Generator gen = at::detail::createCPUGenerator(rng());
  // Nothing extra is drawn when the structure options are off, so those pairs stay as before.
  const auto prototypes = o.descriptor_clusters > 0
                              ? UnitRows(torch::randn({o.descriptor_clusters, D}, gen))
                              : torch::Tensor();
  const auto shared = o.descriptor_offset > 0
                          ? o.descriptor_offset * UnitRows(torch::randn({1, D}, gen).abs())
                          : torch::Tensor();
  auto base_descriptors = [&](int64_t n) {
    if (!prototypes.defined()) return torch::randn({n, D}, gen);
    const auto pick = torch::randint(o.descriptor_clusters, {n}, gen);
    return prototypes.index_select(0, pick) +
           o.cluster_spread * UnitRows(torch::randn({n, D}, gen));
  };
  const auto point_desc = UnitRows(base_descriptors(o.num_points));
  const double desc_sigma = o.descriptor_noise / std::sqrt(double(D));
  std::normal_distribution<double> pix(0, o.pixel_noise);

  auto make_view = [&](const Camera& cam, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                       torch::Tensor* keypoints, torch::Tensor* descriptors) {
    std::vector<int> order(o.num_points);
    for (int i = 0; i < o.num_points; ++i) order[i] = i;
    std::shuffle(order.begin(), order.end(), rng);
    const int inliers = static_cast<int>(o.num_keypoints * (1 - o.outlier_fraction));
    std::vector<float> xy;
    std::vector<int64_t> ids;
    for (int i : order) {
      if (static_cast<int>(ids.size()) >= inliers) break;
      Eigen::Vector2d uv;
      if (!Project(cam, R * points[i] + t, &uv)) continue;
      xy.push_back(static_cast<float>(std::clamp(uv.x() + pix(rng), 0.0, cam.width - 1.0)));
      xy.push_back(static_cast<float>(std::clamp(uv.y() + pix(rng), 0.0, cam.height - 1.0)));
      ids.push_back(i);
    }
    const int64_t n_in = static_cast<int64_t>(ids.size());
    const int64_t n_out = o.num_keypoints - n_in;
    for (int64_t k = 0; k < n_out; ++k) {
      xy.push_back(static_cast<float>(unit(rng) * (cam.width - 1)));
      xy.push_back(static_cast<float>(unit(rng) * (cam.height - 1)));
    }
    auto desc_in = point_desc.index_select(0, torch::tensor(ids, torch::kLong));
    desc_in = desc_in + desc_sigma * torch::randn(desc_in.sizes(), gen);
    const auto desc_out = base_descriptors(n_out);
    *descriptors = UnitRows(torch::cat({desc_in, desc_out}));
    if (shared.defined()) *descriptors = UnitRows(*descriptors + shared);
    *keypoints = torch::tensor(xy).view({o.num_keypoints, 2});
    // Shuffle so inliers are not first.
    const auto perm = torch::randperm(o.num_keypoints, gen);
    *keypoints = keypoints->index_select(0, perm);
    *descriptors = descriptors->index_select(0, perm);
  };
  PairFeatures pair;
  make_view(cam0, Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero(), &pair.keypoints0,
            &pair.descriptors0);
  make_view(cam1, R_0to1, t_0to1, &pair.keypoints1, &pair.descriptors1);
  pair.K0 = cam0.K;
  pair.K1 = cam1.K;
  pair.width0 = cam0.width;
  pair.height0 = cam0.height;
  pair.width1 = cam1.width;
  pair.height1 = cam1.height;
  pair.R_0to1 = R_0to1;
  pair.t_0to1 = t_0to1;
  return pair;
}

}  // namespace srpose
