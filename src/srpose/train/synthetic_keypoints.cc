#include "srpose/train/synthetic_keypoints.h"

#include <torch/torch.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <functional>
#include <random>

#include "srpose/core/error.h"
#include "srpose/geometry/camera.h"

namespace srpose {
namespace {

constexpr double kPi = 3.14159265358979323846;

using geometry::Camera;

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

// Camera 1 relative to camera 0: a random axis and angle, camera 1's centre `baseline`
// away, turned towards the cloud centre (t = -R c1, then shifted so the centre stays near
// camera 1's optical axis).
geometry::Pose DrawRelativePose(const SyntheticKeypointOptions& o, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> unit(0, 1);
  const double depth_mid = 0.5 * (o.min_depth_m + o.max_depth_m);
  const double angle = o.max_rotation_deg * kPi / 180.0 * unit(rng);
  geometry::Pose T;
  T.R = Eigen::AngleAxisd(angle, RandomUnit(rng)).toRotationMatrix();
  const double baseline =
      o.min_translation_m + (o.max_translation_m - o.min_translation_m) * unit(rng);
  const Eigen::Vector3d centre0(0, 0, depth_mid);
  const Eigen::Vector3d c1 = baseline * RandomUnit(rng);
  T.t = -T.R * c1;
  const Eigen::Vector3d centre1 = T.R * centre0 + T.t;
  T.t.head<2>() -= 0.8 * centre1.head<2>();
  return T;
}

// The cloud, inside camera 0's frustum.
std::vector<Eigen::Vector3d> DrawCloud(const SyntheticKeypointOptions& o, const Camera& cam0,
                                       std::mt19937_64& rng) {
  std::uniform_real_distribution<double> unit(0, 1);
  std::vector<Eigen::Vector3d> points;
  const Eigen::Matrix3d K0inv = cam0.K.inverse();
  while (static_cast<int>(points.size()) < o.num_points) {
    const Eigen::Vector3d ray =
        K0inv * Eigen::Vector3d(unit(rng) * cam0.width, unit(rng) * cam0.height, 1);
    points.push_back(ray * (o.min_depth_m + (o.max_depth_m - o.min_depth_m) * unit(rng)));
  }
  return points;
}

// Descriptors of the cloud's points and of outliers: Gaussian, or drawn around shared
// prototypes, plus a shared offset (data.keypoints.descriptor_clusters / _offset). Nothing
// extra is drawn when those are off, so those pairs stay as they were.
class DescriptorDraws {
 public:
  DescriptorDraws(const SyntheticKeypointOptions& o, torch::Generator gen) : o_(o), gen_(gen) {
    const int D = o.descriptor_dim;
    if (o.descriptor_clusters > 0)
      prototypes_ = UnitRows(torch::randn({o.descriptor_clusters, D}, gen_));
    if (o.descriptor_offset > 0)
      shared_ = o.descriptor_offset * UnitRows(torch::randn({1, D}, gen_).abs());
    points_ = UnitRows(Base(o.num_points));
  }
  torch::Tensor Base(int64_t n) {
    if (!prototypes_.defined()) return torch::randn({n, o_.descriptor_dim}, gen_);
    const auto pick = torch::randint(o_.descriptor_clusters, {n}, gen_);
    return prototypes_.index_select(0, pick) +
           o_.cluster_spread * UnitRows(torch::randn({n, o_.descriptor_dim}, gen_));
  }
  torch::Generator& gen() { return gen_; }
  const torch::Tensor& points() const { return points_; }
  const torch::Tensor& shared() const { return shared_; }

 private:
  const SyntheticKeypointOptions& o_;
  torch::Generator gen_;
  torch::Tensor prototypes_, shared_, points_;
};

// One view: num_keypoints * (1 - outlier_fraction) projections of cloud points (pixel and
// descriptor noise), the rest uniform outliers, shuffled.
void DrawView(const SyntheticKeypointOptions& o, const Camera& cam, const geometry::Pose& T,
              const std::vector<Eigen::Vector3d>& points, DescriptorDraws* d,
              std::normal_distribution<double>& pix, std::mt19937_64& rng, torch::Tensor* keypoints,
              torch::Tensor* descriptors) {
  std::uniform_real_distribution<double> unit(0, 1);
  std::vector<int> order(o.num_points);
  for (int i = 0; i < o.num_points; ++i) order[i] = i;
  std::shuffle(order.begin(), order.end(), rng);
  const int inliers = static_cast<int>(o.num_keypoints * (1 - o.outlier_fraction));
  std::vector<float> xy;
  std::vector<int64_t> ids;
  for (int i : order) {
    if (static_cast<int>(ids.size()) >= inliers) break;
    Eigen::Vector2d uv;
    if (!Project(cam, T(points[i]), &uv)) continue;
    xy.push_back(static_cast<float>(std::clamp(uv.x() + pix(rng), 0.0, cam.width - 1.0)));
    xy.push_back(static_cast<float>(std::clamp(uv.y() + pix(rng), 0.0, cam.height - 1.0)));
    ids.push_back(i);
  }
  const int64_t n_out = o.num_keypoints - static_cast<int64_t>(ids.size());
  for (int64_t k = 0; k < n_out; ++k) {
    xy.push_back(static_cast<float>(unit(rng) * (cam.width - 1)));
    xy.push_back(static_cast<float>(unit(rng) * (cam.height - 1)));
  }
  const double desc_sigma = o.descriptor_noise / std::sqrt(double(o.descriptor_dim));
  auto desc_in = d->points().index_select(0, torch::tensor(ids, torch::kLong));
  desc_in = desc_in + desc_sigma * torch::randn(desc_in.sizes(), d->gen());
  const auto desc_out = d->Base(n_out);
  *descriptors = UnitRows(torch::cat({desc_in, desc_out}));
  if (d->shared().defined()) *descriptors = UnitRows(*descriptors + d->shared());
  *keypoints = torch::tensor(xy).view({o.num_keypoints, 2});
  // Shuffle so inliers are not first.
  const auto perm = torch::randperm(o.num_keypoints, d->gen());
  *keypoints = keypoints->index_select(0, perm);
  *descriptors = descriptors->index_select(0, perm);
}

}  // namespace

PairFeatures MakeSyntheticKeypointPair(const SyntheticKeypointOptions& o, const std::string& split,
                                       size_t index) {
  // The draws below, in this order, define the pair: reordering them changes the data.
  const uint64_t split_id = std::hash<std::string>{}(split);
  std::seed_seq seq{uint64_t(o.seed), split_id, uint64_t(index)};
  std::mt19937_64 rng(seq);
  const Camera cam0 = RandomCamera(rng), cam1 = RandomCamera(rng);
  PairFeatures pair;
  pair.T_0to1 = DrawRelativePose(o, rng);
  const std::vector<Eigen::Vector3d> points = DrawCloud(o, cam0, rng);
  DescriptorDraws descriptors(o, at::detail::createCPUGenerator(rng()));
  // One pixel-noise distribution for both views: it keeps a drawn value between calls.
  std::normal_distribution<double> pix(0, o.pixel_noise);
  DrawView(o, cam0, geometry::Pose(), points, &descriptors, pix, rng, &pair.keypoints0,
           &pair.descriptors0);
  DrawView(o, cam1, pair.T_0to1, points, &descriptors, pix, rng, &pair.keypoints1,
           &pair.descriptors1);
  pair.camera0 = cam0;
  pair.camera1 = cam1;
  return pair;
}

}  // namespace srpose
